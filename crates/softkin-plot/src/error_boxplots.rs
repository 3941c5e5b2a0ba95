//! Error distributions over a dataset, per model: box plots.

use crate::{draw_err, font, series_colour, with_backend, DrawResult, PlotError};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One model's errors over a dataset.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ErrorSeries {
    /// The model's name.
    pub name: String,
    /// Mean deviation per sample `[m]`.
    pub mean_deviation: Vec<f64>,
    /// Tip tangent error per sample `[deg]`.
    pub tangent: Vec<f64>,
    /// Tip normal error per sample `[deg]` (samples without a reference normal left out).
    pub normal: Vec<f64>,
    /// Tip binormal error per sample `[deg]`.
    pub binormal: Vec<f64>,
}

/// A panel: its axis label and how to read its values from a series.
type Quantity = (&'static str, fn(&ErrorSeries) -> Vec<f64>);

/// Quartiles and extremes of `v` (sorted copy), `None` when empty.
fn five(v: &[f64]) -> Option<[f64; 5]> {
    let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let pos = p * (v.len() - 1) as f64;
        let (i, f) = (pos.floor() as usize, pos - pos.floor());
        v[i] * (1.0 - f) + v[(i + 1).min(v.len() - 1)] * f
    };
    Some([v[0], q(0.25), q(0.5), q(0.75), v[v.len() - 1]])
}

/// Box plots (min, quartiles, median, max) per model of the mean deviation (mm) and the three
/// tip angle errors (°), all on log axes: the models differ by orders of magnitude. Values below
/// 1e-6 of the panel's largest value are drawn at that floor, which the axis label says; a model
/// whose every value is below it (a spline's tip tangent error is ~1e-14°) gets a note with its
/// largest value ("all ≤ 3e-14", "exactly 0") instead of a box.
pub fn render_errors(
    series: &[ErrorSeries],
    path: &Path,
    size: (u32, u32),
) -> Result<(), PlotError> {
    if series.is_empty() || series.iter().all(|s| s.mean_deviation.is_empty()) {
        return Err(PlotError::Empty("no fitted samples to summarise".into()));
    }
    with_backend!(path, size, |root| draw(&root, series, path))
}

/// The panels: each quantity's axis label and its values per sample (deviation in mm).
const QUANTITIES: [Quantity; 4] = [
    ("mean deviation [mm]", |s| {
        s.mean_deviation.iter().map(|v| v * 1e3).collect()
    }),
    ("tip tangent error [°]", |s| s.tangent.clone()),
    ("tip normal error [°]", |s| s.normal.clone()),
    ("tip binormal error [°]", |s| s.binormal.clone()),
];

/// The whole figure: a title naming the models and their sample counts over four panels.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &[ErrorSeries],
    path: &Path,
) -> Result<(), PlotError> {
    let e = draw_err(path);
    root.fill(&WHITE).map_err(&e)?;
    let counts: Vec<String> = series
        .iter()
        .map(|s| format!("{} ({} samples)", s.name, s.mean_deviation.len()))
        .collect();
    let (top, rest) = root.split_vertically(40);
    top.draw(&Text::new(
        format!("errors over the dataset: {}", counts.join(", ")),
        (15, 12),
        font(18),
    ))
    .map_err(&e)?;
    let panels = rest.split_evenly((2, 2));
    for (panel, quantity) in panels.iter().zip(QUANTITIES.iter()) {
        draw_panel(panel, series, quantity).map_err(&e)?;
    }
    Ok(())
}

/// The chart of one panel: model index across, the quantity on a log axis.
type BoxChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, LogCoord<f64>>>;

/// A panel's log axis: the values it shows and the floor that smaller ones are drawn at.
#[derive(Clone, Copy)]
struct LogAxis {
    /// The smallest value shown (before the margin of a factor 2).
    lo: f64,
    /// The largest value of the panel.
    hi: f64,
    /// 1e-6 of `hi`: smaller values are drawn here.
    floor: f64,
}

impl LogAxis {
    /// The axis for `stats` whose largest value is `hi` (> 0): down to the smallest value
    /// or the floor, and at least a decade and a half.
    fn new(stats: &[Option<[f64; 5]>], hi: f64) -> LogAxis {
        let floor = hi * 1e-6;
        let lo = stats
            .iter()
            .flatten()
            .map(|f| f[0])
            .fold(hi, f64::min)
            .max(floor)
            // At least a decade and a half, so that the log axis shows labelled decades.
            .min(hi / 30.0);
        LogAxis { lo, hi, floor }
    }

    /// `v`, or the floor if it is below it.
    fn clamp(self, v: f64) -> f64 {
        v.max(self.floor)
    }
}

/// One panel: the box plots of one quantity per model, or a note when it has no values.
fn draw_panel<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    series: &[ErrorSeries],
    (label, get): &Quantity,
) -> DrawResult<DB> {
    let stats: Vec<Option<[f64; 5]>> = series.iter().map(|s| five(&get(s))).collect();
    let hi = stats.iter().flatten().map(|f| f[4]).fold(0.0f64, f64::max);
    if hi <= 0.0 {
        panel.draw(&Text::new(
            format!("{label}: no values"),
            (20, 20),
            font(15),
        ))?;
        return Ok(());
    }
    let axis = LogAxis::new(&stats, hi);
    let names: Vec<String> = series.iter().map(|s| s.name.clone()).collect();
    let mut chart = panel_axes(panel, names, &stats, label, axis)?;
    for (i, f) in stats.iter().enumerate() {
        let Some(f) = *f else {
            continue;
        };
        draw_box(&mut chart, i, f, axis)?;
        // Exact zeros (a model that is exact on some samples) drawn at the floor are said so,
        // so that the floor is not read as a value.
        let zeros = get(&series[i]).iter().filter(|v| **v == 0.0).count();
        if zeros > 0 && f[4] >= axis.floor {
            chart.draw_series(std::iter::once(Text::new(
                format!("{zeros} × exactly 0 (at the floor)"),
                (i as f64 + 0.05, axis.floor),
                font(12).color(&series_colour(i)),
            )))?;
        }
    }
    Ok(())
}

/// The axes of a panel: the models' `names` under their boxes, the log axis labelled with
/// `label` (and the floor when some of the values in `stats` are drawn at it).
fn panel_axes<'a, DB: DrawingBackend>(
    panel: &'a DrawingArea<DB, Shift>,
    names: Vec<String>,
    stats: &[Option<[f64; 5]>],
    label: &str,
    axis: LogAxis,
) -> Result<BoxChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let LogAxis { lo, hi, floor } = axis;
    let n = names.len();
    let mut chart = ChartBuilder::on(panel)
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(70)
        // Whole decades, so that both ends of the axis carry a label.
        .build_cartesian_2d(
            -0.5f64..n as f64 - 0.5,
            crate::training::decades(lo, hi).log_scale(),
        )?;
    // A model whose every value is below the floor (the spline's tip tangent, exact to
    // round-off) gets a note instead of a box; values below it in a box drawn at it.
    let partly_below = stats
        .iter()
        .flatten()
        .any(|f| f[0] < floor && f[4] >= floor);
    let desc = if partly_below {
        format!("{label} (values below {floor:.0e} drawn at it)")
    } else {
        label.to_string()
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&move |x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_labels(10)
        .y_label_formatter(&|v| crate::tick(*v))
        .y_desc(desc)
        .label_style(font(13))
        .axis_desc_style(font(14))
        .draw()?;
    Ok(chart)
}

/// Model `i`'s box (quartiles), median and whiskers (min, max) from its five numbers `f`,
/// in its colour; a note with its largest value instead if all lie below the floor.
fn draw_box<DB: DrawingBackend>(
    chart: &mut BoxChart<'_, DB>,
    i: usize,
    [min, q1, med, q3, max]: [f64; 5],
    axis: LogAxis,
) -> DrawResult<DB> {
    let x = i as f64;
    let c = series_colour(i);
    if max < axis.floor {
        let note = if max == 0.0 {
            "exactly 0".to_string()
        } else {
            format!("all ≤ {}", crate::tick(max))
        };
        chart.draw_series(std::iter::once(Text::new(
            note,
            (x - 0.2, axis.lo),
            font(14).color(&c),
        )))?;
        return Ok(());
    }
    let clamp = |v: f64| axis.clamp(v);
    let w = 0.22;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(x - w, clamp(q1)), (x + w, clamp(q3))],
        c.mix(0.35).filled(),
    )))?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(x - w, clamp(q1)), (x + w, clamp(q3))],
        c.stroke_width(2),
    )))?;
    for seg in [
        vec![(x - w, clamp(med)), (x + w, clamp(med))],
        vec![(x, clamp(q3)), (x, clamp(max))],
        vec![(x, clamp(q1)), (x, clamp(min))],
        vec![(x - w / 2.0, clamp(max)), (x + w / 2.0, clamp(max))],
        vec![(x - w / 2.0, clamp(min)), (x + w / 2.0, clamp(min))],
    ] {
        chart.draw_series(std::iter::once(PathElement::new(seg, c.stroke_width(2))))?;
    }
    Ok(())
}
