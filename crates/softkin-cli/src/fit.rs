//! `softkin fit`.

use crate::args::{FitArgs, ModelChoice, ObjectiveChoice};
use crate::files::{read_dataset, with_model, write_atomic};
use crate::output::outln;
use crate::table::summary_table;
use anyhow::Result;
use rayon::prelude::*;
use softkin::{
    fit_sample, FitError, FitOptions, FitsFile, Model, Objective, RejectedSample, Sample,
    SampleFit, FITS_FORMAT,
};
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
    let samples = &loaded.dataset.samples;
    let total = samples.len() + loaded.rejected.len();
    // Problems every model shares: the file's own rejections and samples that cannot be
    // condensed to a backbone and reference frame.
    let mut rejected = loaded.rejected.clone();
    let file_index = loaded.file_indices();
    let mut usable: Vec<&Sample> = Vec::with_capacity(samples.len());
    let mut usable_index: Vec<usize> = Vec::with_capacity(samples.len());
    let condensed: Vec<_> = if samples.len() < 2 {
        samples.iter().map(|s| s.condense().err()).collect()
    } else {
        samples.par_iter().map(|s| s.condense().err()).collect()
    };
    for ((s, &index), e) in samples.iter().zip(&file_index).zip(condensed) {
        match e {
            None => {
                usable.push(s);
                usable_index.push(index);
            }
            Some(e) => rejected.push(RejectedSample {
                index,
                id: Some(s.id.clone()),
                reason: e.to_string(),
            }),
        }
    }
    for r in &rejected {
        eprintln!("rejected: {r}");
    }
    let mut any_rejected = !rejected.is_empty();
    for model in models {
        let output = output_path(a, model);
        let results = fit_all(&usable, model, &options);
        let mut fits = Vec::with_capacity(results.len());
        let mut model_rejected = rejected.clone();
        for ((s, &index), r) in usable.iter().zip(&usable_index).zip(results) {
            match r {
                Ok(f) => fits.push(f),
                Err(e) => {
                    let r = RejectedSample {
                        index,
                        id: Some(s.id.clone()),
                        reason: format!("{model} fit failed: {e}"),
                    };
                    eprintln!("rejected: {r}");
                    model_rejected.push(r);
                    any_rejected = true;
                }
            }
        }
        model_rejected.sort_by_key(|r| r.index);
        let file = FitsFile {
            format: FITS_FORMAT.into(),
            version: 1,
            model,
            dataset: serde_json::json!({
                "file": a.input.display().to_string(),
                "samples": total,
                "source": loaded.dataset.source,
            }),
            samples: fits,
            rejected: model_rejected,
        };
        write_atomic(&output, &file.to_json_string())?;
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

/// Fit all samples on all cores, with a progress bar for large datasets.
pub fn fit_all(
    samples: &[&Sample],
    model: Model,
    options: &FitOptions,
) -> Vec<Result<SampleFit, FitError>> {
    if samples.len() < 2 {
        return samples
            .iter()
            .map(|s| fit_sample(s, model, options))
            .collect();
    }
    let work = samples.par_iter().map(|s| fit_sample(s, model, options));
    crate::progress::collect(work, samples.len(), PROGRESS_FROM, model.name(), "samples")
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
