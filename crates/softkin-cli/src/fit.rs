//! `softkin fit`.

use crate::args::{FitArgs, ModelChoice, ObjectiveChoice};
use crate::files::{read_dataset, with_model};
use crate::output::outln;
use crate::table::{robot_table, summary_table};
use anyhow::{Context, Result};
use softkin::{fit_dataset, FitOptions, FitsFile, Model, Objective, SampleFit};
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Datasets at least this large get a progress bar (on a terminal).
const PROGRESS_FROM: usize = 500;

/// The models `--representation` names.
fn models_of(choice: ModelChoice) -> Vec<Model> {
    match choice {
        ModelChoice::Pcc => vec![Model::Pcc],
        ModelChoice::Epcc => vec![Model::Epcc],
        ModelChoice::Hermite => vec![Model::Hermite],
        ModelChoice::All => Model::ALL.to_vec(),
    }
}

/// Refuses an output that is an input: the dataset being fitted (for CSV input, either file
/// of its pair) or the robot file ([`crate::files::check_output`]).
fn check_outputs(a: &FitArgs, models: &[Model]) -> Result<()> {
    let mut inputs: Vec<(&str, &Path)> = vec![("input dataset", a.dataset())];
    if let Some(r) = &a.robot {
        inputs.push(("robot file", r));
    }
    for &m in models {
        crate::files::check_output("--output", &output_path(a, m), &inputs)?;
    }
    Ok(())
}

/// What has been said on stderr, so that a rejection or a warning shared by several models is
/// said once.
#[derive(Default)]
struct Said {
    rejections: HashSet<(usize, String)>,
    warnings: HashSet<String>,
}

/// Prints one model's fits file: its rejections and first warning (once each across models),
/// the count of fits and the summary table.
fn report(file: &FitsFile, model: Model, output: &Path, total: usize, said: &mut Said) {
    for r in &file.rejected {
        if said.rejections.insert((r.index, r.reason.clone())) {
            eprintln!("rejected: {r}");
        }
    }
    let warned: Vec<&SampleFit> = file
        .samples
        .iter()
        .filter(|f| !f.warnings.is_empty())
        .collect();
    if let Some(first) = warned.first() {
        let line = format!("{}: {}", first.id, first.warnings[0]);
        // The base-frame warnings are the same for every representation: said once.
        if said.warnings.insert(line.clone()) {
            eprintln!(
                "warning: {} of {} {model} fits carry warnings (`warnings` in {}); the first, {line}",
                warned.len(),
                file.samples.len(),
                output.display()
            );
        }
    }
    let unconverged = file
        .samples
        .iter()
        .chain(
            file.robots
                .iter()
                .flat_map(|r| r.segments.iter().map(|s| &s.fit)),
        )
        .filter(|f| !f.converged)
        .count();
    outln!(
        "{model}: {} of {total} samples fitted{} → {}",
        file.samples.len() + file.robots.len(),
        if unconverged > 0 {
            format!(" ({unconverged} fit(s) did not meet the convergence test; see `converged`)")
        } else {
            String::new()
        },
        output.display()
    );
    if !file.samples.is_empty() {
        outln!("{}", summary_table(&file.samples));
    }
    if !file.robots.is_empty() {
        outln!("{}", robot_table(&file.robots));
    }
}

pub fn run(a: &FitArgs) -> Result<ExitCode> {
    let models = models_of(a.model);
    check_outputs(a, &models)?;
    let input = a.dataset();
    let mut loaded = read_dataset(input)?;
    if let Some(path) = &a.robot {
        let robot = crate::simulate::robot_of(path)?;
        take_mountings(&mut loaded, &robot, path);
    }
    let options = FitOptions {
        objective: match a.objective {
            ObjectiveChoice::MeanDeviation => Objective::MeanDeviation,
            ObjectiveChoice::LeastSquares => Objective::LeastSquares,
        },
        ..FitOptions::default()
    };
    let total = loaded.dataset.samples.len() + loaded.rejected.len();
    let mut said = Said::default();
    let mut any_rejected = false;
    let mut fitted = Vec::with_capacity(models.len());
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
            "file": input.display().to_string(),
            "samples": total,
            "source": loaded.dataset.source,
        });
        let file = fit_dataset(&loaded, model, &options, record, &tick);
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        any_rejected |= !file.rejected.is_empty();
        fitted.push((model, output, file));
    }
    // All files at the end, each by temp + rename: a `--representation all` stopped while
    // fitting leaves the old set whole, never one representation's fits of this dataset beside
    // another's of an older one; only the renames, microseconds apart, are not one step.
    for (_, output, file) in &fitted {
        // Streamed into the temporary file: the text is never held whole beside the fits.
        softkin::files::write_atomic_with(output, |w| file.write_json(w))
            .with_context(|| format!("cannot write {}", output.display()))?;
    }
    for (model, output, file) in &fitted {
        report(file, *model, output, total, &mut said);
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

/// Base frames from the robot's mountings for the backbone-only segments of every robot
/// sample ([`softkin::apply_mountings`]); a sample that does not fit the robot (another
/// segment count, no segments) is moved to the rejected ones, naming the robot file.
pub(crate) fn take_mountings(
    loaded: &mut softkin::LoadedDataset,
    robot: &softkin_sim::Robot,
    path: &Path,
) {
    let mountings: Vec<softkin::Frame> =
        robot.segments.iter().map(|s| s.mounting.frame()).collect();
    let indices = loaded.file_indices();
    let samples = std::mem::take(&mut loaded.dataset.samples);
    for (mut s, index) in samples.into_iter().zip(indices) {
        let applied = if s.is_robot() {
            softkin::apply_mountings(&mut s, &mountings)
        } else {
            Err("a one-actuator sample (no `segments`)".to_owned())
        };
        match applied {
            Ok(()) => loaded.dataset.samples.push(s),
            Err(e) => loaded.rejected.push(softkin::RejectedSample {
                index,
                id: Some(s.id.clone()),
                reason: format!(
                    "{e}: it does not fit the robot {} ({} segments)",
                    path.display(),
                    robot.segments.len()
                ),
            }),
        }
    }
    loaded.rejected.sort_by_key(|r| r.index);
}

fn output_path(a: &FitArgs, model: Model) -> PathBuf {
    match &a.output {
        Some(p) if a.model == ModelChoice::All => with_model(p, model.name()),
        Some(p) => p.clone(),
        None => {
            let stem = a
                .dataset()
                .file_stem()
                .map_or_else(|| "dataset".into(), |s| s.to_string_lossy().into_owned());
            Path::new(&format!("{stem}.{}.fits.json", model.name())).to_path_buf()
        }
    }
}
