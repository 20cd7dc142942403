//! Standard output and error that never panic: a closed pipe (`capflow info | head
//! -1`) ends the output quietly and the command goes on (a run still writes its
//! files); any other write error (a full disk, `> /dev/full`) is remembered and makes
//! the command exit with 1 once its work is done. Error messages print each cause of
//! an error chain once.

use std::fmt;
use std::io::{self, Write};

/// Standard output with the rules above.
#[derive(Debug, Default)]
pub struct Console {
    closed: bool,
    failed: Option<io::Error>,
}

impl Console {
    /// Write to stdout (flushed at once, so a progress line is seen when written).
    pub fn out(&mut self, args: fmt::Arguments<'_>) {
        if self.closed || self.failed.is_some() {
            return;
        }
        let mut o = io::stdout().lock();
        match o.write_fmt(args).and_then(|()| o.flush()) {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::BrokenPipe => self.closed = true,
            Err(e) => self.failed = Some(e),
        }
    }

    /// The error to report when stdout could not be written (other than a closed pipe).
    pub fn check(&mut self) -> anyhow::Result<()> {
        match self.failed.take() {
            Some(e) => Err(anyhow::anyhow!("cannot write to standard output: {e}")),
            None => Ok(()),
        }
    }
}

/// Write to stderr, ignoring failures (there is nowhere left to report them).
pub fn err(args: fmt::Arguments<'_>) {
    let mut e = io::stderr().lock();
    let _ = e.write_fmt(args);
}

/// `error: ...` for an error chain, each cause once: a cause already quoted by the
/// message before it (`cannot write x: No space left on device`) is not repeated.
pub fn error_message(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if msg.contains(&c) {
            continue;
        }
        if !msg.is_empty() {
            msg.push_str(": ");
        }
        msg.push_str(&c);
    }
    msg
}

/// `say!(console, "...", args)`: [`Console::out`] with a trailing newline.
macro_rules! say {
    ($c:expr, $($arg:tt)*) => {
        $c.out(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `note!("...", args)`: a line on stderr.
macro_rules! note {
    ($($arg:tt)*) => {
        $crate::cli::console::err(format_args!("{}\n", format_args!($($arg)*)))
    };
}

pub(crate) use note;
pub(crate) use say;
