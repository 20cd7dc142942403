//! SIGINT, SIGTERM and SIGHUP as a request to stop at the next step boundary.
//!
//! The handler only stores the signal number in one atomic (the one piece of
//! process-wide state, confined to this module: a signal handler has nowhere else to
//! put it). The driver polls it through a [`Watch`] between steps, writes a
//! checkpoint, the frames due and `summary.json`, and the command exits with
//! [`super::EXIT_INTERRUPTED`]. A second SIGINT while one signal is pending exits at
//! once (status 130) without writing anything: the user asked twice.
//!
//! Per platform:
//! - Unix: `sigaction` handlers for SIGINT, SIGTERM and SIGHUP.
//! - Windows: a console control handler (`SetConsoleCtrlHandler`, kernel32, which
//!   every Windows program links): Ctrl-C and Ctrl-Break count as SIGINT; closing
//!   the console, logging off and shutting down as SIGTERM, and the handler then
//!   holds the process for [`CLOSE_GRACE`] (Windows ends it when the handler returns
//!   or after about 5 s), so a run whose check comes sooner writes its checkpoint.
//!   There is no SIGHUP.
//! - Elsewhere, and on any platform built with `RUSTFLAGS='--cfg
//!   capflow_force_portable'` (which checks this fallback on Linux): no handler; a
//!   [`Watch`] never reports a signal, and a run stops only at its end, at
//!   `RunOptions::interrupt_at` or when killed (its last timed checkpoint resumes it).

use std::sync::atomic::{AtomicI32, Ordering};

static PENDING: AtomicI32 = AtomicI32::new(0);

/// SIGHUP's number (POSIX; the names are reported by these numbers on every platform).
pub const SIGHUP: i32 = 1;
/// SIGINT's number (POSIX).
pub const SIGINT: i32 = 2;
/// SIGTERM's number (POSIX).
pub const SIGTERM: i32 = 15;

/// How long the Windows handler holds a closing console (see the module docs).
pub const CLOSE_GRACE: std::time::Duration = std::time::Duration::from_secs(4);

/// A signal that asked the run to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Signal(pub i32);

impl Signal {
    /// Its name, e.g. "SIGTERM".
    pub fn name(self) -> String {
        match self.0 {
            SIGINT => "SIGINT".into(),
            SIGTERM => "SIGTERM".into(),
            SIGHUP => "SIGHUP".into(),
            n => format!("signal {n}"),
        }
    }
}

/// Record `sig` (the first one's name is kept); true when it is a second SIGINT, on
/// which the caller exits at once. (Unused where no handler is installed.)
#[cfg_attr(any(capflow_force_portable, not(any(unix, windows))), allow(dead_code))]
fn record(sig: i32) -> bool {
    let before = PENDING.swap(sig, Ordering::SeqCst);
    if before != 0 {
        // keep the first signal's name
        PENDING.store(before, Ordering::SeqCst);
    }
    before != 0 && sig == SIGINT
}

/// Polls for a stop request from a signal.
#[derive(Debug, Clone, Copy)]
pub struct Watch(());

impl Watch {
    /// The signal that asked to stop, if one came.
    pub fn pending(&self) -> Option<Signal> {
        match PENDING.load(Ordering::SeqCst) {
            0 => None,
            n => Some(Signal(n)),
        }
    }
}

/// Install the handlers (idempotent; see the module docs for each platform) and
/// return the watch the driver polls.
pub fn install() -> Watch {
    os::install();
    Watch(())
}

#[cfg(all(unix, not(capflow_force_portable)))]
mod os {
    extern "C" fn on_signal(sig: libc::c_int) {
        if super::record(sig) {
            let msg = b"\ncapflow: second interrupt, exiting at once (no checkpoint)\n";
            // SAFETY: write(2) and _exit(2) are async-signal-safe.
            unsafe {
                libc::write(2, msg.as_ptr().cast(), msg.len());
                libc::_exit(130);
            }
        }
    }

    pub fn install() {
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            // SAFETY: a zeroed sigaction with a plain handler, an empty mask and
            // SA_RESTART (interrupted reads and writes of the run resume) is valid; the
            // handler only touches an atomic and calls async-signal-safe functions.
            unsafe {
                let mut sa: libc::sigaction = std::mem::zeroed();
                sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
                sa.sa_flags = libc::SA_RESTART;
                libc::sigemptyset(&mut sa.sa_mask);
                libc::sigaction(sig, &sa, std::ptr::null_mut());
            }
        }
    }
}

#[cfg(all(windows, not(capflow_force_portable)))]
mod os {
    use super::{SIGINT, SIGTERM};

    type Handler = unsafe extern "system" fn(u32) -> i32;

    #[link(name = "kernel32")]
    extern "system" {
        fn SetConsoleCtrlHandler(handler: Option<Handler>, add: i32) -> i32;
    }

    const CTRL_C_EVENT: u32 = 0;
    const CTRL_BREAK_EVENT: u32 = 1;

    /// Runs on a thread Windows starts for it, so std is usable here.
    unsafe extern "system" fn on_ctrl(event: u32) -> i32 {
        let interrupt = matches!(event, CTRL_C_EVENT | CTRL_BREAK_EVENT);
        if super::record(if interrupt { SIGINT } else { SIGTERM }) {
            eprintln!("\ncapflow: second interrupt, exiting at once (no checkpoint)");
            std::process::exit(130);
        }
        if !interrupt {
            // close, logoff, shutdown: the process ends when this returns
            std::thread::sleep(super::CLOSE_GRACE);
        }
        1
    }

    pub fn install() {
        // SAFETY: registers a handler with the signature the API expects; adding the
        // same handler twice only calls it twice, and `record` is idempotent.
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| unsafe {
            SetConsoleCtrlHandler(Some(on_ctrl as Handler), 1);
        });
    }
}

#[cfg(any(capflow_force_portable, not(any(unix, windows))))]
mod os {
    /// No handler on this platform (see the module docs).
    pub fn install() {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert_eq!(Signal(SIGTERM).name(), "SIGTERM");
        assert_eq!(Signal(SIGHUP).name(), "SIGHUP");
        assert_eq!(Signal(9).name(), "signal 9");
        #[cfg(all(unix, not(capflow_force_portable)))]
        assert_eq!(
            (libc::SIGINT, libc::SIGTERM, libc::SIGHUP),
            (SIGINT, SIGTERM, SIGHUP)
        );
    }
}
