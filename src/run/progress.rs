//! Progress with ETA on stderr. Errors writing it (a closed terminal) are ignored:
//! the run goes on.

use std::io::Write;
use std::time::Instant;

/// Progress with ETA: a bar on a terminal, a line every 10% otherwise (CI logs).
pub(super) struct Progress {
    bar: Option<indicatif::ProgressBar>,
    on: bool,
    total: u64,
    next_line: u64,
    started: Instant,
}

impl Progress {
    pub(super) fn new(total: u64, on: bool) -> Self {
        use std::io::IsTerminal;
        let bar = (on && std::io::stderr().is_terminal()).then(|| {
            let bar = indicatif::ProgressBar::new(total);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40.cyan/blue} {pos}/{len} steps  {msg}  ETA {eta}",
                )
                .expect("valid template"),
            );
            bar
        });
        Self {
            bar,
            on,
            total,
            next_line: total / 10,
            started: Instant::now(),
        }
    }

    pub(super) fn update(&mut self, step: u64, t_star: f64, mlups: f64) {
        if let Some(bar) = &self.bar {
            bar.set_position(step);
            bar.set_message(format!("t* {t_star:.3}  {mlups:.0} MLUPs"));
        } else if self.on && step >= self.next_line && self.total > 0 {
            let frac = step as f64 / self.total as f64;
            let el = self.started.elapsed().as_secs_f64();
            let eta = el * (1.0 - frac) / frac.max(1e-9);
            let _ = writeln!(
                std::io::stderr(),
                "  {:>3.0}%  step {step}/{}  t* {t_star:.3}  {mlups:.0} MLUPs  ETA {eta:.0} s",
                frac * 100.0,
                self.total
            );
            self.next_line = step + (self.total / 10).max(1);
        }
    }

    pub(super) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
