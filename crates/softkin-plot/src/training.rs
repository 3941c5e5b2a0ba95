//! Training curves.

use crate::{draw_err, font, series_colour, with_backend, PlotError};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Loss per epoch of a training run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LossHistory {
    /// Title of the figure (e.g. the model folder and representation).
    pub title: String,
    /// Epoch numbers.
    pub epochs: Vec<f64>,
    /// Training loss per epoch (units as `y_label` says).
    pub train: Vec<f64>,
    /// Validation loss per epoch; may be empty.
    pub validation: Vec<f64>,
    /// The epoch whose weights the model keeps (the best validation loss), marked on the
    /// figure; `None` when unknown.
    pub kept_epoch: Option<f64>,
    /// The y axis' label (what the loss is, with its unit); empty: the standardised parameter
    /// loss ("loss (mean squared error, standardised)").
    pub y_label: String,
}

/// Draw training and validation loss against the epoch, log scale, to `path` (.svg or .png).
pub fn render_training(h: &LossHistory, path: &Path, size: (u32, u32)) -> Result<(), PlotError> {
    if h.epochs.is_empty() || h.train.len() != h.epochs.len() {
        return Err(PlotError::Empty(
            "the training history has no epochs".into(),
        ));
    }
    // A NaN epoch (a diverged one) is left out of the curve as drawn; an infinite or absurdly
    // large loss would take the log axis with it.
    let drawn = |v: &[f64]| -> Vec<(usize, f64)> {
        v.iter()
            .copied()
            .enumerate()
            .filter(|(_, x)| !x.is_nan())
            .collect()
    };
    crate::check_values("the training loss", drawn(&h.train))?;
    crate::check_values("the validation loss", drawn(&h.validation))?;
    with_backend!(path, size, |root| draw(&root, h, path))
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    h: &LossHistory,
    path: &Path,
) -> Result<(), PlotError> {
    let e = draw_err(path);
    root.fill(&WHITE).map_err(&e)?;
    let values = h
        .train
        .iter()
        .chain(&h.validation)
        .copied()
        .filter(|v| v.is_finite() && *v > 0.0);
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() {
        return Err(PlotError::Empty("no positive finite loss to draw".into()));
    }
    let (x0, x1) = (
        h.epochs[0],
        h.epochs[h.epochs.len() - 1].max(h.epochs[0] + 1.0),
    );
    let mut chart = ChartBuilder::on(root)
        .margin(15)
        .caption(&h.title, font(20))
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, decades(lo, hi).log_scale())
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_label_formatter(&|x| format!("{x:.0}"))
        .x_desc("epoch")
        .y_labels(10)
        .y_label_formatter(&|v| crate::tick(*v))
        .y_desc(if h.y_label.is_empty() {
            "loss (mean squared error, standardised)"
        } else {
            h.y_label.as_str()
        })
        .label_style(font(14))
        .axis_desc_style(font(15))
        .draw()
        .map_err(&e)?;
    draw_losses(&mut chart, h, (x0..=x1, decades(lo, hi)), path)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(font(14))
        .draw()
        .map_err(&e)?;
    Ok(())
}

/// A chart of the loss (log scale) against the epoch.
type LossChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, LogCoord<f64>>>;

/// The training and validation curves (their positive finite losses) and, where it lies in
/// `epochs`, a vertical line spanning `decades` at the epoch whose weights were kept.
fn draw_losses<'a, DB: DrawingBackend + 'a>(
    chart: &mut LossChart<'a, DB>,
    h: &LossHistory,
    (epochs, decades): (std::ops::RangeInclusive<f64>, std::ops::Range<f64>),
    path: &Path,
) -> Result<(), PlotError> {
    let e = draw_err(path);
    for (j, (name, series)) in [("training", &h.train), ("validation", &h.validation)]
        .into_iter()
        .enumerate()
    {
        if series.is_empty() {
            continue;
        }
        let c = series_colour(2 * j + 2);
        chart
            .draw_series(LineSeries::new(
                h.epochs
                    .iter()
                    .zip(series.iter())
                    .filter(|(_, v)| v.is_finite() && **v > 0.0)
                    .map(|(x, y)| (*x, *y)),
                c.stroke_width(2),
            ))
            .map_err(&e)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    if let Some(kept) = h.kept_epoch.filter(|k| epochs.contains(k)) {
        let std::ops::Range { start: y0, end: y1 } = decades;
        let grey = RGBColor(90, 90, 90);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(kept, y0), (kept, y1)],
                grey.stroke_width(1),
            )))
            .map_err(&e)?
            .label(format!("kept weights: epoch {kept:.0}"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(1))
            });
    }
    Ok(())
}

/// The whole decades around `[lo, hi]` (both > 0): a log axis over them has a labelled decade
/// at each end.
pub(crate) fn decades(lo: f64, hi: f64) -> std::ops::Range<f64> {
    let bottom = 10f64.powf(lo.log10().floor());
    let mut top = 10f64.powf(hi.log10().ceil());
    if top <= bottom {
        top = bottom * 10.0;
    }
    // A hair wider, so the end decades' labels survive the rounding of powf.
    bottom * (1.0 - 1e-9)..top * (1.0 + 1e-9)
}
