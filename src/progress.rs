//! Progress reporting on stderr. Library code receives a [`Progress`] handle and reports steps;
//! whether anything is drawn (the `--quiet` flag, a non-terminal stderr) is decided by the CLI.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A handle for reporting progress of one long task. Cheap to clone.
#[derive(Clone)]
pub struct Progress {
    bar: ProgressBar,
}

impl Progress {
    /// A progress reporter that draws nothing.
    pub fn hidden() -> Self {
        Progress {
            bar: ProgressBar::hidden(),
        }
    }

    /// A progress bar on stderr for `len` steps (hidden when `quiet`).
    pub fn bar(len: u64, message: &str, quiet: bool) -> Self {
        let bar = ProgressBar::with_draw_target(
            Some(len),
            if quiet {
                ProgressDrawTarget::hidden()
            } else {
                ProgressDrawTarget::stderr()
            },
        );
        bar.set_style(
            ProgressStyle::with_template(
                "{msg:>12} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}",
            )
            .expect("static template")
            .progress_chars("=> "),
        );
        bar.set_message(message.to_string());
        Progress { bar }
    }

    /// Set the total number of steps.
    pub fn set_len(&self, len: u64) {
        self.bar.set_length(len);
    }

    /// Add `n` steps to the total (work found along the way, such as table entries that need
    /// a higher harmonic count).
    pub fn inc_len(&self, n: u64) {
        self.bar.inc_length(n);
    }

    /// Change the label.
    pub fn set_message(&self, message: &str) {
        self.bar.set_message(message.to_string());
    }

    /// Advance by `n` steps.
    pub fn inc(&self, n: u64) {
        self.bar.inc(n);
    }

    /// Finish and clear the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Default for Progress {
    fn default() -> Self {
        Progress::hidden()
    }
}
