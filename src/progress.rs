//! One progress-bar style for long jobs (indicatif), hidden when not wanted.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `n` steps labelled `what` (hidden when `show` is false).
pub fn bar(n: u64, what: &str, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(n);
    if let Ok(style) = ProgressStyle::with_template(&format!("{{spinner}} {what} [{{bar:30}}] {{pos}}/{{len}} {{msg}} ETA {{eta}}")) {
        b.set_style(style);
    }
    b
}
