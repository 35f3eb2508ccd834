//! The progress bar of multi-trial runs: indicatif on stderr, or nothing.
//!
//! The bar is drawn only when asked for *and* stderr is a terminal, so piped runs, `--json` runs
//! and tests print nothing extra and stay byte-for-byte reproducible.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// Whether a run shows a progress bar.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ProgressMode {
    /// Never draw (tests, `--json`).
    #[default]
    Hidden,
    /// Draw on stderr if stderr is a terminal.
    Stderr,
}

/// A progress bar over a known number of steps (trials).
#[derive(Debug)]
pub struct Progress {
    bar: ProgressBar,
}

impl Progress {
    /// A bar of `len` steps labelled `label`, drawn according to `mode`.
    pub fn new(mode: ProgressMode, len: u64, label: &str) -> Self {
        let visible = mode == ProgressMode::Stderr && std::io::stderr().is_terminal();
        let bar = if visible {
            let b = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
            if let Ok(style) =
                ProgressStyle::with_template("{prefix:>16} [{bar:40}] {pos}/{len} {elapsed}")
            {
                b.set_style(style.progress_chars("=> "));
            }
            b.set_prefix(label.to_string());
            b
        } else {
            ProgressBar::hidden()
        };
        Self { bar }
    }

    /// A bar that never draws (tests, callers without a terminal).
    pub fn hidden() -> Self {
        Self {
            bar: ProgressBar::hidden(),
        }
    }

    /// Advances by one step.
    pub fn inc(&self) {
        self.bar.inc(1);
    }

    /// Removes the bar from the terminal.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
