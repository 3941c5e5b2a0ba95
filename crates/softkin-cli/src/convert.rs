//! `softkin convert`.

use crate::args::ConvertArgs;
use crate::files::{check_dataset_output, read_dataset, write_dataset};
use crate::output::outln;
use anyhow::Result;
use std::process::ExitCode;

pub fn run(a: &ConvertArgs) -> Result<ExitCode> {
    check_dataset_output("the output", &a.output, &[("input dataset", &a.input)])?;
    let loaded = read_dataset(&a.input)?;
    for r in &loaded.rejected {
        eprintln!("rejected: {r}");
    }
    if !loaded.rejected.is_empty() && !a.allow_rejected {
        eprintln!(
            "{} sample(s) rejected (listed above); nothing written. Fix them, or pass \
             --allow-rejected to write the {} usable ones. Exit status 2.",
            loaded.rejected.len(),
            loaded.dataset.samples.len()
        );
        return Ok(ExitCode::from(2));
    }
    write_dataset(&a.output, &loaded.dataset)?;
    outln!(
        "{} sample(s){} → {}",
        loaded.dataset.samples.len(),
        if loaded.dataset.failed.is_empty() {
            String::new()
        } else {
            format!(" and {} failed case(s)", loaded.dataset.failed.len())
        },
        a.output.display()
    );
    Ok(ExitCode::SUCCESS)
}
