//! `softkin calibrate`: fit the rod model's calibration terms to an FEA dataset of the same
//! design and write the calibrated design and a per-sample report.

use crate::args::CalibrateArgs;
use crate::files::{same_file, utf8, write_atomic};
use crate::output::outln;
use crate::simulate::load_design_text;
use anyhow::{anyhow, bail, Context, Result};
use softkin_sim::against_fea::{calibrate_on, CalibrationReport, ErrorSummary, Outcome};
use softkin_sim::design::fnv1a64;
use softkin_sim::{Calibration, CalibrationProvenance, Design};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `D-calibrated.toml` → `D-calibrated.report.json`.
fn default_report(output: &Path) -> PathBuf {
    let stem = output.file_stem().map_or_else(
        || "calibration".into(),
        |s| s.to_string_lossy().into_owned(),
    );
    output.with_file_name(format!("{stem}.report.json"))
}

/// The design text with its `[calibration]` tables replaced by `table` (comments elsewhere
/// kept).
pub fn with_calibration(text: &str, table: &str) -> String {
    const HEADING: &str =
        "# Rod-model terms fitted to FEA of this design by `softkin calibrate` (see its report).";
    let mut out = String::new();
    let mut skipping = false;
    for line in text.lines() {
        let head = line.trim_start();
        // The heading of an earlier calibration goes with its table: recalibrating a
        // calibrated design leaves one.
        if head == HEADING {
            continue;
        }
        if head.starts_with('[') {
            let name = head
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim();
            skipping = name == "calibration" || name.starts_with("calibration.");
        }
        if !skipping {
            out.push_str(line);
            out.push('\n');
        }
    }
    while out.ends_with("\n\n") {
        out.pop();
    }
    out.push('\n');
    out.push_str(HEADING);
    out.push('\n');
    out.push_str(table);
    out
}

fn row(label: &str, v: Option<ErrorSummary>) -> String {
    let Some(v) = v else {
        return format!("{label:<26} {:>9} {:>9} {:>10} {:>10}", "-", "-", "-", "-");
    };
    format!(
        "{label:<26} {:>8.2}% {:>8.2}% {:>9.2}° {:>9.2}°",
        100.0 * v.tip_error_mean,
        100.0 * v.tip_error_max,
        v.tangent_error_mean_deg,
        v.tangent_error_max_deg
    )
}

/// Refuses an output (`--output`, the report) that is an input, or both outputs in one file.
fn check_outputs(a: &CalibrateArgs, report_path: &Path) -> Result<()> {
    let mut inputs: Vec<(&str, &Path)> = vec![("FEA dataset", &a.fea)];
    if let Some(d) = &a.design {
        inputs.push(("design file", d));
    }
    crate::files::check_output("--output", &a.output, &inputs)?;
    crate::files::check_output("--report", report_path, &inputs)?;
    if same_file(&a.output, report_path) {
        bail!(
            "--output and --report name the same file {}",
            a.output.display()
        );
    }
    Ok(())
}

/// The FEA dataset at `path` and the hash of its bytes (one read: a calibration dataset is
/// JSON, the only form that records the design hash it needs); refused if any sample is invalid.
fn read_fea(path: &Path) -> Result<(String, softkin::Dataset)> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).with_context(|| format!("cannot read dataset {name}"))?;
    let hash = fnv1a64(&bytes);
    let loaded =
        softkin::Dataset::from_json_str(&utf8(path, bytes)?).with_context(|| name.clone())?;
    if let Some(r) = loaded.rejected.first() {
        bail!("{name}: {r}; calibrate on a dataset whose every sample is valid");
    }
    crate::files::refuse_robots(path, &loaded.dataset, "calibrate")?;
    let kind = loaded.dataset.source.kind();
    if kind != Some("fea") {
        bail!(
            "{name} is not an FEA dataset (its source.kind is {}): --fea takes what `softkin fea \
             collect` wrote; calibrating the rod on the rod's own output would fit nothing",
            kind.map_or_else(|| "missing".to_string(), |k| format!("`{k}`"))
        );
    }
    Ok((hash, loaded.dataset))
}

/// The design file's text with the fitted terms and their provenance, checked to read back as
/// the same design with exactly these terms.
fn calibrated_text(
    design_text: &str,
    design: &Design,
    o: &Outcome,
    (name, hash): (&str, &str),
    report_path: &Path,
) -> Result<String> {
    let s_check = ErrorSummary::of(o.check(), design.length);
    let (solves, held_out_solves) = o.solves();
    let provenance = CalibrationProvenance {
        dataset: name.to_string(),
        dataset_hash: hash.to_string(),
        samples: o.fit_refs.len(),
        solves,
        held_out_solves,
        tip_error_mean: s_check.map(|s| s.tip_error_mean),
        tip_error_max: s_check.map(|s| s.tip_error_max),
        tangent_error_mean_deg: s_check.map(|s| s.tangent_error_mean_deg),
        report: Some(report_path.display().to_string()),
    };
    let terms = Calibration {
        provenance: Some(provenance),
        ..o.fit.terms.clone()
    };
    let text = with_calibration(design_text, &terms.to_toml_string());
    let back = Design::from_toml_str(&text)
        .map_err(|e| anyhow!("internal: the calibrated design does not read back: {e}"))?;
    if back.calibration.as_ref() != Some(&terms) || back.physics_hash() != design.physics_hash() {
        bail!("internal: the calibrated design does not read back with the fitted terms");
    }
    Ok(text)
}

/// Prints the fitted terms and the table of tip errors with and without them.
fn print_summary(design: &Design, o: &Outcome, report: &CalibrationReport) {
    let t = &o.fit.terms;
    let (solves, held_out_solves) = o.solves();
    outln!(
        "calibrated {} on {} samples of {} solves ({} held out): bending_stiffness {:.4}, \
         axial_stiffness {:.4}, chamber_force {:.4}, chamber_force_growth {:.4}, \
         chamber_force_coupling {:.4}",
        design.name,
        o.fit_refs.len(),
        solves,
        held_out_solves,
        t.bending_stiffness,
        t.axial_stiffness,
        t.chamber_force,
        t.chamber_force_growth,
        t.chamber_force_coupling
    );
    outln!(
        "{:<26} {:>9} {:>9} {:>10} {:>10}",
        "rod against FEA",
        "tip mean",
        "tip max",
        "angle mean",
        "angle max"
    );
    let r = &report.summary;
    for (label, v) in [
        ("fitted, uncalibrated", r.fitted.uncalibrated),
        ("fitted, calibrated", r.fitted.calibrated),
        ("held out, uncalibrated", r.held_out.uncalibrated),
        ("held out, calibrated", r.held_out.calibrated),
    ] {
        outln!("{}", row(label, v));
    }
}

pub fn run(a: &CalibrateArgs) -> Result<ExitCode> {
    let report_path = a
        .report
        .clone()
        .unwrap_or_else(|| default_report(&a.output));
    check_outputs(a, &report_path)?;
    let (design_text, design) = load_design_text(a.design.as_deref())?;
    let name = a.fea.display().to_string();
    let (hash, ds) = read_fea(&a.fea)?;
    let outcome = calibrate_on(
        &design,
        (&ds, &name),
        a.partial,
        (a.steps, a.max_iterations),
        &mut |n| eprintln!("note: {n}"),
    )?;
    let text = calibrated_text(
        &design_text,
        &design,
        &outcome,
        (&name, &hash),
        &report_path,
    )?;
    let report = CalibrationReport::new(&design, &outcome, (&name, &hash));
    let report_text = report.to_json_string();
    write_atomic(&a.output, &text)?;
    write_atomic(&report_path, &report_text)?;
    print_summary(&design, &outcome, &report);
    outln!(
        "wrote {} and {} (tip errors in % of the length {} m)",
        a.output.display(),
        report_path.display(),
        design.length
    );
    Ok(ExitCode::SUCCESS)
}
