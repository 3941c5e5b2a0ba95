//! One sample's shape with the fitted models (paper Figs. 4–5), in four views.

use crate::{draw_err, font, series_colour, with_backend, DrawResult, PlotError};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use softkin::{Point3, Vector3};
use std::ops::Range;
use std::path::Path;

/// A tip frame drawn as short arrows: tangent t, normal n, binormal b (each optional but t).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipTriad {
    /// Where the arrows start `[m]`.
    pub origin: Point3,
    /// Unit tangent.
    pub t: Vector3,
    /// Unit normal, if defined.
    pub n: Option<Vector3>,
    /// Unit binormal, if defined.
    pub b: Option<Vector3>,
}

/// A fitted model's curve.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelCurve {
    /// Name shown in the legend.
    pub name: String,
    /// Points along the curve, base → tip `[m]` (dense enough to look smooth).
    pub points: Vec<Point3>,
    /// Mean deviation from the backbone `[m]`, shown in the legend.
    pub mean_deviation: f64,
    /// The model's tip frame.
    pub tip: TipTriad,
    /// Distance of each backbone point from the model curve against the point's arc length
    /// along the backbone, `(s, d)` `[m]` (their mean is the mean deviation); empty to leave the
    /// model out of the deviation panel.
    pub deviation: Vec<(f64, f64)>,
}

/// Everything [`render_shape`] draws.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapePlot {
    /// Title (e.g. dataset and sample id).
    pub title: String,
    /// Backbone points `[m]`.
    pub backbone: Vec<Point3>,
    /// Surface paths; `None` is a missing marker (the line breaks there).
    pub paths: Vec<Vec<Option<Point3>>>,
    /// The reference tip frame of the data.
    pub reference: TipTriad,
    /// The fitted models.
    pub models: Vec<ModelCurve>,
}

impl ShapePlot {
    /// The figure of one `sample` with its `fits` (one per model, all of this sample), each
    /// model's curve sampled at 200 points and its tip frame from the fit.
    ///
    /// A fit whose id is not the sample's, or whose tip does not meet the sample's backbone tip
    /// (every representation passes through it by construction), comes from another dataset: an
    /// error that says so.
    pub fn from_fits(
        title: String,
        sample: &softkin::Sample,
        fits: &[(String, softkin::SampleFit)],
    ) -> Result<ShapePlot, PlotError> {
        let (backbone, reference) = sample.condense().map_err(|e| {
            PlotError::Empty(format!("sample {:?} cannot be drawn: {e}", sample.id))
        })?;
        let tip = *backbone
            .points
            .last()
            .ok_or_else(|| PlotError::Empty("no backbone".into()))?;
        let length = backbone.length();
        // Arc length of each backbone point along the backbone polyline.
        let arc = arc_lengths(&backbone.points);
        let mut models = Vec::new();
        for (source, fit) in fits {
            if fit.id != sample.id {
                return Err(PlotError::Mismatch(format!(
                    "{source}: the fit is of sample {:?}, not {:?}",
                    fit.id, sample.id
                )));
            }
            let config = fit.params.configuration().ok_or_else(|| {
                PlotError::Mismatch(format!(
                    "{source}: sample {:?} has invalid parameters",
                    fit.id
                ))
            })?;
            let frame = softkin::frame_from_column_major(&fit.tip_frame).ok_or_else(|| {
                PlotError::Mismatch(format!(
                    "{source}: sample {:?} has an invalid tip_frame",
                    fit.id
                ))
            })?;
            let model_tip = softkin::Curve::end(&config);
            let gap = (model_tip - tip).norm();
            if gap > 1e-6 * length.max(1e-3) {
                return Err(PlotError::Mismatch(format!(
                    "{source} was not fitted to this dataset: its {} tip for sample {:?} lies {:.3} mm from the sample's backbone tip",
                    config.model(),
                    fit.id,
                    gap * 1e3
                )));
            }
            let r = frame.rotation.to_rotation_matrix();
            let col = |j: usize| r.matrix().column(j).into_owned();
            models.push(ModelCurve {
                name: config.model().to_string(),
                points: (0..=200)
                    .map(|i| softkin::Curve::eval(&config, i as f64 / 200.0))
                    .collect(),
                mean_deviation: fit.mean_deviation,
                tip: TipTriad {
                    origin: Point3::from(frame.translation.vector),
                    t: col(2),
                    n: Some(col(0)),
                    b: Some(col(1)),
                },
                deviation: backbone
                    .points
                    .iter()
                    .zip(&arc)
                    .map(|(p, &s)| (s, softkin::Curve::nearest(&config, p, 1e-12).distance))
                    .collect(),
            });
        }
        Ok(ShapePlot {
            title,
            backbone: backbone.points.clone(),
            paths: sample.paths.clone(),
            reference: reference_triad(tip, &reference),
            models,
        })
    }
}

impl ShapePlot {
    /// The figure of one `sample` against curves known by their points (base → tip, e.g. a
    /// rod solution's centre line), each `(name, points, tip frame)`: every backbone point's
    /// distance to each polyline and their mean, against the point's arc length along the
    /// backbone.
    pub fn from_polylines(
        title: String,
        sample: &softkin::Sample,
        curves: Vec<(String, Vec<Point3>, TipTriad)>,
    ) -> Result<ShapePlot, PlotError> {
        let (backbone, reference) = sample.condense().map_err(|e| {
            PlotError::Empty(format!("sample {:?} cannot be drawn: {e}", sample.id))
        })?;
        let tip = *backbone
            .points
            .last()
            .ok_or_else(|| PlotError::Empty("no backbone".into()))?;
        let arc = arc_lengths(&backbone.points);
        let models = curves
            .into_iter()
            .map(|(name, points, tip)| {
                let deviation: Vec<(f64, f64)> = backbone
                    .points
                    .iter()
                    .zip(&arc)
                    .map(|(p, &s)| (s, softkin::distance_to_polyline(p, &points)))
                    .collect();
                let mean_deviation =
                    deviation.iter().map(|d| d.1).sum::<f64>() / deviation.len().max(1) as f64;
                ModelCurve {
                    name,
                    points,
                    mean_deviation,
                    tip,
                    deviation,
                }
            })
            .collect();
        Ok(ShapePlot {
            title,
            backbone: backbone.points.clone(),
            paths: sample.paths.clone(),
            reference: reference_triad(tip, &reference),
            models,
        })
    }
}

/// Arc length of each point along the polyline through them `[m]`.
fn arc_lengths(points: &[Point3]) -> Vec<f64> {
    std::iter::once(0.0)
        .chain(points.windows(2).scan(0.0, |s, w| {
            *s += (w[1] - w[0]).norm();
            Some(*s)
        }))
        .collect()
}

/// The data's reference tip frame at `tip`.
fn reference_triad(tip: Point3, reference: &softkin::ReferenceFrame) -> TipTriad {
    TipTriad {
        origin: tip,
        t: reference.t.into_inner(),
        n: reference.n.map(|n| n.into_inner()),
        b: reference.b.map(|b| b.into_inner()),
    }
}

impl ShapePlot {
    /// The figure of one robot `sample` (with `segments`) and its robot fits (one per model):
    /// the data's segments drawn as one robot, each model as its *chained* curve (segment k on
    /// the fitted tip of segment k − 1 composed with the measured mounting, as
    /// [`softkin::fit_chain`] judges it), its end frame, and the chained deviation of every
    /// backbone point against its arc length along the whole robot.
    ///
    /// A fit of another sample, of another segment count, or whose segments do not end on the
    /// sample's segment tips comes from another dataset: an error that says so.
    pub fn from_robot_fits(
        title: String,
        sample: &softkin::Sample,
        fits: &[(String, softkin::RobotSampleFit)],
    ) -> Result<ShapePlot, PlotError> {
        let empty =
            |e: String| PlotError::Empty(format!("sample {:?} cannot be drawn: {e}", sample.id));
        let data = condensed_segments(sample)?;
        let (last_backbone, reference) = data
            .last()
            .ok_or_else(|| empty("it has no segments".into()))?;
        let tip = *last_backbone
            .points
            .last()
            .ok_or_else(|| empty("no backbone".into()))?;
        // Arc length of every backbone point along the whole robot (connectors included).
        let all: Vec<Point3> = data.iter().flat_map(|(b, _)| b.points.clone()).collect();
        let arc: Vec<f64> = std::iter::once(0.0)
            .chain(all.windows(2).scan(0.0, |s, w| {
                *s += (w[1] - w[0]).norm();
                Some(*s)
            }))
            .collect();
        let models = fits
            .iter()
            .map(|(source, fit)| chained_model(source, fit, sample, &data, &arc))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(ShapePlot {
            title,
            backbone: all,
            paths: robot_paths(sample),
            reference: TipTriad {
                origin: tip,
                t: reference.t.into_inner(),
                n: reference.n.map(|n| n.into_inner()),
                b: reference.b.map(|b| b.into_inner()),
            },
            models,
        })
    }
}

/// Each segment of a robot `sample` as a backbone and reference frame.
fn condensed_segments(
    sample: &softkin::Sample,
) -> Result<Vec<(softkin::Backbone, softkin::ReferenceFrame)>, PlotError> {
    let empty =
        |e: String| PlotError::Empty(format!("sample {:?} cannot be drawn: {e}", sample.id));
    let mut data = Vec::with_capacity(sample.segments.len());
    for k in 0..sample.segments.len() {
        let seg = sample
            .segment_sample(k)
            .ok_or_else(|| empty(format!("no segment {k}")))?;
        let (backbone, reference) = seg
            .condense()
            .map_err(|e| empty(format!("segment {k}: {e}")))?;
        data.push((backbone, reference));
    }
    Ok(data)
}

/// One model's chained curve over the robot, its end frame and the deviation of every backbone
/// point at its arc length `arc` along the robot, from the robot fit `fit` (of file `source`)
/// of `sample`, whose segments are `data`.
fn chained_model(
    source: &str,
    fit: &softkin::RobotSampleFit,
    sample: &softkin::Sample,
    data: &[(softkin::Backbone, softkin::ReferenceFrame)],
    arc: &[f64],
) -> Result<ModelCurve, PlotError> {
    let mismatch = |m: String| PlotError::Mismatch(format!("{source}: {m}"));
    if fit.id != sample.id {
        return Err(mismatch(format!(
            "the fit is of sample {:?}, not {:?}",
            fit.id, sample.id
        )));
    }
    if fit.segments.len() != data.len() {
        return Err(mismatch(format!(
            "the fit has {} segments, the sample {}",
            fit.segments.len(),
            data.len()
        )));
    }
    let frame = |m: &[f64; 16], what: &str, k: usize| {
        softkin::frame_from_column_major(m)
            .ok_or_else(|| mismatch(format!("segment {k}: an invalid {what}")))
    };
    let chained_frames = fit.chained_frames().map_err(mismatch)?;
    let (mut points, mut deviation) = (Vec::new(), Vec::new());
    let mut name = Vec::new();
    let mut j = 0;
    for (k, seg) in fit.segments.iter().enumerate() {
        let config = seg
            .fit
            .params
            .configuration()
            .ok_or_else(|| mismatch(format!("segment {k} has invalid parameters")))?;
        let base = frame(&seg.base_frame, "base_frame", k)?;
        let (backbone, _) = &data[k];
        let seg_tip = backbone.points[backbone.points.len() - 1];
        let gap = (base * softkin::Curve::end(&config) - seg_tip).norm();
        if gap > 1e-6 * backbone.length().max(1e-3) {
            return Err(mismatch(format!(
                "was not fitted to this dataset: its segment {k} ends {:.3} mm from the \
                 sample's",
                gap * 1e3
            )));
        }
        let chained = chained_frames[k];
        points.extend((0..=100).map(|i| chained * softkin::Curve::eval(&config, i as f64 / 100.0)));
        let to_local = chained.inverse();
        for p in &backbone.points {
            let d = softkin::Curve::nearest(&config, &(to_local * *p), 1e-12).distance;
            deviation.push((arc[j], d));
            j += 1;
        }
        name.push(config.model().to_string());
    }
    let end = chained_frames[fit.segments.len()];
    let r = end.rotation.to_rotation_matrix();
    let col = |j: usize| r.matrix().column(j).into_owned();
    name.dedup();
    Ok(ModelCurve {
        name: format!("{} (chained)", name.join("+")),
        points,
        mean_deviation: fit.chain.mean_deviation,
        tip: TipTriad {
            origin: Point3::from(end.translation.vector),
            t: col(2),
            n: Some(col(0)),
            b: Some(col(1)),
        },
        deviation,
    })
}

/// Each surface path of a robot `sample`, drawn per segment and broken between segments.
fn robot_paths(sample: &softkin::Sample) -> Vec<Vec<Option<Point3>>> {
    let k_paths = sample
        .segments
        .iter()
        .map(|s| s.paths.len())
        .max()
        .unwrap_or(0);
    (0..k_paths)
        .map(|k| {
            let mut line = Vec::new();
            for seg in &sample.segments {
                if let Some(p) = seg.paths.get(k) {
                    if !line.is_empty() {
                        line.push(None);
                    }
                    line.extend(p.iter().copied());
                }
            }
            line
        })
        .collect()
}

/// Height of the title and legend band `[px]`.
const BAND: u32 = 92;

/// A 2-D view of 3-D points.
#[derive(Clone, Copy)]
enum View {
    Xz,
    Yz,
    Xy,
    Iso,
}

impl View {
    fn project(self, p: &Vector3) -> (f64, f64) {
        match self {
            View::Xz => (p.x, p.z),
            View::Yz => (p.y, p.z),
            View::Xy => (p.x, p.y),
            View::Iso => {
                // Orthographic view from azimuth −60°, elevation 25°.
                let (az, el) = ((-60f64).to_radians(), 25f64.to_radians());
                let right = Vector3::new(-az.sin(), az.cos(), 0.0);
                let up = Vector3::new(-el.sin() * az.cos(), -el.sin() * az.sin(), el.cos());
                (p.dot(&right), p.dot(&up))
            }
        }
    }

    fn caption(self) -> &'static str {
        match self {
            View::Xz => "x–z (front)",
            View::Yz => "y–z (side)",
            View::Xy => "x–y (top)",
            View::Iso => "isometric",
        }
    }

    fn labels(self) -> (&'static str, &'static str) {
        match self {
            View::Xz => ("x [mm]", "z [mm]"),
            View::Yz => ("y [mm]", "z [mm]"),
            View::Xy => ("x [mm]", "y [mm]"),
            View::Iso => ("", ""),
        }
    }
}

/// Draw `plot` to `path` (.svg or .png) at `size` pixels.
pub fn render_shape(plot: &ShapePlot, path: &Path, size: (u32, u32)) -> Result<(), PlotError> {
    if plot.backbone.is_empty() {
        return Err(PlotError::Empty("the sample has no backbone points".into()));
    }
    with_backend!(path, size, |root| draw(&root, plot, path))
}

fn mm(p: &Point3) -> Vector3 {
    p.coords * 1e3
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    plot: &ShapePlot,
    path: &Path,
) -> Result<(), PlotError> {
    let e = draw_err(path);
    root.fill(&WHITE).map_err(&e)?;
    let (band, rest) = root.split_vertically(BAND);
    legend(&band, plot).map_err(&e)?;
    // Arrow length: 15 % of the largest extent of the data.
    let all: Vec<Vector3> = plot
        .backbone
        .iter()
        .chain(plot.paths.iter().flatten().flatten())
        .chain(plot.models.iter().flat_map(|m| m.points.iter()))
        .map(mm)
        .collect();
    let extent = (0..3)
        .map(|k| {
            let (lo, hi) = all
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                    (l.min(p[k]), h.max(p[k]))
                });
            hi - lo
        })
        .fold(0.0f64, f64::max)
        .max(1.0);
    let arrow = 0.15 * extent;
    // The three views along the body on top, the top view and the deviation along the body
    // (often the clearest picture of how the models differ) below.
    let (_, h) = rest.dim_in_pixel();
    let (top, bottom) = rest.split_vertically(h * 3 / 5);
    let upper = top.split_evenly((1, 3));
    for (panel, view) in upper.iter().zip([View::Xz, View::Yz, View::Iso]) {
        draw_view(panel, plot, view, arrow).map_err(&e)?;
    }
    let (w, _) = bottom.dim_in_pixel();
    let (plan, deviation) = bottom.split_horizontally(w / 3);
    draw_view(&plan, plot, View::Xy, arrow).map_err(&e)?;
    deviation_panel(&deviation, plot).map_err(&e)?;
    Ok(())
}

/// For each model, the earlier model its curve coincides with (within 0.1 % of the data's
/// extent everywhere): it is drawn dashed over that one and named in the legend.
pub(crate) fn coinciding(plot: &ShapePlot) -> Vec<Option<usize>> {
    let extent = plot
        .backbone
        .iter()
        .map(|p| (p - plot.backbone[0]).norm())
        .fold(0.0, f64::max)
        .max(1e-6);
    let near = |a: &[Point3], b: &[Point3]| {
        a.iter().all(|p| {
            b.iter()
                .map(|q| (p - q).norm())
                .fold(f64::INFINITY, f64::min)
                < 1e-3 * extent
        })
    };
    (0..plot.models.len())
        .map(|i| {
            (0..i).find(|&j| {
                let (a, b) = (&plot.models[i].points, &plot.models[j].points);
                !a.is_empty() && !b.is_empty() && near(a, b) && near(b, a)
            })
        })
        .collect()
}

/// Distance of the backbone from each model against arc length along the backbone `[mm]`.
fn deviation_panel<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    plot: &ShapePlot,
) -> DrawResult<DB> {
    let s_max = plot
        .models
        .iter()
        .flat_map(|m| m.deviation.iter().map(|p| p.0))
        .fold(0.0, f64::max)
        .max(1e-6)
        * 1e3;
    let d_max = plot
        .models
        .iter()
        .flat_map(|m| m.deviation.iter().map(|p| p.1))
        .fold(0.0, f64::max)
        .max(1e-6)
        * 1e3;
    let mut chart = ChartBuilder::on(panel)
        .margin(10)
        .caption("distance of the backbone from each model", font(16))
        .x_label_area_size(38)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..s_max, 0.0..1.1 * d_max)?;
    chart
        .configure_mesh()
        .x_desc("arc length along the backbone [mm]")
        .y_desc("distance [mm]")
        .light_line_style(RGBColor(235, 235, 235))
        .label_style(font(12))
        .axis_desc_style(font(13))
        .draw()?;
    let same = coinciding(plot);
    for (i, m) in plot.models.iter().enumerate() {
        let line: Vec<(f64, f64)> = m
            .deviation
            .iter()
            .map(|&(s, d)| (s * 1e3, d * 1e3))
            .collect();
        dashed_or_solid(&mut chart, line, series_colour(i), same[i].is_some())?;
    }
    Ok(())
}

/// A polyline in `colour`, dashed (runs of a few points, gaps between) when `dashed`, so that a
/// curve drawn over an equal one leaves the one below visible.
fn dashed_or_solid<DB: DrawingBackend>(
    chart: &mut ViewChart<'_, DB>,
    line: Vec<(f64, f64)>,
    colour: RGBColor,
    dashed: bool,
) -> DrawResult<DB> {
    if !dashed {
        chart.draw_series(std::iter::once(PathElement::new(
            line,
            colour.stroke_width(2),
        )))?;
        return Ok(());
    }
    let run = (line.len() / 24).max(2);
    for (k, piece) in line.chunks(run).enumerate() {
        if k % 2 == 0 {
            // Each dash reaches the next piece's first point, so dashes are `run` segments long.
            let end = ((k + 1) * run).min(line.len() - 1);
            let mut dash = piece.to_vec();
            dash.push(line[end]);
            chart.draw_series(std::iter::once(PathElement::new(
                dash,
                colour.stroke_width(3),
            )))?;
        }
    }
    Ok(())
}

fn legend<DB: DrawingBackend>(band: &DrawingArea<DB, Shift>, plot: &ShapePlot) -> DrawResult<DB> {
    band.draw(&Text::new(plot.title.clone(), (15, 8), font(20)))?;
    let mut x = 15;
    let y = 46;
    band.draw(&Circle::new((x + 6, y), 3, BLACK.stroke_width(1)))?;
    band.draw(&Text::new("backbone", (x + 16, y - 8), font(15)))?;
    x += 100;
    band.draw(&PathElement::new(
        vec![(x, y), (x + 22, y)],
        RGBColor(150, 150, 150).stroke_width(1),
    ))?;
    band.draw(&Text::new("surface paths", (x + 28, y - 8), font(15)))?;
    x += 135;
    let same = coinciding(plot);
    for (i, m) in plot.models.iter().enumerate() {
        let c = series_colour(i);
        if same[i].is_some() {
            for k in 0..2 {
                let x0 = x + 12 * k;
                band.draw(&PathElement::new(
                    vec![(x0, y), (x0 + 8, y)],
                    c.stroke_width(3),
                ))?;
            }
        } else {
            band.draw(&PathElement::new(
                vec![(x, y), (x + 22, y)],
                c.stroke_width(3),
            ))?;
        }
        let label = match same[i] {
            Some(j) => format!(
                "{} (= {} here, dashed; mean dev. {:.3} mm)",
                m.name,
                plot.models[j].name,
                m.mean_deviation * 1e3
            ),
            None => format!("{} (mean dev. {:.3} mm)", m.name, m.mean_deviation * 1e3),
        };
        let w = 28 + 8 * label.chars().count() as i32;
        band.draw(&Text::new(label, (x + 28, y - 8), font(15)))?;
        x += w + 14;
    }
    band.draw(&Text::new(
        "tip arrows t, n, b: reference in black, models in their colour, each drawn longer than the one before",
        (15, y + 16),
        font(13),
    ))?;
    Ok(())
}

/// The chart of one view: both axes in mm.
type ViewChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One view of the figure in `panel`: its axes, then the data and the tip frames.
fn draw_view<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    plot: &ShapePlot,
    view: View,
    arrow: f64,
) -> DrawResult<DB> {
    let layout = Layout::of(view);
    let (x, y) = layout.ranges(&view_points(plot, view, arrow), panel.dim_in_pixel());
    let mut chart = ChartBuilder::on(panel)
        .margin(layout.margin)
        .caption(view.caption(), font(16))
        .x_label_area_size(layout.x_label)
        .y_label_area_size(layout.y_label)
        .build_cartesian_2d(x, y)?;
    if matches!(view, View::Iso) {
        iso_axes(&mut chart, arrow)?;
    } else {
        let (xd, yd) = view.labels();
        chart
            .configure_mesh()
            .x_desc(xd)
            .y_desc(yd)
            .light_line_style(RGBColor(235, 235, 235))
            .label_style(font(12))
            .axis_desc_style(font(13))
            .draw()?;
    }
    draw_curves(&mut chart, plot, view)?;
    // Tip frames: each model's a little longer than the one before, drawn longest first, and
    // the reference (lettered) on top: where they agree, each model's colour shows as a band
    // beyond the reference's end.
    for (i, m) in plot.models.iter().enumerate().rev() {
        let length = arrow * (1.15 + 0.12 * i as f64);
        triad(&mut chart, &m.tip, series_colour(i), length, view, false)?;
    }
    triad(&mut chart, &plot.reference, BLACK, arrow, view, true)?;
    Ok(())
}

/// Everything drawn in `view`, projected `[mm]`, for the ranges: tip frames with arrows of
/// length `arrow`, backbone, surface paths, model curves, and the isometric view's axes.
fn view_points(plot: &ShapePlot, view: View, arrow: f64) -> Vec<(f64, f64)> {
    let p2 = |p: &Vector3| view.project(p);
    let mut pts: Vec<(f64, f64)> = Vec::new();
    let triads = std::iter::once((&plot.reference, 1.0)).chain(
        plot.models
            .iter()
            .enumerate()
            .map(|(i, m)| (&m.tip, 1.15 + 0.12 * i as f64)),
    );
    for (tri, factor) in triads {
        let o = mm(&tri.origin);
        pts.push(p2(&o));
        for v in [Some(tri.t), tri.n, tri.b].into_iter().flatten() {
            pts.push(p2(&(o + v * arrow * factor)));
        }
    }
    pts.extend(plot.backbone.iter().map(|p| p2(&mm(p))));
    pts.extend(plot.paths.iter().flatten().flatten().map(|p| p2(&mm(p))));
    pts.extend(
        plot.models
            .iter()
            .flat_map(|m| m.points.iter())
            .map(|p| p2(&mm(p))),
    );
    if matches!(view, View::Iso) {
        for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
            pts.push(p2(&(axis * arrow)));
        }
    }
    pts
}

/// The space of a view's chart around its plotting area `[px]`.
struct Layout {
    /// Margin on every side.
    margin: u32,
    /// Height of the x label area (0 in the isometric view, which has no axes).
    x_label: u32,
    /// Width of the y label area (0 in the isometric view).
    y_label: u32,
    /// Height of the caption.
    caption: u32,
}

impl Layout {
    /// The layout of `view`.
    fn of(view: View) -> Layout {
        let iso = matches!(view, View::Iso);
        Layout {
            margin: 10,
            x_label: if iso { 0 } else { 38 },
            y_label: if iso { 0 } else { 55 },
            caption: 26,
        }
    }

    /// The x and y ranges `[mm]` that show `pts` with a 6 % pad at equal scales in a panel
    /// of `(w, h)` pixels: the narrower range widened to the plotting area's aspect.
    fn ranges(&self, pts: &[(f64, f64)], (w, h): (u32, u32)) -> (Range<f64>, Range<f64>) {
        let (mut x0, mut x1, mut y0, mut y1) = pts.iter().fold(
            (
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ),
            |(a, b, c, d), (x, y)| (a.min(*x), b.max(*x), c.min(*y), d.max(*y)),
        );
        let pw = (w.saturating_sub(2 * self.margin + self.y_label)).max(10) as f64;
        let ph = (h.saturating_sub(2 * self.margin + self.x_label + self.caption)).max(10) as f64;
        let pad = 0.06 * (x1 - x0).max(y1 - y0).max(1.0);
        x0 -= pad;
        x1 += pad;
        y0 -= pad;
        y1 += pad;
        let scale = ((x1 - x0) / pw).max((y1 - y0) / ph);
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let (hx, hy) = (0.5 * scale * pw, 0.5 * scale * ph);
        (cx - hx..cx + hx, cy - hy..cy + hy)
    }
}

/// The isometric view's stand-in for axes: grey x, y, z arrows of length `arrow` from the
/// origin, lettered.
fn iso_axes<DB: DrawingBackend>(chart: &mut ViewChart<'_, DB>, arrow: f64) -> DrawResult<DB> {
    for (axis, name) in [
        (Vector3::x(), "x"),
        (Vector3::y(), "y"),
        (Vector3::z(), "z"),
    ] {
        let end = View::Iso.project(&(axis * arrow));
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(0.0, 0.0), end],
            RGBColor(120, 120, 120).stroke_width(1),
        )))?;
        chart.draw_series(std::iter::once(Text::new(name, end, font(13))))?;
    }
    Ok(())
}

/// The surface paths in grey (broken at missing markers), the model curves in their colours,
/// and the backbone points as circles, in `view`.
fn draw_curves<DB: DrawingBackend>(
    chart: &mut ViewChart<'_, DB>,
    plot: &ShapePlot,
    view: View,
) -> DrawResult<DB> {
    let p2 = |p: &Point3| view.project(&mm(p));
    let grey = RGBColor(160, 160, 160);
    for path in &plot.paths {
        for run in path.split(Option::is_none) {
            let line: Vec<(f64, f64)> = run.iter().flatten().map(p2).collect();
            if line.len() > 1 {
                chart.draw_series(std::iter::once(PathElement::new(
                    line,
                    grey.stroke_width(1),
                )))?;
            }
        }
    }
    let same = coinciding(plot);
    for (i, m) in plot.models.iter().enumerate() {
        let line: Vec<(f64, f64)> = m.points.iter().map(p2).collect();
        dashed_or_solid(chart, line, series_colour(i), same[i].is_some())?;
    }
    chart.draw_series(
        plot.backbone
            .iter()
            .map(|p| Circle::new(p2(p), 3, BLACK.stroke_width(1))),
    )?;
    Ok(())
}

/// Tip frame `tri` in `view`: t, n, b arrows of length `arrow` in `colour`, thicker and
/// lettered if `letters`.
fn triad<DB: DrawingBackend>(
    chart: &mut ViewChart<'_, DB>,
    tri: &TipTriad,
    colour: RGBColor,
    arrow: f64,
    view: View,
    letters: bool,
) -> DrawResult<DB> {
    let o = mm(&tri.origin);
    for (v, name) in [(Some(tri.t), "t"), (tri.n, "n"), (tri.b, "b")] {
        let Some(v) = v else { continue };
        let end = view.project(&(o + v * arrow));
        chart.draw_series(std::iter::once(PathElement::new(
            vec![view.project(&o), end],
            colour.stroke_width(if letters { 2 } else { 1 }),
        )))?;
        if letters {
            chart.draw_series(std::iter::once(Text::new(name, end, font(13))))?;
        }
    }
    Ok(())
}
