//! `softkin plot`.

use crate::args::{PlotCommand, PlotErrorsArgs, PlotIkArgs, PlotShapeArgs, PlotTrainingArgs};
use crate::files::{check_output, read_dataset};
use crate::output::outln;
use anyhow::{bail, Context, Result};
use softkin::{FitsFile, FITS_FORMAT};
use softkin_plot::{
    load_caption, render_errors, render_ik, render_shape, render_training, ErrorSeries,
    IkTrajectory, LossHistory, ShapePlot,
};
use std::path::Path;
use std::process::ExitCode;

pub fn run(c: &PlotCommand) -> Result<ExitCode> {
    match c {
        PlotCommand::Shape(a) => shape(a)?,
        PlotCommand::Errors(a) => errors(a)?,
        PlotCommand::Training(a) => training(a)?,
        PlotCommand::Ik(a) => ik(a)?,
    }
    Ok(ExitCode::SUCCESS)
}

/// A plotting error, naming the input a value it cannot draw came from.
fn named(e: softkin_plot::PlotError, input: &Path) -> anyhow::Error {
    match e {
        softkin_plot::PlotError::Value(_) => anyhow::anyhow!("{}: {e}", input.display()),
        e => e.into(),
    }
}

fn ik(a: &PlotIkArgs) -> Result<()> {
    check_output("--output", &a.output, &[("IK results", &a.results)])?;
    render_ik(&ik_trajectory(&a.results)?, &a.output, a.size).map_err(|e| named(e, &a.results))?;
    outln!("wrote {}", a.output.display());
    Ok(())
}

/// The trajectory of a softkin-ik JSON file: its solved targets in order (rows that failed are
/// left out), with the true tips where `--verify` recorded them.
pub fn ik_trajectory(path: &Path) -> Result<IkTrajectory> {
    let text = crate::files::read_utf8(path)?;
    let doc: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not valid JSON", path.display()))?;
    if doc["format"] != "softkin-ik" {
        bail!(
            "{} is not a softkin-ik file (its format field must be \"softkin-ik\")",
            path.display()
        );
    }
    let report: softkin_learn::IkReport = serde_json::from_value(doc)
        .with_context(|| format!("{} is not a softkin-ik report", path.display()))?;
    trajectory_of(&report).with_context(|| path.display().to_string())
}

/// The trajectory of an IK report: its solved targets in order (rows that failed are left
/// out), with the true tips where the run re-simulated them.
pub fn trajectory_of(report: &softkin_learn::IkReport) -> Result<IkTrajectory> {
    let mut t = IkTrajectory {
        title: format!(
            "inverse kinematics: {}",
            // The model folder's name, not its path.
            Path::new(&report.model)
                .file_name()
                .map_or("model".into(), |n| n.to_string_lossy())
        ),
        names: report.input_names.clone(),
        pressures: true,
        ..IkTrajectory::default()
    };
    for (i, r) in report.results.iter().enumerate() {
        let (Some(goal), Some(tip)) = (r.target, r.position) else {
            continue; // a row that failed
        };
        t.pressures = r.pressure.is_some();
        let actuation = r
            .pressure
            .clone()
            .or_else(|| r.inputs.clone())
            .with_context(|| format!("result {} has no pressures", i + 1))?;
        t.targets.push(goal);
        t.model_tips.push(tip);
        t.true_tips
            .push(r.verified.as_ref().and_then(|v| v.position));
        t.actuation.push(actuation);
    }
    if t.targets.is_empty() {
        bail!("no solved target to draw");
    }
    Ok(t)
}

/// Read a softkin-fits file.
pub fn read_fits(path: &Path) -> Result<FitsFile> {
    let text = crate::files::read_text(path, "fits file")?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not valid JSON", path.display()))?;
    if value.get("format").and_then(|f| f.as_str()) != Some(FITS_FORMAT) {
        bail!(
            "{} is not a softkin-fits file (its format field must be \"{FITS_FORMAT}\")",
            path.display()
        );
    }
    serde_json::from_value(value)
        .with_context(|| format!("{} is a malformed fits file", path.display()))
}

fn shape(a: &PlotShapeArgs) -> Result<()> {
    let mut inputs: Vec<(&str, &Path)> = vec![("dataset", &a.dataset)];
    inputs.extend(a.fits.iter().map(|f| ("fits file", f.as_path())));
    check_output("--output", &a.output, &inputs)?;
    let plot = shape_plot(&a.dataset, &a.fits, a.sample.as_deref())?;
    render_shape(&plot, &a.output, a.size)?;
    outln!("wrote {}", a.output.display());
    Ok(())
}

/// The shape figure of one sample of `dataset` with the fits of `fits` files.
pub fn shape_plot(
    dataset: &Path,
    fits: &[std::path::PathBuf],
    sample: Option<&str>,
) -> Result<ShapePlot> {
    let loaded = read_dataset(dataset)?;
    let fits = fits
        .iter()
        .map(|f| Ok((f.display().to_string(), read_fits(f)?)))
        .collect::<Result<Vec<_>>>()?;
    shape_plot_of(
        &dataset.display().to_string(),
        &loaded.dataset,
        &fits,
        sample,
    )
}

/// The shape figure of one sample of `dataset` (named `name`) with the fits of the named fits
/// files.
pub fn shape_plot_of(
    name: &str,
    dataset: &softkin::Dataset,
    fits: &[(String, FitsFile)],
    sample: Option<&str>,
) -> Result<ShapePlot> {
    let samples = &dataset.samples;
    let s = match sample {
        Some(id) => samples.iter().find(|s| s.id == id).with_context(|| {
            let ids: Vec<&str> = samples.iter().take(5).map(|s| s.id.as_str()).collect();
            format!(
                "{name} has no sample {id:?} (its samples are {}{})",
                ids.join(", "),
                if samples.len() > 5 { ", …" } else { "" }
            )
        })?,
        None => samples
            .first()
            .with_context(|| format!("{name} has no usable sample"))?,
    };
    if s.is_robot() {
        let mut chosen = Vec::new();
        for (f, file) in fits {
            let fit = file.robots.iter().find(|x| x.id == s.id).with_context(|| {
                format!(
                    "{f} has no robot fit of sample {:?}: was it fitted to {name}?",
                    s.id
                )
            })?;
            chosen.push((f.clone(), fit.clone()));
        }
        let title = format!("{} — robot sample {}", file_name(name), s.id) + &load_caption(s);
        return Ok(ShapePlot::from_robot_fits(title, s, &chosen)?);
    }
    let mut chosen = Vec::new();
    for (f, file) in fits {
        let fit = file
            .samples
            .iter()
            .find(|x| x.id == s.id)
            .with_context(|| {
                format!(
                    "{f} has no fit of sample {:?}: was it fitted to {name}?",
                    s.id
                )
            })?;
        chosen.push((f.clone(), fit.clone()));
    }
    let title = format!("{} — sample {}", file_name(name), s.id) + &load_caption(s);
    Ok(ShapePlot::from_fits(title, s, &chosen)?)
}

fn file_name(path: &str) -> String {
    Path::new(path)
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

/// Per-model error series of `fits` files.
pub fn error_series(fits: &[std::path::PathBuf]) -> Result<Vec<ErrorSeries>> {
    let fits = fits
        .iter()
        .map(|f| Ok((f.display().to_string(), read_fits(f)?)))
        .collect::<Result<Vec<_>>>()?;
    error_series_of(&fits)
}

/// Per-model error series of the named fits files.
pub fn error_series_of(fits: &[(String, FitsFile)]) -> Result<Vec<ErrorSeries>> {
    let mut series = Vec::new();
    for (f, file) in fits {
        if !file.robots.is_empty() {
            bail!(
                "{f} holds robot fits ({} sample(s) with segments): plot errors draws one \
                 actuator's fits; draw a robot sample with `softkin plot shape` (its table is \
                 what `softkin fit` prints)",
                file.robots.len()
            );
        }
        series.push(ErrorSeries {
            name: file.model.to_string(),
            mean_deviation: file.samples.iter().map(|s| s.mean_deviation).collect(),
            tangent: file
                .samples
                .iter()
                .map(|s| s.tip_error_deg.tangent)
                .collect(),
            normal: file
                .samples
                .iter()
                .filter_map(|s| s.tip_error_deg.normal)
                .collect(),
            binormal: file
                .samples
                .iter()
                .filter_map(|s| s.tip_error_deg.binormal)
                .collect(),
        });
    }
    Ok(series)
}

fn errors(a: &PlotErrorsArgs) -> Result<()> {
    let inputs: Vec<(&str, &Path)> = a.fits.iter().map(|f| ("fits file", f.as_path())).collect();
    check_output("--output", &a.output, &inputs)?;
    render_errors(&error_series(&a.fits)?, &a.output, a.size)?;
    outln!("wrote {}", a.output.display());
    Ok(())
}

/// The loss history stored in a model folder's `model.json`.
pub fn loss_history(dir: &Path) -> Result<LossHistory> {
    let path = dir.join("model.json");
    let bytes = std::fs::read(&path).with_context(|| {
        format!(
            "cannot read {} (is {} a model folder written by softkin train?)",
            path.display(),
            dir.display()
        )
    })?;
    let text = crate::files::utf8(&path, bytes)?;
    let meta: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not valid JSON", path.display()))?;
    let name = dir.file_name().map_or_else(
        || dir.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    loss_history_of(&meta, &name).with_context(|| path.display().to_string())
}

/// The loss history of a model's metadata (`model.json`'s content), for the model `name`.
pub fn loss_history_of(meta: &serde_json::Value, name: &str) -> Result<LossHistory> {
    let history = meta
        .pointer("/training/history")
        .or_else(|| meta.get("history"))
        .and_then(|h| h.as_array())
        .context("no training history (field training.history)")?;
    let num = |e: &serde_json::Value, keys: &[&str]| {
        keys.iter().find_map(|k| e.get(*k).and_then(|v| v.as_f64()))
    };
    let mut h = LossHistory {
        // The model folder's name, not its path.
        title: format!(
            "training of {name} ({})",
            meta.get("representation")
                .and_then(|r| r.as_str())
                .unwrap_or("model")
        ),
        kept_epoch: meta
            .pointer("/training/best_epoch")
            .and_then(|v| v.as_f64()),
        ..LossHistory::default()
    };
    // The shape loss is in metres: drawn in mm.
    let shape = meta.pointer("/train_params/loss").and_then(|l| l.as_str()) == Some("shape");
    let scale = if shape {
        h.y_label = "shape error [mm] (mean over samples of the RMS point and tip error)".into();
        1e3
    } else {
        1.0
    };
    for (i, e) in history.iter().enumerate() {
        h.epochs.push(num(e, &["epoch"]).unwrap_or(i as f64 + 1.0));
        h.train.push(
            num(e, &["train_loss", "training_loss", "train"]).map_or(f64::NAN, |v| v * scale),
        );
        if let Some(v) = num(e, &["validation_loss", "val_loss", "validation"]) {
            h.validation.push(v * scale);
        }
    }
    if h.validation.len() != h.epochs.len() {
        h.validation.clear();
    }
    Ok(h)
}

fn training(a: &PlotTrainingArgs) -> Result<()> {
    check_output("--output", &a.output, &[("model folder", &a.model)])?;
    render_training(&loss_history(&a.model)?, &a.output, a.size).map_err(|e| named(e, &a.model))?;
    outln!("wrote {}", a.output.display());
    Ok(())
}
