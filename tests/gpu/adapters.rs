//! Adapter selection: `auto` takes the GPU exactly when a hardware Vulkan GPU exists
//! and never a software adapter or the GL fallback; `gpu` takes Vulkan (lavapipe
//! here) or, outside CI, fails with a reason. (The kernels against their CPU twins,
//! one kernel at a time: `backend::twins`.)

use crate::support::gpu as support;

use capflow::backend::BackendKind;
use support::*;

#[test]
fn adapter_selection_rules() {
    let list = capflow::backend::gpu::list_adapters();
    for s in &list {
        eprintln!("adapter: {s}");
    }
    let auto = capflow::backend::gpu::select(BackendKind::Auto).unwrap();
    eprintln!("auto: {}", auto.reason);
    let hw = list.iter().any(|s| s.hardware && s.backend == "Vulkan");
    assert_eq!(
        auto.is_gpu(),
        hw,
        "auto takes the GPU exactly when a hardware Vulkan GPU exists"
    );
    if let Some(s) = &auto.adapter {
        assert!(
            s.hardware && s.device_type != "Cpu",
            "auto never takes a software adapter"
        );
        assert_eq!(s.backend, "Vulkan", "auto never takes the GL fallback");
    }
    let cpu = capflow::backend::gpu::select(BackendKind::Cpu).unwrap();
    assert!(!cpu.is_gpu());
    match capflow::backend::gpu::select(BackendKind::Gpu) {
        Ok(s) => {
            eprintln!("gpu: {}", s.reason);
            assert_eq!(s.adapter.as_ref().unwrap().backend, "Vulkan");
        }
        Err(e) => {
            eprintln!("gpu: {e}");
            assert!(
                !under_ci(),
                "CI is set and --backend gpu found no adapter: {e}"
            );
            assert!(list.iter().all(|s| s.backend != "Vulkan"));
        }
    }
}
