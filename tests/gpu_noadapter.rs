//! With no Vulkan driver visible (the loader pointed at a missing ICD), `--backend gpu`
//! is a typed error with a clear message and `--backend auto` falls back to the CPU
//! path with a sentence saying why. One test per binary: it changes the environment
//! before wgpu loads Vulkan.

use capflow::backend::gpu::{select, GpuError};
use capflow::backend::BackendKind;

#[test]
fn no_adapter_is_a_typed_error_and_auto_falls_back_to_cpu() {
    // SAFETY: the only test of this binary, run before any thread touches the env.
    unsafe {
        std::env::set_var("VK_ICD_FILENAMES", "/nonexistent/capflow-no-icd.json");
        std::env::set_var("VK_DRIVER_FILES", "/nonexistent/capflow-no-icd.json");
        std::env::set_var("NODEVICE_SELECT", "1");
    }
    match select(BackendKind::Gpu) {
        Err(e @ GpuError::NoAdapter { .. }) => {
            let msg = e.to_string();
            eprintln!("--backend gpu: {msg}");
            assert!(msg.contains("no Vulkan GPU adapter"), "{msg}");
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(s) => panic!("an adapter was found with no ICD: {}", s.reason),
    }
    let auto = select(BackendKind::Auto).unwrap();
    eprintln!("--backend auto: {}", auto.reason);
    assert!(!auto.is_gpu());
    assert!(auto.reason.contains("CPU backend"));
}
