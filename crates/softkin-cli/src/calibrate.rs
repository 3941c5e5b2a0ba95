//! `softkin calibrate`: fit the rod model's calibration terms to an FEA dataset of the same
//! design and write the calibrated design and a per-sample report.

use crate::args::CalibrateArgs;
use crate::files::{same_file, utf8, write_atomic};
use crate::output::outln;
use crate::simulate::load_design_text;
use anyhow::{anyhow, bail, Context, Result};
use serde_json::{json, Value};
use softkin_sim::design::fnv1a64;
use softkin_sim::{
    calibrate, tip_errors, CalibrateOptions, Calibration, CalibrationFit, CalibrationProvenance,
    Design, Reference, SolveOptions, TipError,
};
use std::collections::BTreeSet;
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

/// The solve a sample belongs to: its id up to the load level (`case-0007@0.50` → `case-0007`).
pub fn solve_of(id: &str) -> &str {
    id.split('@').next().unwrap_or(id)
}

/// Reference samples of a dataset for calibrating `design` (checks the design hash, failed and
/// unfinished cases, the samples' pressures and poses); returns (fitted, held out).
///
/// `partial` (a campaign collected before it finished): failed and unfinished cases are left
/// out instead of refused — every sample of a failed solve, so that a solve is used whole or not
/// at all — and held-out solves without samples are skipped; each is said on stderr.
pub fn references(
    ds: &softkin::Dataset,
    design: &Design,
    name: &str,
    partial: bool,
) -> Result<(Vec<Reference>, Vec<Reference>)> {
    let hash = design.physics_hash();
    match ds.source.design_hash() {
        None => bail!(
            "{name} records no design_hash in its source, so nothing says which design it was \
             made of; datasets of `softkin fea collect` and `softkin simulate` record it"
        ),
        Some(h) if h != hash => bail!(
            "{name} was made of another design ({} with hash {h}); this design ({}) hashes to \
             {hash}: calibrate a design on its own FEA",
            ds.source.design_name().unwrap_or("unnamed"),
            design.name
        ),
        Some(_) => {}
    }
    let fea = ds.source.fea();
    let unfinished: Vec<&str> = fea
        .and_then(|f| f.unfinished.as_ref())
        .map(|u| u.iter().map(String::as_str).collect())
        .unwrap_or_default();
    let failed: BTreeSet<&str> = ds.failed.iter().map(|f| solve_of(&f.id)).collect();
    if partial {
        if !failed.is_empty() {
            eprintln!(
                "note: {name}: left out {} failed solve(s): {}",
                failed.len(),
                failed.iter().copied().collect::<Vec<_>>().join(", ")
            );
        }
        if !unfinished.is_empty() {
            eprintln!(
                "note: {name}: {} case(s) were not finished when the campaign was collected \
                 (first: {}); calibrating on the {} finished",
                unfinished.len(),
                unfinished[0],
                ds.samples
                    .iter()
                    .map(|s| solve_of(&s.id))
                    .filter(|s| !failed.contains(s))
                    .collect::<BTreeSet<_>>()
                    .len()
            );
        }
    }
    if let Some(f) = ds.failed.first().filter(|_| !partial) {
        bail!(
            "{name}: case {} did not finish ({}){}; calibrate on a dataset whose every solve \
             finished (rerun or drop the case and collect again)",
            f.id,
            f.reason,
            if ds.failed.len() > 1 {
                format!(", and {} more", ds.failed.len() - 1)
            } else {
                String::new()
            }
        );
    }
    if let Some(u) = unfinished.first().filter(|_| !partial) {
        bail!(
            "{name}: case {u} is missing (not finished when the campaign was collected); finish \
             the campaign and collect again, or calibrate on the finished solves with --partial"
        );
    }
    let holdout: BTreeSet<String> = fea
        .and_then(|f| f.holdout.clone())
        .unwrap_or_default()
        .into_iter()
        .collect();
    let solves: BTreeSet<&str> = ds
        .samples
        .iter()
        .map(|s| solve_of(&s.id))
        .filter(|s| !(partial && failed.contains(s)))
        .collect();
    let missing: Vec<&str> = holdout
        .iter()
        .map(String::as_str)
        .filter(|h| !solves.contains(h))
        .collect();
    match missing.first() {
        Some(h) if !partial => {
            bail!("{name}: source.holdout names solve {h}, which has no sample in the dataset")
        }
        Some(_) => eprintln!(
            "note: {name}: held-out solve(s) without samples skipped: {}",
            missing.join(", ")
        ),
        None => {}
    }
    let (mut fit, mut held) = (Vec::new(), Vec::new());
    for s in &ds.samples {
        if !solves.contains(solve_of(&s.id)) {
            continue;
        }
        if s.pressure.len() != design.chambers.len() {
            bail!(
                "{name}: sample {}: {} pressures for a design with {} chambers",
                s.id,
                s.pressure.len(),
                design.chambers.len()
            );
        }
        let r = Reference::from_sample(s).map_err(|e| anyhow!("{name}: sample {}: {e}", s.id))?;
        if holdout.contains(&r.solve) {
            held.push(r);
        } else {
            fit.push(r);
        }
    }
    if fit.is_empty() {
        bail!("{name} has no samples to fit (every solve is held out, or there are none)");
    }
    Ok((fit, held))
}

/// Mean and maximum tip error (fraction of `length`) and mean tangent error (degrees).
fn summary(errors: &[TipError], length: f64) -> Value {
    if errors.is_empty() {
        return Value::Null;
    }
    let n = errors.len() as f64;
    let tip: Vec<f64> = errors.iter().map(|e| e.position / length).collect();
    let ang: Vec<f64> = errors.iter().map(|e| e.tangent.to_degrees()).collect();
    json!({
        "samples": errors.len(),
        "tip_error_mean": tip.iter().sum::<f64>() / n,
        "tip_error_max": tip.iter().copied().fold(0.0, f64::max),
        "tangent_error_mean_deg": ang.iter().sum::<f64>() / n,
        "tangent_error_max_deg": ang.iter().copied().fold(0.0, f64::max),
    })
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

fn row(label: &str, v: &Value) -> String {
    if v.is_null() {
        return format!("{label:<26} {:>9} {:>9} {:>10} {:>10}", "-", "-", "-", "-");
    }
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    format!(
        "{label:<26} {:>8.2}% {:>8.2}% {:>9.2}° {:>9.2}°",
        100.0 * f("tip_error_mean"),
        100.0 * f("tip_error_max"),
        f("tangent_error_mean_deg"),
        f("tangent_error_max_deg")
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

/// The fit and the tip errors of the rod with and without the fitted terms, on the fitted and
/// on the held-out references.
struct Outcome {
    fit: CalibrationFit,
    fit_refs: Vec<Reference>,
    held_refs: Vec<Reference>,
    held_cal: Vec<TipError>,
    held_uncal: Vec<TipError>,
}

impl Outcome {
    /// Distinct solves of the fitted and of the held-out references.
    fn solves(&self) -> (usize, usize) {
        let count = |refs: &[Reference]| {
            refs.iter()
                .map(|r| r.solve.as_str())
                .collect::<BTreeSet<_>>()
                .len()
        };
        (count(&self.fit_refs), count(&self.held_refs))
    }

    /// The errors the provenance quotes: held out where there are held-out solves, else fitted.
    fn check(&self) -> &[TipError] {
        if self.held_cal.is_empty() {
            &self.fit.fitted
        } else {
            &self.held_cal
        }
    }
}

/// Calibrates `design` on the references of `ds` and measures the result on both splits.
fn calibrate_on(
    a: &CalibrateArgs,
    design: &Design,
    ds: &softkin::Dataset,
    name: &str,
) -> Result<Outcome> {
    let (fit_refs, held_refs) = references(ds, design, name, a.partial)?;
    if fit_refs.iter().all(|r| r.gravity.iter().all(|&g| g == 0.0)) {
        bail!(
            "{name}: no sample has gravity; under pressure alone a factor on the chamber force \
             and the same factor on the bending and axial stiffness give the same shapes, so \
             the terms cannot be told apart (a fit would wander off to any scale). Calibrate on \
             a campaign with a known load beside the pressures: `softkin fea … --gravity \
             0,-9.81,0` (gravity across the axis)"
        );
    }
    let solve = SolveOptions {
        steps: a.steps,
        ..SolveOptions::default()
    };
    let opts = CalibrateOptions {
        solve: solve.clone(),
        max_iterations: a.max_iterations,
        ..CalibrateOptions::default()
    };
    let fit = calibrate(design, &fit_refs, &opts).map_err(|e| anyhow!("{name}: {e}"))?;
    let mut uncal = design.clone();
    uncal.calibration = None;
    let mut cal = design.clone();
    cal.calibration = Some(fit.terms.clone());
    let held_cal = tip_errors(&cal, &held_refs, &solve).map_err(|e| anyhow!("{name}: {e}"))?;
    let held_uncal = tip_errors(&uncal, &held_refs, &solve).map_err(|e| anyhow!("{name}: {e}"))?;
    Ok(Outcome {
        fit,
        fit_refs,
        held_refs,
        held_cal,
        held_uncal,
    })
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
    let s_check = summary(o.check(), design.length);
    let (solves, held_out_solves) = o.solves();
    let provenance = CalibrationProvenance {
        dataset: name.to_string(),
        dataset_hash: hash.to_string(),
        samples: o.fit_refs.len(),
        solves,
        held_out_solves,
        tip_error_mean: s_check["tip_error_mean"].as_f64(),
        tip_error_max: s_check["tip_error_max"].as_f64(),
        tangent_error_mean_deg: s_check["tangent_error_mean_deg"].as_f64(),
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

/// One row per reference of the report's `samples`: its tip errors with and without the terms.
fn sample_rows(
    refs: &[Reference],
    c: &[TipError],
    u: &[TipError],
    split: &str,
    length: f64,
) -> Vec<Value> {
    refs.iter()
        .zip(c.iter().zip(u))
        .map(|(r, (c, u))| {
            json!({
                "id": r.id,
                "solve": r.solve,
                "split": split,
                "pressure": r.pressure,
                "gravity": r.gravity,
                "tip_error": c.position,
                "tip_error_fraction": c.position / length,
                "tangent_error_deg": c.tangent.to_degrees(),
                "uncalibrated_tip_error": u.position,
                "uncalibrated_tip_error_fraction": u.position / length,
                "uncalibrated_tangent_error_deg": u.tangent.to_degrees(),
            })
        })
        .collect()
}

/// The calibration report (`softkin-calibration-report` version 1, docs/formats.md).
fn report(design: &Design, o: &Outcome, (name, hash): (&str, &str)) -> Value {
    let length = design.length;
    let (solves, held_out_solves) = o.solves();
    let mut samples = sample_rows(
        &o.fit_refs,
        &o.fit.fitted,
        &o.fit.fitted_uncalibrated,
        "fitted",
        length,
    );
    samples.extend(sample_rows(
        &o.held_refs,
        &o.held_cal,
        &o.held_uncal,
        "held_out",
        length,
    ));
    let t = &o.fit.terms;
    json!({
        "format": "softkin-calibration-report",
        "version": 1,
        "design": design.name,
        "design_hash": design.physics_hash(),
        "dataset": name,
        "dataset_hash": hash,
        "terms": {
            "bending_stiffness": t.bending_stiffness,
            "axial_stiffness": t.axial_stiffness,
            "chamber_force": t.chamber_force,
            "chamber_force_growth": t.chamber_force_growth,
            "chamber_force_coupling": t.chamber_force_coupling,
        },
        "fit": { "evaluations": o.fit.iterations, "rms_scaled_residual": o.fit.rms },
        "summary": {
            "fitted": {
                "solves": solves,
                "calibrated": summary(&o.fit.fitted, length),
                "uncalibrated": summary(&o.fit.fitted_uncalibrated, length),
            },
            "held_out": {
                "solves": held_out_solves,
                "calibrated": summary(&o.held_cal, length),
                "uncalibrated": summary(&o.held_uncal, length),
            },
        },
        "samples": samples,
    })
}

/// Prints the fitted terms and the table of tip errors with and without them.
fn print_summary(design: &Design, o: &Outcome, report: &Value) {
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
    let r = &report["summary"];
    for (label, split, which) in [
        ("fitted, uncalibrated", "fitted", "uncalibrated"),
        ("fitted, calibrated", "fitted", "calibrated"),
        ("held out, uncalibrated", "held_out", "uncalibrated"),
        ("held out, calibrated", "held_out", "calibrated"),
    ] {
        outln!("{}", row(label, &r[split][which]));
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
    let outcome = calibrate_on(a, &design, &ds, &name)?;
    let text = calibrated_text(
        &design_text,
        &design,
        &outcome,
        (&name, &hash),
        &report_path,
    )?;
    let report = report(&design, &outcome, (&name, &hash));
    let report_text = serde_json::to_string_pretty(&report)? + "\n";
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
