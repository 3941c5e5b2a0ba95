//! `softkin fk`: a robot's forward kinematics rebuilt from its fits files.

use crate::args::{FkArgs, StationChoice};
use crate::files::write_atomic;
use crate::output::outln;
use crate::plot::read_fits;
use anyhow::{bail, Context, Result};
use serde_json::Value;
use softkin::{
    chain_of_fits, frame_from_column_major, Chain, Configuration, FittedSegment, FkRecord,
    FkReport, Frame, Model, RobotSampleFit, Stations, FK_FORMAT,
};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The most points per segment (a million frames is already a 130 MB file).
const MAX_POINTS: usize = 1_000_000;

/// Where `--at` takes the poses.
fn stations(a: &FkArgs) -> Stations {
    match a.at {
        StationChoice::Length => Stations::ArcLengthFraction,
        StationChoice::Parameter => Stations::CurveParameter,
    }
}

/// Segment `k` of `fit` (from `file`), or why it cannot be used.
fn part(fit: &RobotSampleFit, k: usize, model: Model, file: &Path) -> Result<FittedSegment> {
    FittedSegment::from_fit(fit, k, model).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))
}

/// The robot sample's forward kinematics.
fn record(a: &FkArgs, id: &str, parts: &[FittedSegment]) -> Result<FkRecord> {
    let chain = chain_of_fits(parts, a.measured_bases)?;
    let models: Vec<Model> = parts.iter().map(|p| p.model).collect();
    Ok(FkRecord::of_chain(
        id,
        &chain,
        &models,
        a.points,
        stations(a),
    )?)
}

/// The robot samples `--sample` picks from the first fits file (all by default).
fn ids_of<'a>(a: &'a FkArgs, files: &'a [(PathBuf, softkin::FitsFile)]) -> Result<Vec<&'a str>> {
    let (first_path, first) = &files[0];
    Ok(match &a.sample {
        Some(id) => {
            if !first.robots.iter().any(|r| &r.id == id) {
                let some: Vec<&str> = first.robots.iter().take(5).map(|r| r.id.as_str()).collect();
                bail!(
                    "{} has no robot sample {id:?} (its samples are {}{})",
                    first_path.display(),
                    some.join(", "),
                    if first.robots.len() > 5 { ", …" } else { "" }
                );
            }
            vec![id.as_str()]
        }
        None => first.robots.iter().map(|r| r.id.as_str()).collect(),
    })
}

/// The forward kinematics of sample `id`, its segments from the fits files (one file for
/// every segment, or one per segment in order).
fn sample_record(a: &FkArgs, files: &[(PathBuf, softkin::FitsFile)], id: &str) -> Result<FkRecord> {
    let fits: Vec<&RobotSampleFit> = files
        .iter()
        .map(|(path, f)| {
            f.robots.iter().find(|r| r.id == id).with_context(|| {
                format!(
                    "{} has no fit of sample {id:?} (it was rejected there, or the file is \
                     of another dataset)",
                    path.display()
                )
            })
        })
        .collect::<Result<_>>()?;
    let segments = fits[0].segments.len();
    if files.len() > 1 && files.len() != segments {
        bail!(
            "{} fits files given for sample {id:?} of {segments} segments: give one file \
             for every segment, or one per segment in order",
            files.len()
        );
    }
    let parts: Vec<FittedSegment> = (0..segments)
        .map(|k| {
            let j = if files.len() == 1 { 0 } else { k };
            part(fits[j], k, files[j].1.model, &files[j].0)
        })
        .collect::<Result<_>>()?;
    record(a, id, &parts).with_context(|| format!("sample {id:?}"))
}

pub fn run(a: &FkArgs) -> Result<ExitCode> {
    if a.points < 2 || a.points > MAX_POINTS {
        bail!("--points must be between 2 and {MAX_POINTS} (base and tip at least)");
    }
    if let Some(prediction) = &a.prediction {
        return run_prediction(a, prediction);
    }
    if let Some(out) = &a.output {
        let mut inputs: Vec<(&str, &Path)> =
            a.fits.iter().map(|f| ("fits file", f.as_path())).collect();
        if let Some(r) = &a.robot {
            inputs.push(("robot file", r));
        }
        crate::files::check_output("--output", out, &inputs)?;
    }
    let files: Vec<(PathBuf, softkin::FitsFile)> = a
        .fits
        .iter()
        .map(|f| Ok((f.clone(), read_fits(f)?)))
        .collect::<Result<_>>()?;
    let (first_path, first) = &files[0];
    if first.robots.is_empty() {
        bail!(
            "{} holds no robot fits ({} one-actuator fit(s)): fk rebuilds robots, from `softkin \
             fit` on a dataset whose samples have `segments`",
            first_path.display(),
            first.samples.len()
        );
    }
    let out = ids_of(a, &files)?
        .into_iter()
        .map(|id| sample_record(a, &files, id))
        .collect::<Result<Vec<_>>>()?;
    let report = FkReport {
        format: FK_FORMAT.into(),
        version: 1,
        fits: Some(a.fits.iter().map(|f| f.display().to_string()).collect()),
        prediction: None,
        bases: if a.measured_bases {
            "measured"
        } else {
            "chained"
        }
        .into(),
        mountings: None,
        stations: stations(a),
        samples: out,
    };
    let text = report.to_json_string();
    match &a.output {
        Some(path) => {
            write_atomic(path, &text)?;
            for s in &report.samples {
                let m = s.end_frame;
                outln!(
                    "{}: end at ({:.3}, {:.3}, {:.3}) mm, tangent ({:.4}, {:.4}, {:.4})",
                    s.id,
                    m[12] * 1e3,
                    m[13] * 1e3,
                    m[14] * 1e3,
                    m[8],
                    m[9],
                    m[10]
                );
            }
            outln!("forward kinematics → {}", path.display());
        }
        None => crate::output::line(format_args!("{}", text.trim_end())),
    }
    Ok(ExitCode::SUCCESS)
}

/// A prediction's JSON, its segments' curves and representations, and the mountings it records.
type ReadPrediction = (Value, Vec<Configuration>, Vec<Model>, Vec<Frame>);

/// A prediction file's segments: their curves and representations, and the mountings it
/// records; with the file's JSON.
fn read_prediction(path: &Path) -> Result<ReadPrediction> {
    let text = crate::files::read_text(path, "prediction")?;
    let doc: Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not valid JSON", path.display()))?;
    let at = |what: String| format!("{}: {what}", path.display());
    if doc.get("format").and_then(Value::as_str) != Some("softkin-prediction") {
        bail!(at(
            "not a softkin prediction (its `format` is not \"softkin-prediction\")".into()
        ));
    }
    let segments =
        doc.get("segments")
            .and_then(Value::as_array)
            .with_context(|| {
                at("a prediction of one actuator (no `segments`): fk rebuilds robots; predict with \
                a robot model (softkin train on a robot dataset)"
                .into())
            })?;
    if segments.is_empty() {
        bail!(at("`segments` is empty".into()));
    }
    let mut configs = Vec::with_capacity(segments.len());
    let mut models = Vec::with_capacity(segments.len());
    let mut mountings = Vec::with_capacity(segments.len() - 1);
    for (k, s) in segments.iter().enumerate() {
        let params: softkin::Params = serde_json::from_value(s["params"].clone())
            .map_err(|e| anyhow::anyhow!(at(format!("segments[{k}].params: {e}"))))?;
        let config = params.configuration().with_context(|| {
            at(format!(
                "segments[{k}].params do not make a curve (non-finite or out of range)"
            ))
        })?;
        models.push(config.model());
        configs.push(config);
        if k > 0 {
            let m: Vec<f64> = serde_json::from_value(s["mounting"].clone()).map_err(|_| {
                anyhow::anyhow!(at(format!(
                    "segments[{k}].mounting is missing or not 16 numbers (column-major)"
                )))
            })?;
            let m = <[f64; 16]>::try_from(m.as_slice())
                .ok()
                .and_then(|m| frame_from_column_major(&m))
                .with_context(|| at(format!("segments[{k}].mounting is not a rigid transform")))?;
            mountings.push(m);
        }
    }
    Ok((doc, configs, models, mountings))
}

/// The mountings of the robot file `robot_path`, checked to be of the prediction's robot
/// (`segments` segments, as many chambers as the prediction's pressures).
fn robot_mountings(
    robot_path: &Path,
    doc: &Value,
    segments: usize,
    path: &Path,
) -> Result<Vec<Frame>> {
    let robot = crate::simulate::robot_of(robot_path)?;
    if robot.segments.len() != segments {
        bail!(
            "{} has {} segments but the prediction {} has {}",
            robot_path.display(),
            robot.segments.len(),
            path.display(),
            segments
        );
    }
    let chambers = robot.chamber_count();
    // Pressure inputs are named p0, p1, …; a model of other inputs has none to count.
    let pressures = doc["input_names"].as_array().map_or(0, |n| {
        n.iter()
            .filter_map(Value::as_str)
            .filter(|s| {
                s.strip_prefix('p')
                    .is_some_and(|k| k.parse::<usize>().is_ok())
            })
            .count()
    });
    if pressures > 0 && pressures != chambers {
        bail!(
            "{} has {chambers} chambers but the prediction {} was made from {pressures} \
             pressures: it is of another robot",
            robot_path.display(),
            path.display()
        );
    }
    Ok(robot.mountings())
}

/// `fk --prediction`: the robot of a `softkin predict` prediction of a robot model, on its
/// model's mountings or (`--robot`) the robot description's.
fn run_prediction(a: &FkArgs, path: &Path) -> Result<ExitCode> {
    if let Some(out) = &a.output {
        let mut inputs: Vec<(&str, &Path)> = vec![("prediction", path)];
        if let Some(r) = &a.robot {
            inputs.push(("robot file", r));
        }
        crate::files::check_output("--output", out, &inputs)?;
    }
    if a.sample.is_some() || a.measured_bases {
        bail!("--sample and --measured-bases are for --fits; a prediction is one robot");
    }
    let (doc, configs, models, mut mountings) = read_prediction(path)?;
    let mut on = "the model's mountings (measured in its training data)".to_string();
    if let Some(robot_path) = &a.robot {
        mountings = robot_mountings(robot_path, &doc, configs.len(), path)?;
        on = format!("the mountings of {}", robot_path.display());
    }
    let chain = Chain::new(configs, mountings)?;
    let record = FkRecord::of_chain("prediction", &chain, &models, a.points, stations(a))?;
    let end = chain.end_pose();
    let report = FkReport {
        format: FK_FORMAT.into(),
        version: 1,
        fits: None,
        prediction: Some(path.display().to_string()),
        bases: "chained".into(),
        mountings: Some(if a.robot.is_some() { "robot" } else { "model" }.into()),
        stations: stations(a),
        samples: vec![record],
    };
    let text = report.to_json_string();
    match &a.output {
        Some(out) => {
            write_atomic(out, &text)?;
            let p = end.translation.vector * 1e3;
            let t = end.rotation * softkin::Vector3::z();
            outln!(
                "end at ({:.3}, {:.3}, {:.3}) mm, tangent ({:.4}, {:.4}, {:.4}), on {on}",
                p.x,
                p.y,
                p.z,
                t.x,
                t.y,
                t.z
            );
            outln!("forward kinematics → {}", out.display());
        }
        None => crate::output::line(format_args!("{}", text.trim_end())),
    }
    Ok(ExitCode::SUCCESS)
}
