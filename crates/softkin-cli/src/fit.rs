//! `softkin fit`.

use crate::args::{FitArgs, ModelChoice, ObjectiveChoice};
use crate::files::{read_dataset, with_model, write_atomic};
use crate::output::outln;
use crate::table::summary_table;
use anyhow::Result;
use softkin::{fit_dataset, FitOptions, Model, Objective, SampleFit};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Datasets at least this large get a progress bar (on a terminal).
const PROGRESS_FROM: usize = 500;

pub fn run(a: &FitArgs) -> Result<ExitCode> {
    let models: Vec<Model> = match a.model {
        ModelChoice::Pcc => vec![Model::Pcc],
        ModelChoice::Epcc => vec![Model::Epcc],
        ModelChoice::Hermite => vec![Model::Hermite],
        ModelChoice::All => Model::ALL.to_vec(),
    };
    // Never overwrite the dataset being fitted (or, for CSV input, its points.csv).
    for &m in &models {
        let out = output_path(a, m);
        let mut inputs = vec![a.input.clone()];
        if a.input.is_dir() {
            inputs.extend([a.input.join("samples.csv"), a.input.join("points.csv")]);
        } else if a
            .input
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
        {
            inputs.push(a.input.with_file_name("points.csv"));
        }
        if inputs.iter().any(|i| crate::files::same_file(i, &out)) {
            anyhow::bail!(
                "--output {} would overwrite the input dataset {}; give another file name",
                out.display(),
                a.input.display()
            );
        }
    }
    let loaded = read_dataset(&a.input)?;
    let options = FitOptions {
        objective: match a.objective {
            ObjectiveChoice::Mean => Objective::MeanDeviation,
            ObjectiveChoice::LeastSquares => Objective::LeastSquares,
        },
        ..FitOptions::default()
    };
    let total = loaded.dataset.samples.len() + loaded.rejected.len();
    // Each rejection is printed once, however many models share it.
    let mut printed = std::collections::HashSet::new();
    let mut printed_warnings = std::collections::HashSet::new();
    let mut any_rejected = false;
    for model in models {
        let output = output_path(a, model);
        let bar = crate::progress::bar(
            loaded.dataset.samples.len(),
            PROGRESS_FROM,
            model.name(),
            "samples",
        );
        let tick = || {
            if let Some(b) = &bar {
                b.inc(1);
            }
        };
        let record = serde_json::json!({
            "file": a.input.display().to_string(),
            "samples": total,
            "source": loaded.dataset.source,
        });
        let file = fit_dataset(&loaded, model, &options, record, &tick);
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        for r in &file.rejected {
            any_rejected = true;
            if printed.insert((r.index, r.reason.clone())) {
                eprintln!("rejected: {r}");
            }
        }
        write_atomic(&output, &file.to_json_string())?;
        let warned: Vec<&SampleFit> = file
            .samples
            .iter()
            .filter(|f| !f.warnings.is_empty())
            .collect();
        if let Some(first) = warned.first() {
            let line = format!("{}: {}", first.id, first.warnings[0]);
            // The base-frame warnings are the same for every representation: said once.
            if printed_warnings.insert(line.clone()) {
                eprintln!(
                    "warning: {} of {} {model} fits carry warnings (`warnings` in {}); the first, {line}",
                    warned.len(),
                    file.samples.len(),
                    output.display()
                );
            }
        }
        let unconverged = file.samples.iter().filter(|f| !f.converged).count();
        outln!(
            "{model}: {} of {total} samples fitted{} → {}",
            file.samples.len(),
            if unconverged > 0 {
                format!(" ({unconverged} did not meet the convergence test; see `converged`)")
            } else {
                String::new()
            },
            output.display()
        );
        if !file.samples.is_empty() {
            outln!("{}", summary_table(&file.samples));
        }
    }
    if any_rejected && !a.allow_rejected {
        eprintln!(
            "some samples were rejected (listed above, and under `rejected` in the fits files); \
             the others were fitted and written. Exit status 2; pass --allow-rejected for 0."
        );
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}

fn output_path(a: &FitArgs, model: Model) -> PathBuf {
    match &a.output {
        Some(p) if a.model == ModelChoice::All => with_model(p, model.name()),
        Some(p) => p.clone(),
        None => {
            let stem = a
                .input
                .file_stem()
                .map_or_else(|| "dataset".into(), |s| s.to_string_lossy().into_owned());
            Path::new(&format!("{stem}.{}.fits.json", model.name())).to_path_buf()
        }
    }
}
