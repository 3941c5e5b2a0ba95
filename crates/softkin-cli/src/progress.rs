//! Progress bars for parallel batches.

use indicatif::{ProgressBar, ProgressStyle};

/// A progress bar for a batch of `len` items labelled `label` (e.g. "hermite … samples") when
/// it has at least `from` items, else none; for work that reports each item done itself.
pub fn bar(len: usize, from: usize, label: &str, unit: &str) -> Option<ProgressBar> {
    (len >= from).then(|| {
        ProgressBar::new(len as u64).with_style(
            ProgressStyle::with_template(&format!(
                "{label:>8} {{bar:40}} {{pos}}/{{len}} {unit}, {{elapsed}} elapsed, ETA {{eta}}"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        )
    })
}
