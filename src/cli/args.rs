//! The ranges of the command line's numbers, checked by clap while it parses: a value
//! out of range is a bad command line (exit 2, the option named) before any file is
//! read or written. Each parser's message states the range, as `--help` does.

use std::fmt::Display;
use std::str::FromStr;

/// A bad command line found after clap's parse (a combination of options, or an
/// option that does not fit the scene): exit 2, like clap's own errors.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Usage(pub String);

/// Fail with a [`Usage`] error.
macro_rules! usage {
    ($($arg:tt)*) => {
        return Err($crate::cli::args::Usage(format!($($arg)*)).into())
    };
}
pub(crate) use usage;

/// Exit code of an error: 2 for a bad command line (a [`Usage`] error, or a scene
/// override that the scene cannot take), else 1.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    use capflow::scene::SceneError;
    // the errors that carry a scene error without it in their source chain
    fn scene<'a>(c: &'a (dyn std::error::Error + 'static)) -> Option<&'a SceneError> {
        if let Some(s) = c.downcast_ref::<SceneError>() {
            return Some(s);
        }
        match c.downcast_ref::<capflow::study::StudyError>() {
            Some(capflow::study::StudyError::Scene(s)) => return Some(s),
            Some(_) => return None,
            None => {}
        }
        match c.downcast_ref::<capflow::converge::StudyError>() {
            Some(capflow::converge::StudyError::Scene(s)) => Some(s),
            _ => None,
        }
    }
    let bad_line = e.chain().any(|c| {
        c.downcast_ref::<Usage>().is_some() || matches!(scene(c), Some(SceneError::Override { .. }))
    });
    if bad_line {
        2
    } else {
        1
    }
}

fn whole<T: FromStr + PartialOrd + Display + Copy>(s: &str, lo: T, hi: T) -> Result<T, String> {
    match s.trim().parse::<T>() {
        Ok(n) if n >= lo && n <= hi => Ok(n),
        _ => Err(format!("{s}: give a whole number from {lo} to {hi}")),
    }
}

/// CPU threads of one process: 1 to the cores available to it (more only slows the
/// barrier-synchronised pool).
pub fn threads(s: &str) -> Result<usize, String> {
    let cores = capflow::backend::available_threads();
    whole(s, 1, cores)
        .map_err(|_| format!("{s}: give 1 to {cores} (the cores available to this process)"))
}

/// Domain height l in nodes: 1 to 10^6 (the scene then says whether its channel and
/// its lattice fit).
pub fn height(s: &str) -> Result<usize, String> {
    whole(s, 1, 1_000_000)
}

/// A count from 1 to 10^6 (repetitions, runs at a time, samples, blocks of steps).
pub fn count(s: &str) -> Result<usize, String> {
    whole(s, 1, 1_000_000)
}

/// A number of steps from 1 to 10^9.
pub fn steps(s: &str) -> Result<u64, String> {
    whole(s, 1, 1_000_000_000)
}

/// Bisection rounds: 1 to 30 (30 halvings resolve a stiffness to 1e-9 of its bracket).
pub fn rounds(s: &str) -> Result<usize, String> {
    whole(s, 1, 30)
}

fn real(s: &str, ok: impl Fn(f64) -> bool, range: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && ok(v) => Ok(v),
        _ => Err(format!("{s}: give a finite number {range}")),
    }
}

/// A time t* >= 0 (an end time; 0 writes the initial state only).
pub fn time(s: &str) -> Result<f64, String> {
    real(s, |v| v >= 0.0, ">= 0")
}

/// A time t* > 0 (an interval, a comparison time).
pub fn positive_time(s: &str) -> Result<f64, String> {
    real(s, |v| v > 0.0, "> 0")
}

/// A frame interval in t* for a study: > 0, or 0 for the scenes' own frame times.
pub fn frame_interval(s: &str) -> Result<f64, String> {
    real(
        s,
        |v| v >= 0.0,
        ">= 0 (0: only the scenes' own frame times)",
    )
}

/// A relaxation time tau > 1/2 and at most 100.
pub fn tau(s: &str) -> Result<f64, String> {
    real(s, |v| v > 0.5 && v <= 100.0, "above 1/2 and at most 100")
}

/// A finite number > 0 (a rate, a speed).
pub fn positive(s: &str) -> Result<f64, String> {
    real(s, |v| v > 0.0, "> 0")
}

/// Seconds > 0.
pub fn positive_seconds(s: &str) -> Result<f64, String> {
    real(s, |v| v > 0.0, "of seconds > 0")
}

/// Minutes between checkpoints: >= 0 (0 turns periodic checkpoints off); beyond a
/// year the interval means "never".
pub fn minutes(s: &str) -> Result<f64, String> {
    real(
        s,
        |v| v >= 0.0,
        "of minutes >= 0 (0 turns periodic checkpoints off)",
    )
    .map(|m| m.min(525_600.0))
}

/// A list option's values must differ: `--l 20,20` would compare a run with itself.
pub fn distinct<T: PartialEq + std::fmt::Debug>(option: &str, values: &[T]) -> Result<(), Usage> {
    for (i, v) in values.iter().enumerate() {
        if values[..i].contains(v) {
            // Debug of a number or a unit variant, as the command line spells it
            let v = format!("{v:?}").to_lowercase();
            return Err(Usage(format!("{option}: {v} is given twice")));
        }
    }
    Ok(())
}

/// An output file named on the command line (`--json FILE`) must be writable where it
/// is meant to go: checked before the work that fills it, which would be lost.
pub fn output_file(option: &str, path: &std::path::Path) -> Result<(), Usage> {
    let bad = |why: String| Usage(format!("{option} {}: {why}", path.display()));
    if path.is_dir() {
        return Err(bad("is a folder; give a file name".into()));
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    if !parent.is_dir() {
        return Err(bad(format!(
            "{} is not an existing folder",
            parent.display()
        )));
    }
    Ok(())
}

/// An output file whose folders are created when it is written (`--emit-jobs`): only a
/// folder at its path, or a file in the way of its folders, is refused up front.
pub fn created_file(option: &str, path: &std::path::Path) -> Result<(), Usage> {
    if path.is_dir() {
        return Err(Usage(format!(
            "{option} {}: is a folder; give a file name",
            path.display()
        )));
    }
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => output_folder(option, p),
        _ => Ok(()),
    }
}

/// An output folder named on the command line (`--plots DIR`): created when needed,
/// so only something in the way (a file) is refused up front.
pub fn output_folder(option: &str, path: &std::path::Path) -> Result<(), Usage> {
    capflow::run::folder::missing_part(path)
        .map(|_| ())
        .map_err(|e| Usage(format!("{option} {}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_what_they_state() {
        assert_eq!(count("3"), Ok(3));
        for bad in ["0", "-1", "1000001", "x", "4000000000000"] {
            assert!(count(bad).is_err(), "{bad}");
        }
        assert!(rounds("30").is_ok() && rounds("31").is_err() && rounds("0").is_err());
        for bad in ["nan", "inf", "-1e-9", "-0.5", "x"] {
            assert!(time(bad).is_err(), "{bad}");
        }
        assert_eq!(time("0"), Ok(0.0));
        assert!(positive_time("0").is_err() && positive_time("1e-3").is_ok());
        assert!(tau("0.5").is_err() && tau("0.51").is_ok() && tau("nan").is_err());
        assert_eq!(minutes("1e30"), Ok(525_600.0));
        assert!(threads("0").is_err() && threads("1").is_ok() && threads("100000").is_err());
        assert!(distinct("--l", &[20, 30]).is_ok());
        let e = distinct("--l", &[20, 30, 20]).unwrap_err().to_string();
        assert!(e.contains("--l") && e.contains("20"), "{e}");
    }
}
