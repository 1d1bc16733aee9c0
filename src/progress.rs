//! Progress bars (indicatif) for the stepping stages: steps, steps/s and ETA; silent with
//! `--quiet`. Also the line macros every report goes through ([`say!`](crate::say),
//! [`tell!`](crate::tell)): a reader that stops early (`ssdem abrade … 2>&1 | head`) closes
//! the pipe, and a report must then never cost the run its output.

/// `eprintln!` that never panics: a failed write to stderr (a closed pipe) is ignored, so
/// that a stage always gets to save what it computed.
#[macro_export]
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

/// `println!` that never panics: a failed write to stdout (a closed pipe) is ignored.
#[macro_export]
macro_rules! tell {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

use indicatif::{ProgressBar, ProgressStyle};
use std::time::Instant;

/// A progress display over a number of steps (or open-ended).
pub struct Progress {
    bar: ProgressBar,
    start: Instant,
}

impl Progress {
    /// A bar for `total` steps (`None`: open-ended, with an upper bound shown as a spinner).
    pub fn new(label: &str, total: Option<u64>, quiet: bool) -> Progress {
        let bar = if quiet {
            ProgressBar::hidden()
        } else if let Some(t) = total {
            let b = ProgressBar::new(t);
            b.set_style(
                ProgressStyle::with_template("{prefix:>8} [{bar:30}] {pos}/{len} steps  {per_sec}  ETA {eta}  {msg}")
                    .expect("template")
                    .progress_chars("=> "),
            );
            b
        } else {
            let b = ProgressBar::new_spinner();
            b.set_style(ProgressStyle::with_template("{prefix:>8} {spinner} {pos} steps  {per_sec}  {msg}").expect("template"));
            b
        };
        bar.set_prefix(label.to_string());
        Progress {
            bar,
            start: Instant::now(),
        }
    }

    /// Sets the current step count and a short message.
    pub fn update(&self, pos: u64, msg: impl Into<String>) {
        self.bar.set_position(pos);
        self.bar.set_message(msg.into());
    }

    /// Clears the bar (on an error path).
    pub fn finish_quiet(&self) {
        self.bar.finish_and_clear();
    }

    /// Clears the bar; returns the elapsed wall time in seconds.
    pub fn finish(&self) -> f64 {
        self.bar.finish_and_clear();
        self.start.elapsed().as_secs_f64()
    }
}
