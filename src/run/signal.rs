//! SIGINT, SIGTERM and SIGHUP as a request to stop at the next step boundary.
//!
//! The handler only stores the signal number in one atomic (the one piece of
//! process-wide state, confined to this module: a signal handler has nowhere else to
//! put it). The driver polls it through a [`Watch`] between steps, writes a
//! checkpoint, the frames due and `summary.json`, and the command exits with
//! [`super::EXIT_INTERRUPTED`]. A second SIGINT while one signal is pending exits at
//! once (status 130) without writing anything: the user asked twice.
//!
//! Per platform (handlers registered through `signal-hook`, which chains them with
//! any others the process has):
//! - Unix: SIGINT, SIGTERM and SIGHUP, with `SA_RESTART` (interrupted reads and
//!   writes of the run resume).
//! - Windows: the C runtime's signals: Ctrl-C and Ctrl-Break count as SIGINT. There
//!   is no SIGHUP, and closing the console, logging off or shutting down end the
//!   process (a run resumes from its last timed checkpoint).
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

#[cfg(all(any(unix, windows), not(capflow_force_portable)))]
mod os {
    use super::{SIGINT, SIGTERM};

    /// The signals that ask to stop, each with the one it is recorded as.
    #[cfg(unix)]
    const HANDLED: [(i32, i32); 3] = [
        (signal_hook::consts::SIGINT, SIGINT),
        (signal_hook::consts::SIGTERM, SIGTERM),
        (signal_hook::consts::SIGHUP, super::SIGHUP),
    ];
    /// The C runtime's signals: Ctrl-C is SIGINT, Ctrl-Break SIGBREAK (21).
    #[cfg(windows)]
    const HANDLED: [(i32, i32); 3] = [
        (signal_hook::consts::SIGINT, SIGINT),
        (21, SIGINT),
        (signal_hook::consts::SIGTERM, SIGTERM),
    ];

    /// The second SIGINT: say so and end the process without unwinding or flushing.
    fn exit_now() -> ! {
        const MSG: &[u8] = b"\ncapflow: second interrupt, exiting at once (no checkpoint)\n";
        // SAFETY: write(2) is async-signal-safe (the handler runs inside the signal).
        #[cfg(unix)]
        unsafe {
            libc::write(2, MSG.as_ptr().cast(), MSG.len());
        }
        // the C runtime calls the handler on a thread of its own: std is usable
        #[cfg(windows)]
        {
            use std::io::Write;
            let _ = std::io::stderr().write_all(MSG);
        }
        signal_hook::low_level::exit(130)
    }

    pub fn install() {
        // Registered once: a second registration would run `record` twice per signal.
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            for (sig, recorded) in HANDLED {
                // SAFETY: the action only swaps an atomic and, on a second SIGINT, calls
                // async-signal-safe functions (write, _exit). A signal that cannot be
                // registered is left to its default action.
                let _ = unsafe {
                    signal_hook::low_level::register(sig, move || {
                        if super::record(recorded) {
                            exit_now();
                        }
                    })
                };
            }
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
