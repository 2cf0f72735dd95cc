//! The progress bar on stderr: iterations done (or time left), the current
//! radius, iterations per second and the ETA. Hidden when stderr is not a
//! terminal or with `--quiet`.

use super::budget::Stop;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

pub struct Progress {
    bar: ProgressBar,
    stop: Stop,
}

impl Progress {
    pub fn new(stop: Stop, total_in_range: u64, already: u64, quiet: bool) -> Self {
        let visible = !quiet && std::io::stderr().is_terminal();
        let (len, template) = match stop {
            Stop::Iterations(_) => (
                total_in_range,
                "{bar:30.cyan/blue} {pos}/{len} iterations  {msg}  ETA {eta}",
            ),
            Stop::Time(t) => (
                t.as_millis() as u64,
                "{bar:30.cyan/blue} {msg}  time left {eta}",
            ),
        };
        let bar = ProgressBar::with_draw_target(
            Some(len),
            if visible {
                ProgressDrawTarget::stderr_with_hz(4)
            } else {
                ProgressDrawTarget::hidden()
            },
        );
        bar.set_style(
            ProgressStyle::with_template(template)
                .expect("valid template")
                .progress_chars("=> "),
        );
        if matches!(stop, Stop::Iterations(_)) {
            bar.set_position(already);
        }
        bar.enable_steady_tick(Duration::from_millis(250));
        Progress { bar, stop }
    }

    /// Reports `done` averaged iterations after `elapsed` (this session).
    pub fn update(&self, done_total: u64, done_here: u64, radius: f64, elapsed: Duration) {
        let rate = done_here as f64 / elapsed.as_secs_f64().max(1e-9);
        match self.stop {
            Stop::Iterations(_) => {
                self.bar.set_position(done_total);
                self.bar
                    .set_message(format!("r={radius:.4e}  {rate:.2} it/s"));
            }
            Stop::Time(t) => {
                self.bar.set_position(elapsed.min(t).as_millis() as u64);
                self.bar.set_message(format!(
                    "{done_total} iterations  r={radius:.4e}  {rate:.2} it/s"
                ));
            }
        }
    }

    /// Prints a line above the bar (warnings about failed iterations).
    pub fn println(&self, line: &str) {
        if self.bar.is_hidden() {
            eprintln!("{line}");
        } else {
            self.bar.println(line);
        }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
