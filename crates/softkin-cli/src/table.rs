//! Tables for people: mm and degrees, labelled.

use softkin::{RobotSampleFit, SampleFit, Summary};

/// A summary row's numbers, or dashes when there are no values.
fn cells(s: Option<Summary>, scale: f64) -> String {
    match s {
        Some(s) => format!(
            "{:>10.4} {:>10.4} {:>10.4}",
            s.mean * scale,
            s.median * scale,
            s.max * scale
        ),
        None => format!("{:>10} {:>10} {:>10}", "—", "—", "—"),
    }
}

/// The error table of one model's fits: mean/median/max over the samples of the mean deviation
/// (mm) and of the three tip angle errors (°).
pub fn summary_table(fits: &[SampleFit]) -> String {
    let n = fits.len();
    let mut out = format!("{:<26} {:>10} {:>10} {:>10}\n", "", "mean", "median", "max");
    let rows: [(&str, Option<Summary>, f64); 5] = [
        (
            "mean deviation [mm]",
            Summary::of(fits.iter().map(|f| f.mean_deviation)),
            1e3,
        ),
        (
            "max deviation [mm]",
            Summary::of(fits.iter().map(|f| f.max_deviation)),
            1e3,
        ),
        (
            "tip tangent error [°]",
            Summary::of(fits.iter().map(|f| f.tip_error_deg.tangent)),
            1.0,
        ),
        (
            "tip normal error [°]",
            Summary::of(fits.iter().filter_map(|f| f.tip_error_deg.normal)),
            1.0,
        ),
        (
            "tip binormal error [°]",
            Summary::of(fits.iter().filter_map(|f| f.tip_error_deg.binormal)),
            1.0,
        ),
    ];
    for (label, s, scale) in rows {
        let count = s.map_or(0, |s| s.count);
        let note = if count < n {
            format!("  ({count} of {n} samples define it)")
        } else {
            String::new()
        };
        out.push_str(&format!("{label:<26} {}{note}\n", cells(s, scale)));
    }
    out
}

/// The error table of one model's robot fits: per segment (its own fit on its measured base:
/// mean deviation in mm, tip tangent error in °) and chained (the robot rebuilt from the fitted
/// tip frames: end position error in mm, end t/n/b errors in °, mean and max deviation along the
/// whole robot in mm); mean/median/max over the samples.
pub fn robot_table(fits: &[RobotSampleFit]) -> String {
    let n = fits.len();
    let segments = fits.iter().map(|f| f.segments.len()).max().unwrap_or(0);
    let mut out = format!("{:<36} {:>10} {:>10} {:>10}\n", "", "mean", "median", "max");
    let mut row = |label: String, s: Option<Summary>, scale: f64| {
        let count = s.map_or(0, |s| s.count);
        let note = if count < n {
            format!("  ({count} of {n} samples define it)")
        } else {
            String::new()
        };
        out.push_str(&format!("{label:<36} {}{note}\n", cells(s, scale)));
    };
    for k in 0..segments {
        let seg = || fits.iter().filter_map(move |f| f.segments.get(k));
        row(
            format!("segment {k}: mean deviation [mm]"),
            Summary::of(seg().map(|s| s.fit.mean_deviation)),
            1e3,
        );
        row(
            format!("segment {k}: tip tangent error [°]"),
            Summary::of(seg().map(|s| s.fit.tip_error_deg.tangent)),
            1.0,
        );
    }
    let chain = || fits.iter().map(|f| &f.chain);
    row(
        "chained: end position error [mm]".into(),
        Summary::of(chain().map(|c| c.tip_position_error)),
        1e3,
    );
    row(
        "chained: end tangent error [°]".into(),
        Summary::of(chain().map(|c| c.tip_error_deg.tangent)),
        1.0,
    );
    row(
        "chained: end normal error [°]".into(),
        Summary::of(chain().filter_map(|c| c.tip_error_deg.normal)),
        1.0,
    );
    row(
        "chained: end binormal error [°]".into(),
        Summary::of(chain().filter_map(|c| c.tip_error_deg.binormal)),
        1.0,
    );
    row(
        "chained: mean deviation [mm]".into(),
        Summary::of(chain().map(|c| c.mean_deviation)),
        1e3,
    );
    row(
        "chained: max deviation [mm]".into(),
        Summary::of(chain().map(|c| c.max_deviation)),
        1e3,
    );
    out
}

/// One row per (case, model), as in the paper's comparison: mean deviation in mm and the tip
/// errors in degrees.
pub fn comparison_table(rows: &[(String, String, &SampleFit)]) -> String {
    let w = rows
        .iter()
        .map(|r| r.0.chars().count())
        .max()
        .unwrap_or(4)
        .max(4);
    let mut out = format!(
        "{:<w$} {:<8} {:>13} {:>10} {:>10} {:>10}\n",
        "case", "model", "mean dev [mm]", "t err [°]", "n err [°]", "b err [°]"
    );
    let opt = |v: Option<f64>| v.map_or_else(|| "—".to_string(), |v| format!("{v:.3}"));
    for (case, model, f) in rows {
        out.push_str(&format!(
            "{case:<w$} {model:<8} {:>13.4} {:>10.3} {:>10} {:>10}\n",
            f.mean_deviation * 1e3,
            f.tip_error_deg.tangent,
            opt(f.tip_error_deg.normal),
            opt(f.tip_error_deg.binormal),
        ));
    }
    out
}
