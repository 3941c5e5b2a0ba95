//! The rod against FEA: every sample of an FEA dataset re-solved by the rod model with and
//! without the design's calibration, judged by tip position, tip tangent and backbone deviation,
//! split into the solves the calibration was fitted to and those it held out
//! (`source.holdout`). `softkin demo` shows it for the built-in design on its committed FEA
//! reference.

use crate::calibrate::solve_of;
use anyhow::{bail, Context, Result};
use serde_json::{json, Value};
use softkin::{Dataset, Point3, Sample, Vector3};
use softkin_plot::{ShapePlot, TipTriad};
use softkin_sim::{Design, LoadCase, Simulator, Solution, SolveOptions};
use std::collections::BTreeSet;

/// How the rod reproduces one FEA sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Error {
    /// Distance between the tips `[m]`.
    pub tip: f64,
    /// Angle between the tip tangents `[deg]`.
    pub tangent: f64,
    /// Mean distance of the FEA backbone's points from the rod's centre line `[m]`.
    pub mean_deviation: f64,
}

/// One FEA sample and the rod's errors on it, calibrated and uncalibrated.
#[derive(Debug, Clone)]
pub struct Row {
    /// The sample's id (`case-0007@0.50`).
    pub id: String,
    /// Whether its solve was held out of the calibration.
    pub held_out: bool,
    /// Chamber pressures `[Pa]` and gravity `[m/s²]`.
    pub load: (Vec<f64>, [f64; 3]),
    /// The design's rod as given (its calibration), and without any calibration.
    pub calibrated: Error,
    pub uncalibrated: Error,
}

fn centre_line(sol: &Solution) -> Vec<Point3> {
    sol.backbone
        .iter()
        .map(|p| Point3::new(p[0], p[1], p[2]))
        .collect()
}

/// The rod's errors against one FEA sample's condensed backbone and reference tip frame.
fn error_of(
    (backbone, frame): (&softkin::Backbone, &softkin::ReferenceFrame),
    sol: &Solution,
) -> Error {
    let line = centre_line(sol);
    let tip = backbone
        .points
        .last()
        .map_or(Vector3::zeros(), |p| p.coords);
    let n = backbone.points.len().max(1) as f64;
    Error {
        tip: (Vector3::from(sol.tip_position()) - tip).norm(),
        tangent: softkin::angle_between(&Vector3::from(sol.tip_tangent()), &frame.t).to_degrees(),
        mean_deviation: backbone
            .points
            .iter()
            .map(|p| softkin::distance_to_polyline(p, &line))
            .sum::<f64>()
            / n,
    }
}

fn case_of(s: &Sample) -> LoadCase {
    LoadCase::pressures(s.pressure.clone()).with_gravity([s.gravity.x, s.gravity.y, s.gravity.z])
}

/// The rod (with `design`'s calibration and without) on every sample of `fea`, a dataset of
/// the same design (refused otherwise).
pub fn compare(design: &Design, fea: &Dataset, name: &str) -> Result<Vec<Row>> {
    let hash = design.physics_hash();
    match fea.source.design_hash() {
        Some(h) if h == hash => {}
        other => bail!(
            "{name} is not FEA of the design {:?} (its design hash {}, the design's {hash})",
            design.name,
            other.unwrap_or("is missing")
        ),
    }
    let holdout: BTreeSet<&str> = fea
        .source
        .fea()
        .and_then(|f| f.holdout.as_ref())
        .map(|h| h.iter().map(String::as_str).collect())
        .unwrap_or_default();
    let mut uncal = design.clone();
    uncal.calibration = None;
    let opts = SolveOptions::default();
    let (cal_sim, uncal_sim) = (
        Simulator::new(design, &opts)?,
        Simulator::new(&uncal, &opts)?,
    );
    let mut rows = Vec::new();
    for s in &fea.samples {
        let case = case_of(s);
        // Condensed once, judged against both rods.
        let (backbone, frame) = s
            .condense()
            .map_err(|e| anyhow::anyhow!("{name}: sample {}: {e}", s.id))?;
        if backbone.points.is_empty() {
            bail!("{name}: sample {} has no backbone", s.id);
        }
        let solve = |sim: &Simulator| -> Result<Error> {
            let sol = sim
                .solve(&case)
                .with_context(|| format!("the rod on {name} sample {}", s.id))?;
            Ok(error_of((&backbone, &frame), &sol))
        };
        rows.push(Row {
            id: s.id.clone(),
            held_out: holdout.contains(solve_of(&s.id)),
            load: (s.pressure.clone(), [s.gravity.x, s.gravity.y, s.gravity.z]),
            calibrated: solve(&cal_sim)?,
            uncalibrated: solve(&uncal_sim)?,
        });
    }
    Ok(rows)
}

/// Mean and max of tip error (fraction of `length`) and tangent error, and the mean backbone
/// deviation, of `errors`.
fn summary(errors: &[Error], length: f64) -> Option<[f64; 5]> {
    if errors.is_empty() {
        return None;
    }
    let n = errors.len() as f64;
    let max = |f: &dyn Fn(&Error) -> f64| errors.iter().map(f).fold(0.0, f64::max);
    let mean = |f: &dyn Fn(&Error) -> f64| errors.iter().map(f).sum::<f64>() / n;
    Some([
        mean(&|e| e.tip) / length,
        max(&|e| e.tip) / length,
        mean(&|e| e.tangent),
        max(&|e| e.tangent),
        mean(&|e| e.mean_deviation),
    ])
}

/// The table: per split, the uncalibrated and the calibrated rod; then every held-out sample at
/// its full load.
pub fn table(rows: &[Row], length: f64) -> String {
    let mut out = format!(
        "{:<28} {:>8} {:>9} {:>9} {:>11} {:>10} {:>13}\n",
        "rod against FEA",
        "samples",
        "tip mean",
        "tip max",
        "angle mean",
        "angle max",
        "backbone [mm]"
    );
    for (split, held) in [("fitted", false), ("held out", true)] {
        let of: Vec<&Row> = rows.iter().filter(|r| r.held_out == held).collect();
        for (label, pick) in [
            (
                "uncalibrated",
                (|r: &Row| r.uncalibrated) as fn(&Row) -> Error,
            ),
            ("calibrated", |r: &Row| r.calibrated),
        ] {
            let e: Vec<Error> = of.iter().map(|r| pick(r)).collect();
            let head = format!("{split}, {label}");
            match summary(&e, length) {
                Some(s) => out.push_str(&format!(
                    "{head:<28} {:>8} {:>8.2}% {:>8.2}% {:>10.2}° {:>9.2}° {:>13.2}\n",
                    e.len(),
                    100.0 * s[0],
                    100.0 * s[1],
                    s[2],
                    s[3],
                    1e3 * s[4]
                )),
                None => out.push_str(&format!("{head:<28} {:>8}\n", 0)),
            }
        }
    }
    let full: Vec<&Row> = rows
        .iter()
        .filter(|r| r.held_out && !r.id.contains('@'))
        .collect();
    if !full.is_empty() {
        out.push_str(&format!(
            "\n{:<12} {:>22} {:>8} {:>16} {:>16}\n",
            "held out", "pressure [mbar]", "gravity", "tip cal / uncal", "angle cal / uncal"
        ));
        for r in full {
            let p: Vec<String> = r
                .load
                .0
                .iter()
                .map(|p| format!("{:.0}", p / 100.0))
                .collect();
            out.push_str(&format!(
                "{:<12} {:>22} {:>8} {:>7.2}% / {:>5.1}% {:>7.2}° / {:>5.1}°\n",
                r.id,
                p.join(", "),
                if r.load.1.iter().any(|g| *g != 0.0) {
                    "−y"
                } else {
                    "none"
                },
                100.0 * r.calibrated.tip / length,
                100.0 * r.uncalibrated.tip / length,
                r.calibrated.tangent,
                r.uncalibrated.tangent,
            ));
        }
    }
    out.push_str("(tip errors in % of the length; backbone: mean distance of the FEA backbone from the rod's centre line)");
    out
}

/// The rows as JSON (`rod-vs-fea.json` of the demo).
pub fn to_json(rows: &[Row], design: &Design, dataset: &str) -> Value {
    let e = |e: &Error| json!({ "tip_error": e.tip, "tangent_error_deg": e.tangent, "mean_deviation": e.mean_deviation });
    json!({
        "design": design.name,
        "dataset": dataset,
        "length": design.length,
        "samples": rows.iter().map(|r| json!({
            "id": r.id,
            "split": if r.held_out { "held_out" } else { "fitted" },
            "pressure": r.load.0,
            "gravity": r.load.1,
            "calibrated": e(&r.calibrated),
            "uncalibrated": e(&r.uncalibrated),
        })).collect::<Vec<_>>(),
    })
}

fn triad(sol: &Solution) -> TipTriad {
    let f = &sol.tip_frame;
    TipTriad {
        origin: Point3::new(f[12], f[13], f[14]),
        t: Vector3::new(f[8], f[9], f[10]),
        n: Some(Vector3::new(f[0], f[1], f[2])),
        b: Some(Vector3::new(f[4], f[5], f[6])),
    }
}

/// The figure of one FEA sample: its surface paths and backbone, and the rod's centre line with
/// and without the calibration.
pub fn figure(design: &Design, sample: &Sample, title: String) -> Result<ShapePlot> {
    let mut uncal = design.clone();
    uncal.calibration = None;
    let opts = SolveOptions {
        points: 200,
        ..SolveOptions::default()
    };
    let mut curves = Vec::new();
    for (label, d) in [("rod, calibrated", design), ("rod, uncalibrated", &uncal)] {
        let sol = Simulator::new(d, &opts)?.solve(&case_of(sample))?;
        curves.push((label.to_string(), centre_line(&sol), triad(&sol)));
    }
    Ok(ShapePlot::from_polylines(title, sample, curves)?)
}
