//! `softkin ik`: the pressures that put a trained model's tip at target poses, for one target
//! or a trajectory, optionally re-simulated with the rod model (`--verify`).

use crate::args::IkArgs;
use crate::files::write_atomic;
use crate::learn::load;
use crate::output::outln;
use crate::simulate::{load_design, parse_pressure, vec3};
use anyhow::{bail, Context, Result};
use serde_json::Value;
use softkin_learn::{
    csv_text, solve_targets, targets_from_csv, IkOptions, IkOutcome, IkReport, IkRequest,
    IkSettings, IkSolution, IkTarget, InputKind, InputSpec, InverseKinematics, RodCheck,
};
use std::path::Path;
use std::process::ExitCode;

/// Exit status when some targets are not reached (all still written).
const NOT_REACHED: u8 = 3;

type Row = IkRequest;
type Outcome = IkOutcome;

/// `softkin ik`.
pub fn run(a: &IkArgs) -> Result<ExitCode> {
    let model = load(&a.model, a.representation)?;
    let spec = model.input_spec().clone();
    let csv_out = a
        .output
        .as_deref()
        .is_some_and(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")));
    check_output(a)?;
    let gravity = a
        .gravity
        .as_ref()
        .map(|_| vec3(&a.gravity, "--gravity"))
        .transpose()?;
    if let (Some(trained), Some(g), false) = (spec.gravity, gravity, spec.gravity_input) {
        if trained != g {
            eprintln!(
                "warning: the model was trained under gravity {trained:?} m/s² only and does not \
                 take it as an input: its pressures are for that gravity{}",
                if a.verify {
                    format!("; the re-simulation uses --gravity {g:?}")
                } else {
                    String::new()
                }
            );
        }
    }
    let options = IkOptions {
        tolerance: a.tolerance,
        starts: a.starts,
        max_iterations: a.max_iterations,
        bounds: bounds(a, &model)?,
        gravity,
    };
    let mut ik = InverseKinematics::new(&model, &options)
        .with_context(|| format!("cannot solve with the model {}", a.model.display()))?;
    let rows = rows(a)?;
    let check = a
        .verify
        .then(|| {
            let trained_on = &model.metadata().source;
            verifier(a.design.as_deref(), &a.model, &spec, trained_on, gravity)
        })
        .transpose()?;
    let outcomes = solve_targets(&mut ik, &rows, check.as_ref());
    warn_unverified(&outcomes);
    let names = &spec.names[..spec.actuation];
    let text = if csv_out {
        csv_text(&rows, &outcomes, names)
    } else {
        let settings = IkSettings {
            model: a.model.display().to_string(),
            tolerance: a.tolerance,
            tangent_weight: a.tangent_weight,
            gravity,
            verify_design: a.design.as_ref().map(|d| d.display().to_string()),
        };
        IkReport::new(&settings, &ik, &spec, &rows, &outcomes, check.as_ref()).to_json_string()
    };
    match &a.output {
        Some(path) => {
            write_atomic(path, &text)?;
            report(&rows, &outcomes, names, spec.kind);
            outln!("results → {}", path.display());
        }
        None => {
            for o in &outcomes {
                if let Err(e) = &o.solution {
                    eprintln!("error: {e}");
                }
            }
            crate::output::line(format_args!("{}", text.trim_end()));
        }
    }
    Ok(status(&rows, &outcomes))
}

/// The table's last lines: targets reached, and the re-simulated errors.
fn summary(rows: &[Row], outcomes: &[Outcome]) {
    let solved: Vec<&IkSolution> = outcomes
        .iter()
        .filter_map(|o| o.solution.as_ref().ok())
        .collect();
    let reached = solved.iter().filter(|s| s.reached).count();
    let bad = rows.len() - solved.len();
    outln!(
        "{reached} of {} target(s) reached{}{}",
        rows.len(),
        if rows.len() > 20 {
            " (the first 20 listed)"
        } else {
            ""
        },
        if bad > 0 {
            format!("; {bad} bad row(s) listed on stderr")
        } else {
            String::new()
        }
    );
    let true_errors: Vec<f64> = outcomes
        .iter()
        .filter_map(|o| {
            o.verified
                .as_ref()
                .and_then(|v| v.as_ref().ok())
                .map(|v| v.position_error)
        })
        .collect();
    if !true_errors.is_empty() {
        let mut sorted = true_errors.clone();
        sorted.sort_by(f64::total_cmp);
        outln!(
            "re-simulated with the rod model: true tip error at the pressures found median {:.4} mm, max {:.4} mm (the learned model's error made visible)",
            sorted[sorted.len() / 2] * 1e3,
            sorted[sorted.len() - 1] * 1e3
        );
    }
}

/// Refuses an `--output` that is one of the inputs.
fn check_output(a: &IkArgs) -> Result<()> {
    let Some(out) = &a.output else {
        return Ok(());
    };
    let mut inputs: Vec<(&str, &std::path::Path)> = vec![("model folder", &a.model)];
    if let Some(t) = &a.targets {
        inputs.push(("--targets file", t));
    }
    if let Some(d) = &a.design {
        inputs.push(("design file", d));
    }
    crate::files::check_output("--output", out, &inputs)
}

/// Say on stderr how many of the pressure sets found the rod model did not solve.
pub fn warn_unverified(outcomes: &[Outcome]) {
    let unverified = outcomes
        .iter()
        .filter(|o| matches!(o.verified, Some(Err(_))))
        .count();
    if unverified > 0 {
        eprintln!(
            "warning: the rod model did not solve {unverified} of the pressure sets found \
             (their `verified.failure` says why); the model's results are still written"
        );
    }
}

/// The box from --min-pressure / --max-pressure (one value for all chambers, or one per
/// chamber); the bound not given is the training range's.
fn bounds(a: &IkArgs, model: &softkin_learn::TrainedModel) -> Result<Option<Vec<(f64, f64)>>> {
    if a.min_pressure.is_none() && a.max_pressure.is_none() {
        return Ok(None);
    }
    let spec = model.input_spec();
    if spec.kind != InputKind::Pressure {
        bail!(
            "--min-pressure/--max-pressure need a model trained on pressures; this one takes {}",
            spec.names[..spec.actuation].join(", ")
        );
    }
    let n = spec.actuation;
    let norm = &model.metadata().normalisation;
    let per_chamber = |list: &Option<Vec<String>>,
                       flag: &str,
                       trained: &[f64]|
     -> Result<Vec<f64>> {
        match list {
            None if trained.len() >= n => Ok(trained[..n].to_vec()),
            None => bail!("the model records no training range (version 1): give both --min-pressure and --max-pressure"),
            Some(v) => {
                let p: Vec<f64> = v.iter().map(|s| parse_pressure(s).with_context(|| flag.to_string())).collect::<Result<_>>()?;
                match p.len() {
                    1 => Ok(vec![p[0]; n]),
                    len if len == n => Ok(p),
                    len => bail!("{flag} has {len} values; give one for every chamber or {n} (one per chamber)"),
                }
            }
        }
    };
    let lo = per_chamber(&a.min_pressure, "--min-pressure", &norm.input_min)?;
    let hi = per_chamber(&a.max_pressure, "--max-pressure", &norm.input_max)?;
    Ok(Some(lo.into_iter().zip(hi).collect()))
}

/// The targets: `--target` (with `--tangent`) or the rows of `--targets`.
fn rows(a: &IkArgs) -> Result<Vec<Row>> {
    if let Some(path) = &a.targets {
        if a.tangent.is_some() {
            bail!(
                "--tangent goes with --target; a --targets file gives tangents in columns tx,ty,tz"
            );
        }
        let text = crate::files::read_utf8(path)?;
        return targets_from_csv(&text, &path.display().to_string(), a.tangent_weight)
            .map_err(anyhow::Error::msg);
    }
    let p = vec3(&a.target, "--target")?;
    let mut target = IkTarget::position(p);
    if let Some(t) = &a.tangent {
        target = target.with_tangent(vec3(&Some(t.clone()), "--tangent")?, a.tangent_weight);
    }
    Ok(vec![Row {
        line: None,
        id: None,
        target: Ok(target),
    }])
}

/// The rod model of `--verify`: the model's own design (refused when its hash differs from the
/// one the model was trained on) under the run's gravity, or the training gravity.
pub fn verifier(
    design_file: Option<&Path>,
    model: &Path,
    spec: &InputSpec,
    trained_on: &Value,
    gravity: Option<[f64; 3]>,
) -> Result<RodCheck> {
    if spec.kind != InputKind::Pressure {
        bail!(
            "--verify re-simulates chamber pressures; this model takes {}",
            spec.names[..spec.actuation].join(", ")
        );
    }
    let design = load_design(design_file)?;
    // The model's training data says which design it learned: re-simulating another one
    // would report the distance between two actuators as the IK's error.
    let which = || {
        design_file.map_or_else(
            || "the built-in design (no --design given)".to_string(),
            |d| d.display().to_string(),
        )
    };
    let trained_on = softkin::Source::from(trained_on.clone());
    match trained_on.design_hash() {
        Some(h) if h != design.physics_hash() => bail!(
            "--verify: the model {} was trained on {} (design hash {h}), but {} hashes to \
             {}: give the model's own design with --design",
            model.display(),
            trained_on
                .design_name()
                .map_or_else(|| "another design".to_string(), |n| format!("\"{n}\"")),
            which(),
            design.physics_hash()
        ),
        Some(_) => {}
        None => eprintln!(
            "warning: --verify: the model {} records no design hash, so nothing checks that \
             {} is its design",
            model.display(),
            which()
        ),
    }
    if design.chambers.len() != spec.actuation {
        bail!(
            "--verify: the design has {} chambers, the model {}",
            design.chambers.len(),
            spec.actuation
        );
    }
    Ok(RodCheck::new(
        &design,
        gravity.or(spec.gravity).unwrap_or_default(),
    )?)
}

/// The printed report: each target (up to 20) and a summary, bad rows on stderr.
fn report(rows: &[Row], outcomes: &[Outcome], names: &[String], kind: InputKind) {
    let unit = if kind == InputKind::Pressure {
        " [mbar]"
    } else {
        ""
    };
    let verified = outcomes.iter().any(|o| o.verified.is_some());
    outln!(
        "{:>6}  {:<28} {:>10}  {:<8} {}",
        "target",
        format!("{}{unit}", names.join(", ")),
        "error [mm]",
        "reached",
        if verified { "true error [mm]" } else { "" }
    );
    for (i, (r, o)) in rows.iter().zip(outcomes).enumerate() {
        let label =
            r.id.clone()
                .or(r.line.map(|l| format!("l.{l}")))
                .unwrap_or_else(|| (i + 1).to_string());
        match &o.solution {
            Err(e) => eprintln!("error: {e}"),
            Ok(s) if i < 20 => {
                let scale = if kind == InputKind::Pressure {
                    1e-2
                } else {
                    1.0
                };
                let p: Vec<String> = s
                    .actuation
                    .iter()
                    .map(|v| format!("{:.2}", v * scale))
                    .collect();
                let t = match &o.verified {
                    Some(Ok(v)) => format!("{:.4}", v.position_error * 1e3),
                    Some(Err(e)) => e.clone(),
                    None => String::new(),
                };
                outln!(
                    "{label:>6}  {:<28} {:>10.6}  {:<8} {t}",
                    p.join(", "),
                    s.error * 1e3,
                    s.reached
                );
            }
            Ok(_) => {}
        }
    }
    summary(rows, outcomes);
}

/// 2 when a row was bad, else 3 when a target was not reached, else 0.
fn status(rows: &[Row], outcomes: &[Outcome]) -> ExitCode {
    if rows.iter().any(|r| r.target.is_err()) || outcomes.iter().any(|o| o.solution.is_err()) {
        ExitCode::from(2)
    } else if outcomes
        .iter()
        .any(|o| o.solution.as_ref().is_ok_and(|s| !s.reached))
    {
        eprintln!("some targets were not reached (their closest reachable poses are written): exit status {NOT_REACHED}");
        ExitCode::from(NOT_REACHED)
    } else {
        ExitCode::SUCCESS
    }
}
