//! SIGINT, SIGTERM and SIGHUP as a request to stop at the next step boundary.
//!
//! The handler only stores the signal number in one atomic (the one piece of
//! process-wide state, confined to this module: a signal handler has nowhere else to
//! put it). The driver polls it through a [`Watch`] between steps, writes a
//! checkpoint, the frames due and `summary.json`, and the command exits with
//! [`super::EXIT_INTERRUPTED`]. A second SIGINT while one signal is pending exits at
//! once (status 130) without writing anything: the user asked twice.

use std::sync::atomic::{AtomicI32, Ordering};

static PENDING: AtomicI32 = AtomicI32::new(0);

/// A signal that asked the run to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Signal(pub i32);

impl Signal {
    /// Its name, e.g. "SIGTERM".
    pub fn name(self) -> String {
        match self.0 {
            libc::SIGINT => "SIGINT".into(),
            libc::SIGTERM => "SIGTERM".into(),
            libc::SIGHUP => "SIGHUP".into(),
            n => format!("signal {n}"),
        }
    }
}

extern "C" fn on_signal(sig: libc::c_int) {
    let before = PENDING.swap(sig, Ordering::SeqCst);
    if before != 0 && sig == libc::SIGINT {
        let msg = b"\ncapflow: second interrupt, exiting at once (no checkpoint)\n";
        // SAFETY: write(2) and _exit(2) are async-signal-safe.
        unsafe {
            libc::write(2, msg.as_ptr().cast(), msg.len());
            libc::_exit(130);
        }
    }
    if before != 0 {
        // keep the first signal's name
        PENDING.store(before, Ordering::SeqCst);
    }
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

/// Install the handlers for SIGINT, SIGTERM and SIGHUP (idempotent) and return the
/// watch the driver polls.
pub fn install() -> Watch {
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
    Watch(())
}
