//! Progress bars for parallel batches.

use indicatif::{ParallelProgressIterator, ProgressBar, ProgressStyle};
use rayon::prelude::*;

/// Collect `work` (of `len` items); with a progress bar labelled `what` (e.g. "simulate … cases")
/// when the batch has at least `from` items. indicatif draws nothing when stderr is not a terminal.
pub fn collect<T: Send>(
    work: impl IndexedParallelIterator<Item = T>,
    len: usize,
    from: usize,
    label: &str,
    unit: &str,
) -> Vec<T> {
    if len < from {
        return work.collect();
    }
    let bar = ProgressBar::new(len as u64).with_style(
        ProgressStyle::with_template(&format!(
            "{label:>8} {{bar:40}} {{pos}}/{{len}} {unit}, {{elapsed}} elapsed, ETA {{eta}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let out = work.progress_with(bar.clone()).collect();
    bar.finish_and_clear();
    out
}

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
