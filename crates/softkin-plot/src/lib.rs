//! Figures for softkin, drawn with plotters to SVG or PNG (chosen by the file extension):
//!
//! * [`render_shape`]: one sample's backbone, surface paths and fitted models in three
//!   orthographic views (x–z, y–z, x–y) and an isometric view, equal axis scales, mm, a legend
//!   naming each model with its mean deviation (a model that coincides with another dashed and
//!   named so), tip frames as t/n/b arrows (paper Figs. 4–5), and a panel of each model's
//!   distance from the backbone against arc length;
//! * [`render_errors`]: per model, box plots over a dataset of the mean deviation (log scale) and
//!   of the tip tangent, normal and binormal errors;
//! * [`render_training`]: training and validation loss per epoch (log scale);
//! * [`render_ik`]: an inverse-kinematics trajectory — targets, the model's and the true tips
//!   (equal scales), the pressures found and the true tip error along the path;
//! * [`render_view`]: an interactive 3-D view of a dataset in one self-contained HTML page
//!   (plotly.js embedded) — each sample's backbone, surface paths, models and tip frames, a
//!   slider over the samples, robots, forward kinematics and IK targets.
//!
//! PNG text uses DejaVu Sans, embedded in the binary (`fonts/`, Bitstream Vera licence), so no
//! system font discovery and no desktop are needed.

#![warn(missing_docs, clippy::print_stdout, clippy::print_stderr)]

mod error_boxplots;
mod shape;
mod training;
mod trajectory;
mod view;

pub use error_boxplots::{render_errors, ErrorSeries};
pub use shape::{render_shape, ModelCurve, ShapePlot, TipTriad};
pub use training::{render_training, LossHistory};
pub use trajectory::{render_ik, IkTrajectory};
pub use view::{
    render_view, view_html, FkCurve, View, ViewOptions, ViewSample, DEFAULT_POINT_BUDGET,
};

use plotters::prelude::*;
use std::path::Path;

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The output extension is neither `.svg` nor `.png`.
    #[error("{0}: the figure's file name must end in .svg or .png")]
    Format(String),
    /// The figure has nothing to draw.
    #[error("nothing to draw: {0}")]
    Empty(String),
    /// A fits file does not belong to the dataset it is drawn with.
    #[error("{0}")]
    Mismatch(String),
    /// A value that no axis can hold: not finite, or beyond [`MAX_PLOTTED`] in magnitude.
    #[error("cannot draw {0}")]
    Value(String),
    /// Drawing or writing failed.
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The output file.
        path: String,
        /// What the backend says.
        message: String,
    },
}

/// The embedded DejaVu Sans.
static FONT: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is valid TrueType shipped with the crate; a failure here would only lose
        // PNG text, which the tests would catch.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Which backend a path asks for.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Svg,
    Png,
}

fn kind_of(path: &Path) -> Result<Kind, PlotError> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("svg") => Ok(Kind::Svg),
        Some("png") => Ok(Kind::Png),
        _ => Err(PlotError::Format(path.display().to_string())),
    }
}

/// Convert a backend error for `path`.
fn draw_err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::Draw {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// The replacement of the figure `path` ([`softkin::files::AtomicFile`]): drawn into its
/// temporary file (same extension, so the backend picks the same format), renamed into place
/// only when complete. Refuses a folder that does not exist with a plain message.
pub(crate) fn replacement(path: &Path) -> Result<softkin::files::AtomicFile, PlotError> {
    softkin::files::AtomicFile::new(path).map_err(|e| PlotError::Draw {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// The largest magnitude a plotted value may have (in its axis unit): beyond it the axis
/// ranges and tick computations overflow, and no real series of softkin gets near.
pub const MAX_PLOTTED: f64 = 1e12;

/// Refuses a series value that is not finite or beyond [`MAX_PLOTTED`] (`what` names the
/// series, `at` the entry).
pub(crate) fn check_values(
    what: &str,
    values: impl IntoIterator<Item = (usize, f64)>,
) -> Result<(), PlotError> {
    for (at, v) in values {
        if !(v.is_finite() && v.abs() <= MAX_PLOTTED) {
            return Err(PlotError::Value(format!(
                "{what}: entry {} is {v:e}, not a finite value of at most {MAX_PLOTTED:e} in \
                 magnitude (the file is damaged, or not what it claims)",
                at + 1
            )));
        }
    }
    Ok(())
}

/// Move a finished figure into place; a failed one's temporary file is removed with `file`, so
/// an existing figure is never replaced by a blank or half-written one.
pub(crate) fn finish(
    result: Result<(), PlotError>,
    file: softkin::files::AtomicFile,
) -> Result<(), PlotError> {
    result?;
    let path = file.path().display().to_string();
    file.commit().map_err(|e| PlotError::Draw {
        path,
        message: e.to_string(),
    })
}

/// Run `draw` on an SVG or PNG drawing area for `path`, `size` pixels: drawn into a temporary
/// file beside it, renamed into place only when complete.
macro_rules! with_backend {
    ($path:expr, $size:expr, |$root:ident| $body:expr) => {{
        crate::register_font();
        let final_path: &std::path::Path = $path;
        let kind = crate::kind_of(final_path)?;
        let file = crate::replacement(final_path)?;
        let tmp = file.temp_path().to_path_buf();
        let result = (|| -> Result<(), crate::PlotError> {
            match kind {
                crate::Kind::Svg => {
                    let $root = plotters::prelude::SVGBackend::new(&tmp, $size).into_drawing_area();
                    $body?;
                    $root.present().map_err(crate::draw_err(final_path))
                }
                crate::Kind::Png => {
                    let $root =
                        plotters::prelude::BitMapBackend::new(&tmp, $size).into_drawing_area();
                    $body?;
                    $root.present().map_err(crate::draw_err(final_path))
                }
            }
        })();
        crate::finish(result, file)
    }};
}
pub(crate) use with_backend;

/// What drawing on a backend `DB` returns.
pub(crate) type DrawResult<DB> =
    Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// The colour of the `i`-th model series.
pub(crate) fn series_colour(i: usize) -> RGBColor {
    const C: [RGBColor; 6] = [
        RGBColor(214, 39, 40),
        RGBColor(255, 127, 14),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
    C[i % C.len()]
}

/// The load of a sample for a figure's title: `, pressure [230, 0, 0] mbar, gravity (0.00,
/// -9.81, 0.00) m/s²` (each part only where the sample has it).
pub fn load_caption(s: &softkin::Sample) -> String {
    let mut out = String::new();
    if !s.pressure.is_empty() {
        let p: Vec<String> = s
            .pressure
            .iter()
            .map(|p| format!("{:.0}", p / 100.0))
            .collect();
        out.push_str(&format!(", pressure [{}] mbar", p.join(", ")));
    }
    if s.gravity.norm() > 0.0 {
        out.push_str(&format!(
            ", gravity ({:.2}, {:.2}, {:.2}) m/s²",
            s.gravity.x, s.gravity.y, s.gravity.z
        ));
    }
    out
}

/// A figure font of `size` pixels.
pub(crate) fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().color(&BLACK)
}

/// A tick label for log axes: plain decimals between 0.01 and 10 000, else scientific.
pub(crate) fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&a) {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}
