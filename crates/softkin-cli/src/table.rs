//! Tables for people: mm and degrees, labelled.

use softkin::{SampleFit, Summary};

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
