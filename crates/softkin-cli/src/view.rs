//! `softkin view`: an interactive 3-D view of a dataset in one self-contained HTML page.

use crate::args::ViewArgs;
use crate::files::{check_output, read_dataset};
use crate::output::outln;
use crate::plot::{ik_trajectory, read_fits};
use anyhow::{bail, Context, Result};
use softkin::{FitsFile, FkReport, FK_FORMAT};
use softkin_plot::{render_view, IkTrajectory, View, ViewOptions};
use std::path::Path;
use std::process::ExitCode;

pub fn run(a: &ViewArgs) -> Result<ExitCode> {
    let html = a
        .output
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("html") || e.eq_ignore_ascii_case("htm"));
    if !html {
        bail!(
            "--output {}: the view's file name must end in .html",
            a.output.display()
        );
    }
    let mut inputs: Vec<(&str, &Path)> = vec![("dataset", &a.dataset)];
    inputs.extend(a.fits.iter().map(|f| ("fits file", f.as_path())));
    if let Some(fk) = &a.fk {
        inputs.push(("forward-kinematics file", fk));
    }
    if let Some(ik) = &a.ik {
        inputs.push(("IK results", ik));
    }
    check_output("--output", &a.output, &inputs)?;
    let loaded = read_dataset(&a.dataset)?;
    if !loaded.rejected.is_empty() {
        eprintln!(
            "note: {} rejected sample(s) of {} are not shown (the first: {})",
            loaded.rejected.len(),
            a.dataset.display(),
            loaded.rejected[0]
        );
    }
    let fits = a
        .fits
        .iter()
        .map(|f| Ok((f.display().to_string(), read_fits(f)?)))
        .collect::<Result<Vec<_>>>()?;
    let fk =
        a.fk.as_ref()
            .map(|f| Ok::<_, anyhow::Error>((f.display().to_string(), read_fk(f)?)))
            .transpose()?;
    let ik = a.ik.as_deref().map(ik_trajectory).transpose()?;
    let name = a.dataset.display().to_string();
    let fk = fk.as_ref().map(|(f, r)| (f.as_str(), r));
    write(
        &a.output,
        (&name, &loaded.dataset),
        &fits,
        fk,
        ik,
        a.sample.as_deref(),
    )?;
    Ok(ExitCode::SUCCESS)
}

/// Writes the view of `dataset` (with its name) to `output`: the models of `fits` (each named by
/// its file), a robot's forward kinematics `fk` (named by its file), an IK trajectory, opening on
/// `sample`; says what it wrote.
pub fn write(
    output: &Path,
    (name, dataset): (&str, &softkin::Dataset),
    fits: &[(String, FitsFile)],
    fk: Option<(&str, &FkReport)>,
    ik: Option<IkTrajectory>,
    sample: Option<&str>,
) -> Result<()> {
    let options = ViewOptions {
        first: sample.map(str::to_owned),
        ..ViewOptions::default()
    };
    let mut view = View::of_dataset(name, dataset, fits, fk, &options)?;
    view.ik = ik;
    render_view(&view, output)?;
    let bytes = std::fs::metadata(output).map_or(0, |m| m.len());
    outln!(
        "wrote {} ({} of {} samples, {:.1} MB; open it in a browser, no network needed)",
        output.display(),
        view.samples.len(),
        dataset.samples.len(),
        bytes as f64 / 1e6
    );
    if !view.note.is_empty() {
        outln!("  {}", view.note);
    }
    Ok(())
}

/// Read a softkin-fk file.
pub fn read_fk(path: &Path) -> Result<FkReport> {
    let text = crate::files::read_text(path, "forward-kinematics file")?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not valid JSON", path.display()))?;
    if value.get("format").and_then(|f| f.as_str()) != Some(FK_FORMAT) {
        bail!(
            "{} is not a softkin-fk file (its format field must be \"{FK_FORMAT}\")",
            path.display()
        );
    }
    serde_json::from_value(value)
        .with_context(|| format!("{} is a malformed softkin-fk file", path.display()))
}
