//! `softkin ik`: the pressures that put a trained model's tip at target poses, for one target
//! or a trajectory, optionally re-simulated with the rod model (`--verify`).

use crate::args::IkArgs;
use crate::files::write_atomic;
use crate::learn::{load, load_robot_model};
use crate::output::outln;
use crate::simulate::{load_design, parse_pressure, robot_of, vec3};
use anyhow::{bail, Context, Result};
use serde_json::Value;
use softkin_learn::{
    csv_text_with, solve_targets, targets_from_csv_weighted, IkOptions, IkOutcome, IkReport,
    IkRequest, IkSettings, IkSolution, IkTarget, InputKind, InputSpec, InverseKinematics,
    RobotModel, RodCheck,
};
use softkin_sim::Robot;
use std::path::Path;
use std::process::ExitCode;

/// Exit status when some targets are not reached (all still written).
const NOT_REACHED: u8 = 3;

type Row = IkRequest;
type Outcome = IkOutcome;

/// What a run solves with: the solver, the inputs it takes and, for a robot model, where each
/// segment's inputs start and the robot of the re-simulation.
struct Solver {
    ik: InverseKinematics,
    spec: InputSpec,
    check: Option<RodCheck>,
    segment_inputs: Option<Vec<usize>>,
    verify_robot: Option<String>,
}

/// `softkin ik`.
pub fn run(a: &IkArgs) -> Result<ExitCode> {
    check_output(a)?;
    let gravity = a
        .gravity
        .as_ref()
        .map(|_| vec3(&a.gravity, "--gravity"))
        .transpose()?;
    let robot_model = RobotModel::is_robot_model(&a.model);
    if !robot_model && a.robot.is_some() {
        bail!(
            "--robot re-simulates a robot model; {} is one actuator's model (its design is \
             --design)",
            a.model.display()
        );
    }
    let Solver {
        mut ik,
        spec,
        check,
        segment_inputs,
        verify_robot,
    } = if robot_model {
        robot_solver(a, gravity)?
    } else {
        actuator_solver(a, gravity)?
    };
    let rows = rows(a)?;
    let outcomes = solve_targets(&mut ik, &rows, check.as_ref());
    warn_unverified(&outcomes);
    let names = &spec.names[..spec.actuation];
    let csv_out = a
        .output
        .as_deref()
        .is_some_and(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")));
    let text = if csv_out {
        csv_text_with(&rows, &outcomes, names, robot_model)
    } else {
        let settings = IkSettings {
            model: a.model.display().to_string(),
            tolerance: a.tolerance,
            tangent_weight: a.tangent_weight,
            gravity,
            verify_design: a.design.as_ref().map(|d| d.display().to_string()),
            normal_weight: a.normal_weight,
            rest: rest(a, &spec)?,
            segment_inputs,
            verify_robot,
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

/// The warning for a model trained under one gravity only, asked for another.
fn warn_gravity(spec: &InputSpec, gravity: Option<[f64; 3]>, verify: bool) {
    if let (Some(trained), Some(g), false) = (spec.gravity, gravity, spec.gravity_input) {
        if trained != g {
            eprintln!(
                "warning: the model was trained under gravity {trained:?} m/s² only and does not \
                 take it as an input: its pressures are for that gravity{}",
                if verify {
                    format!("; the re-simulation uses --gravity {g:?}")
                } else {
                    String::new()
                }
            );
        }
    }
}

/// The solver options of the flags; `norm` is the training range the box defaults to.
fn options(
    a: &IkArgs,
    spec: &InputSpec,
    norm: &softkin_learn::Normalisation,
    gravity: Option<[f64; 3]>,
) -> Result<IkOptions> {
    Ok(IkOptions {
        tolerance: a.tolerance,
        starts: a.starts,
        max_iterations: a.max_iterations,
        bounds: bounds(a, spec, norm)?,
        gravity,
        rest: rest(a, spec)?,
    })
}

/// One actuator's model: its solver and, with --verify, its design's rod model.
fn actuator_solver(a: &IkArgs, gravity: Option<[f64; 3]>) -> Result<Solver> {
    let model = load(&a.model, a.representation)?;
    let spec = model.input_spec().clone();
    warn_gravity(&spec, gravity, a.verify);
    let options = options(a, &spec, &model.metadata().normalisation, gravity)?;
    let ik = InverseKinematics::new(&model, &options)
        .with_context(|| format!("cannot solve with the model {}", a.model.display()))?;
    let check = a
        .verify
        .then(|| {
            let trained_on = &model.metadata().source;
            verifier(a.design.as_deref(), &a.model, &spec, trained_on, gravity)
        })
        .transpose()?;
    Ok(Solver {
        ik,
        spec,
        check,
        segment_inputs: None,
        verify_robot: None,
    })
}

/// A robot model: its solver (every chamber of every segment) and, with --verify, the rod
/// model of the whole robot: `--robot FILE` (refused unless it is the robot the model was
/// trained on), else the robot its training data record.
fn robot_solver(a: &IkArgs, gravity: Option<[f64; 3]>) -> Result<Solver> {
    if a.design.is_some() {
        bail!(
            "{} is a robot model: --verify re-simulates the whole robot, given by --robot FILE \
             (default: the robot the model records), not --design",
            a.model.display()
        );
    }
    let model = load_robot_model(&a.model, a.representation)?;
    let spec = model.input_spec().clone();
    warn_gravity(&spec, gravity, a.verify);
    let norm = &model.networks()[0].metadata().normalisation;
    let options = options(a, &spec, norm, gravity)?;
    let ik = InverseKinematics::of_robot(&model, &options)
        .with_context(|| format!("cannot solve with the robot model {}", a.model.display()))?;
    let source = softkin::Source::from(model.metadata().source.clone());
    let recorded = Robot::from_source(&source).map_err(|e| {
        anyhow::anyhow!(
            "the robot model {} records its robot incompletely: {e}",
            a.model.display()
        )
    })?;
    let robot = match (&a.robot, recorded) {
        (Some(file), _) => {
            let robot = robot_of(file)?;
            robot.check_against(&source).map_err(|e| {
                anyhow::anyhow!(
                    "--robot {}: not the robot the model {} was trained on: {e}",
                    file.display(),
                    a.model.display()
                )
            })?;
            Some(robot)
        }
        (None, recorded) => recorded,
    };
    let segment_inputs = robot
        .as_ref()
        .map(Robot::chamber_offsets)
        .or_else(|| model.segment_inputs());
    let (check, verify_robot) = if a.verify {
        let Some(robot) = robot else {
            bail!(
                "--verify: the robot model {} records no robot (its training data were not \
                 simulated by softkin): give the robot file with --robot FILE",
                a.model.display()
            );
        };
        if robot.chamber_count() != spec.actuation {
            bail!(
                "--verify: the robot has {} chambers, the model {}",
                robot.chamber_count(),
                spec.actuation
            );
        }
        let g = gravity.or(spec.gravity).unwrap_or_default();
        let name = a
            .robot
            .as_ref()
            .map_or_else(|| "recorded".to_string(), |f| f.display().to_string());
        (Some(RodCheck::robot(&robot, g)?), Some(name))
    } else {
        (None, None)
    };
    Ok(Solver {
        ik,
        spec,
        check,
        segment_inputs,
        verify_robot,
    })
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
fn bounds(
    a: &IkArgs,
    spec: &InputSpec,
    norm: &softkin_learn::Normalisation,
) -> Result<Option<Vec<(f64, f64)>>> {
    if a.min_pressure.is_none() && a.max_pressure.is_none() {
        return Ok(None);
    }
    if spec.kind != InputKind::Pressure {
        bail!(
            "--min-pressure/--max-pressure need a model trained on pressures; this one takes {}",
            spec.names[..spec.actuation].join(", ")
        );
    }
    let n = spec.actuation;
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

/// The rest of `--rest`: one pressure for every chamber, or one per chamber.
fn rest(a: &IkArgs, spec: &InputSpec) -> Result<Option<Vec<f64>>> {
    let Some(list) = &a.rest else {
        return Ok(None);
    };
    let n = spec.actuation;
    let p: Vec<f64> = list
        .iter()
        .map(|s| {
            if spec.kind == InputKind::Pressure {
                parse_pressure(s).context("--rest")
            } else {
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .with_context(|| format!("--rest: {s:?} is not a finite number"))
            }
        })
        .collect::<Result<_>>()?;
    match p.len() {
        1 => Ok(Some(vec![p[0]; n])),
        len if len == n => Ok(Some(p)),
        len => bail!("--rest has {len} values; give one for every chamber or {n} (one per input)"),
    }
}

/// The targets: `--target` (with `--tangent`, `--normal`) or the rows of `--targets`.
fn rows(a: &IkArgs) -> Result<Vec<Row>> {
    if let Some(path) = &a.targets {
        if a.tangent.is_some() || a.normal.is_some() {
            bail!(
                "--tangent and --normal go with --target; a --targets file gives tangents in \
                 columns tx,ty,tz and normals in nx,ny,nz"
            );
        }
        let text = crate::files::read_utf8(path)?;
        return targets_from_csv_weighted(
            &text,
            &path.display().to_string(),
            a.tangent_weight,
            a.normal_weight,
        )
        .map_err(anyhow::Error::msg);
    }
    let p = vec3(&a.target, "--target")?;
    let mut target = IkTarget::position(p);
    if let Some(t) = &a.tangent {
        target = target.with_tangent(vec3(&Some(t.clone()), "--tangent")?, a.tangent_weight);
    }
    if let Some(n) = &a.normal {
        target = target.with_normal(vec3(&Some(n.clone()), "--normal")?, a.normal_weight);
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
