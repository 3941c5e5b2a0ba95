//! An inverse-kinematics trajectory: targets, the tips the model reaches, the true tips, and the
//! pressures found along the path.

use crate::{draw_err, font, series_colour, with_backend, PlotError};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;

/// A trajectory solved by inverse kinematics, in the base frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IkTrajectory {
    /// Title of the figure.
    pub title: String,
    /// Target tip positions `[m]`, in order along the path.
    pub targets: Vec<[f64; 3]>,
    /// The learned model's tip at the actuation found, per target `[m]`.
    pub model_tips: Vec<[f64; 3]>,
    /// The re-simulated (true) tip per target `[m]`; `None` where it is unknown.
    pub true_tips: Vec<Option<[f64; 3]>>,
    /// The actuation found per target (Pa for pressures).
    pub actuation: Vec<Vec<f64>>,
    /// The actuation inputs' names (`p0`, …).
    pub names: Vec<String>,
    /// Whether the actuation is pressures (drawn in mbar) or other inputs (as given).
    pub pressures: bool,
}

/// Draw the trajectory to `path` (.svg or .png): on the left the targets, model tips and true
/// tips seen along the coordinate axis in which the targets spread least (the base axis z for
/// a path across it; mm, equal scales), on the right the actuation and the
/// true tip error along the path.
pub fn render_ik(t: &IkTrajectory, path: &Path, size: (u32, u32)) -> Result<(), PlotError> {
    let n = t.targets.len();
    if n == 0 || t.model_tips.len() != n || t.true_tips.len() != n || t.actuation.len() != n {
        return Err(PlotError::Empty(
            "the trajectory has no targets, or its series differ in length".into(),
        ));
    }
    let flat = |v: &[[f64; 3]]| -> Vec<(usize, f64)> {
        v.iter()
            .enumerate()
            .flat_map(|(i, p)| p.iter().map(move |&x| (i, x)))
            .collect()
    };
    crate::check_values("the targets", flat(&t.targets))?;
    crate::check_values("the model's tips", flat(&t.model_tips))?;
    let true_tips: Vec<[f64; 3]> = t.true_tips.iter().flatten().copied().collect();
    crate::check_values("the re-simulated tips", flat(&true_tips))?;
    crate::check_values(
        "the actuation",
        t.actuation
            .iter()
            .enumerate()
            .flat_map(|(i, a)| a.iter().map(move |&x| (i, x))),
    )?;
    with_backend!(path, size, |root| draw(&root, t, path))
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    t: &IkTrajectory,
    path: &Path,
) -> Result<(), PlotError> {
    let e = draw_err(path);
    root.fill(&WHITE).map_err(&e)?;
    let root = root.titled(&t.title, font(20)).map_err(&e)?;
    let (w, _) = root.dim_in_pixel();
    let (left, right) = root.split_horizontally(w / 2);
    plan_view(&left, t, path)?;
    let (_, h) = right.dim_in_pixel();
    let (top, bottom) = right.split_vertically(h * 3 / 5);
    actuation_panel(&top, t, path)?;
    error_panel(&bottom, t, path)
}

/// Targets, model tips and true tips in the coordinate plane the targets spread in most (x–y
/// for a path across the base axis), equal scales.
fn plan_view<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    t: &IkTrajectory,
    path: &Path,
) -> Result<(), PlotError> {
    let e = draw_err(path);
    let (along, a, b) = plan_plane(&t.targets);
    let names = ["x", "y", "z"];
    let mm = |p: &[f64; 3]| (p[a] * 1e3, p[b] * 1e3);
    let all: Vec<(f64, f64)> = t
        .targets
        .iter()
        .chain(&t.model_tips)
        .chain(t.true_tips.iter().flatten())
        .map(mm)
        .collect();
    let (xs, ys) = equal_scale_ranges(&all, area.dim_in_pixel());
    let mut chart = ChartBuilder::on(area)
        .margin(15)
        .caption(
            if along == 2 {
                "tip seen along the base axis".to_string()
            } else {
                format!("tip seen along {}", names[along])
            },
            font(16),
        )
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xs, ys)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc(format!("{} [mm]", names[a]))
        .y_desc(format!("{} [mm]", names[b]))
        .label_style(font(13))
        .axis_desc_style(font(14))
        .draw()
        .map_err(&e)?;
    draw_tips(&mut chart, t, &mm, path)
}

/// The coordinate axis along which `targets` spread least (the plan view looks along it; ties
/// go to the later axis, so z for a flat path) and the two axes of the view, as indices 0–2.
fn plan_plane(targets: &[[f64; 3]]) -> (usize, usize, usize) {
    // Seen along the axis in which the targets spread least: along the base axis z for a path
    // across it, along x or y for one in a vertical plane (a tip hanging sideways).
    let spread = |k: usize| {
        let v = targets.iter().map(|p| p[k]);
        v.clone().fold(f64::NEG_INFINITY, f64::max) - v.fold(f64::INFINITY, f64::min)
    };
    let along = (0..3)
        .min_by(|&i, &j| spread(i).total_cmp(&spread(j)).then(j.cmp(&i)))
        .unwrap_or(2);
    let (a, b) = match along {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    (along, a, b)
}

/// Equal scales: ranges of the same span on both axes `[mm]`, about the centre of `points`,
/// stretched to the plotting area of a panel of `(w, h)` pixels.
fn equal_scale_ranges(points: &[(f64, f64)], (w, h): (u32, u32)) -> (Range<f64>, Range<f64>) {
    let (x0, x1, y0, y1) = points.iter().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), &(x, y)| (a.min(x), b.max(x), c.min(y), d.max(y)),
    );
    // Equal scales: the same span on both axes, about the data's centre.
    let half = 0.75 * (x1 - x0).max(y1 - y0).max(1e-3);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    // The plotting area's pixels (the area less margins, labels and caption) set the spans.
    let plot_w = (w as f64 - 2.0 * 15.0 - 60.0).max(1.0);
    let plot_h = (h as f64 - 2.0 * 15.0 - 40.0 - 26.0).max(1.0);
    let (hx, hy) = (
        half * (plot_w / plot_h).max(1.0),
        half * (plot_h / plot_w).max(1.0),
    );
    (cx - hx..cx + hx, cy - hy..cy + hy)
}

/// The targets (a line and circles), the model's tips (crosses) and the true tips (dots) on
/// the plan view, with the legend; `mm` maps a point to the view's coordinates.
fn draw_tips<'a, DB: DrawingBackend + 'a>(
    chart: &mut PathChart<'a, DB>,
    t: &IkTrajectory,
    mm: &dyn Fn(&[f64; 3]) -> (f64, f64),
    path: &Path,
) -> Result<(), PlotError> {
    let e = draw_err(path);
    let target = series_colour(2);
    chart
        .draw_series(LineSeries::new(
            t.targets.iter().map(mm),
            target.stroke_width(1),
        ))
        .map_err(&e)?;
    chart
        .draw_series(
            t.targets
                .iter()
                .map(|p| Circle::new(mm(p), 6, target.stroke_width(2))),
        )
        .map_err(&e)?
        .label("target")
        .legend(move |(x, y)| Circle::new((x + 10, y), 6, target.stroke_width(2)));
    let model = series_colour(1);
    chart
        .draw_series(
            t.model_tips
                .iter()
                .map(|p| Cross::new(mm(p), 5, model.stroke_width(2))),
        )
        .map_err(&e)?
        .label("learned model's tip at the pressures found")
        .legend(move |(x, y)| Cross::new((x + 10, y), 5, model.stroke_width(2)));
    let truth = series_colour(0);
    chart
        .draw_series(
            t.true_tips
                .iter()
                .flatten()
                .map(|p| Circle::new(mm(p), 3, truth.filled())),
        )
        .map_err(&e)?
        .label("re-simulated (true) tip")
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, truth.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(font(13))
        .draw()
        .map_err(&e)?;
    Ok(())
}

/// The actuation found against the target's position along the path.
fn actuation_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    t: &IkTrajectory,
    path: &Path,
) -> Result<(), PlotError> {
    let e = draw_err(path);
    let scale = if t.pressures { 1e-2 } else { 1.0 };
    let values = t.actuation.iter().flatten().map(|v| v * scale);
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let pad = 0.08 * (hi - lo).max(1e-9);
    let desc = if t.pressures {
        "pressure found [mbar]"
    } else {
        "input found"
    };
    let mut chart = along_path(area, t.targets.len(), lo - pad..hi + pad, desc).map_err(&e)?;
    let chambers = t.actuation.first().map_or(0, Vec::len);
    for k in 0..chambers {
        let c = series_colour(3 + k);
        let name = t
            .names
            .get(k)
            .cloned()
            .unwrap_or_else(|| format!("input {k}"));
        chart
            .draw_series(LineSeries::new(
                t.actuation
                    .iter()
                    .enumerate()
                    .map(|(i, a)| ((i + 1) as f64, a[k] * scale)),
                c.stroke_width(2),
            ))
            .map_err(&e)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(font(13))
        .draw()
        .map_err(&e)?;
    Ok(())
}

/// The true tip error (re-simulated tip against target) along the path, in µm, or in mm where
/// it reaches a millimetre.
fn error_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    t: &IkTrajectory,
    path: &Path,
) -> Result<(), PlotError> {
    let e = draw_err(path);
    let errors: Vec<(f64, f64)> = t
        .targets
        .iter()
        .zip(&t.true_tips)
        .enumerate()
        .filter_map(|(i, (goal, tip))| {
            tip.map(|p| {
                let d = ((p[0] - goal[0]).powi(2)
                    + (p[1] - goal[1]).powi(2)
                    + (p[2] - goal[2]).powi(2))
                .sqrt();
                ((i + 1) as f64, d)
            })
        })
        .collect();
    if errors.is_empty() {
        return Ok(());
    }
    let worst = errors.iter().map(|p| p.1).fold(0.0, f64::max);
    let (scale, desc) = if worst >= 1e-3 {
        (1e3, "true tip error [mm]")
    } else {
        (1e6, "true tip error [µm]")
    };
    let errors: Vec<(f64, f64)> = errors.into_iter().map(|(i, d)| (i, d * scale)).collect();
    let hi = (worst * scale).max(1e-3);
    let mut chart = along_path(area, t.targets.len(), 0.0..1.15 * hi, desc).map_err(&e)?;
    let c = series_colour(0);
    chart
        .draw_series(LineSeries::new(errors.iter().copied(), c.stroke_width(2)))
        .map_err(&e)?;
    chart
        .draw_series(errors.iter().map(|&p| Circle::new(p, 3, c.filled())))
        .map_err(&e)?;
    Ok(())
}

/// A chart with both axes plain numbers (against the target number, or a plan view).
type PathChart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A chart of a quantity (`y`, labelled `desc`) against the target number 1 … `n`, its mesh
/// drawn.
fn along_path<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    n: usize,
    y: std::ops::Range<f64>,
    desc: &str,
) -> Result<PathChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(1.0..(n as f64).max(2.0), y)?;
    chart
        .configure_mesh()
        .x_desc("target")
        .y_desc(desc)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .label_style(font(13))
        .axis_desc_style(font(14))
        .draw()?;
    Ok(chart)
}
