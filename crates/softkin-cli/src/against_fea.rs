//! The rod against FEA: every sample of an FEA dataset re-solved by the rod model with and
//! without the design's calibration, judged by tip position, tip tangent and backbone deviation,
//! split into the solves the calibration was fitted to and those it held out
//! (`source.holdout`). `softkin demo` shows it for the built-in design on its committed FEA
//! reference.

use anyhow::Result;
use softkin::{Point3, Sample, Vector3};
use softkin_plot::{ShapePlot, TipTriad};
use softkin_sim::against_fea::{case_of, centre_line, summary, Error, Row};
use softkin_sim::{Design, Simulator, Solution, SolveOptions};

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
