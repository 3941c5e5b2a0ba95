//! An interactive 3-D view of a dataset in one self-contained HTML page: each sample's
//! backbone, surface paths, fitted models and tip frames, a slider over the samples, a robot's
//! segments, forward kinematics and inverse-kinematics targets.
//!
//! The figure is built with the `plotly` crate and drawn by plotly.js (WebGL), which the page
//! embeds: it opens without network access. Coordinates are drawn in mm, rounded to 0.1 µm.

use crate::{series_colour, IkTrajectory, PlotError, ShapePlot, TipTriad};
use plotly::color::{Rgb, Rgba};
use plotly::common::{DashType, Font, Line, Marker, MarkerSymbol, Mode, Position, Title};
use plotly::layout::{
    Animation, AnimationMode, AnimationOptions, AspectMode, AspectRatio, Axis, Camera, Eye, Frame,
    FrameSettings, LayoutScene, Margin, Slider, SliderCurrentValue, SliderStepBuilder,
    TransitionSettings,
};
use plotly::{Configuration, Layout, Plot, Scatter3D, Trace, Traces};
use softkin::{Point3, Vector3};
use std::collections::HashMap;
use std::path::Path;

/// How many points all samples of a view may hold together by default (about 27 bytes each in
/// the page): a dataset with more is shown by an evenly spaced subset of its samples, which the
/// page says. With the embedded plotly.js (4.7 MB) a page stays under about 16 MB.
pub const DEFAULT_POINT_BUDGET: usize = 400_000;

/// Points drawn along each model curve of one segment (the curves are smooth).
const CURVE_POINTS: usize = 65;

/// Colour of the backbone, the reference tip frame and the robot's segment bases.
fn black() -> Rgb {
    Rgb::new(0, 0, 0)
}

/// Colour of the surface paths.
fn grey() -> Rgb {
    Rgb::new(160, 160, 160)
}

/// One sample of a view: one step of its slider.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewSample {
    /// The sample's id (the slider's label).
    pub id: String,
    /// The line shown above the plot for this sample (load, mean deviations).
    pub caption: String,
    /// Backbone, surface paths, model curves and tip frames ([`ShapePlot`]; a robot's models
    /// chained, as [`ShapePlot::from_robot_fits`] draws them).
    pub shape: ShapePlot,
    /// Where each segment of a robot starts (its backbone's first point) `[m]`; empty for one
    /// actuator.
    pub segment_bases: Vec<Point3>,
    /// The robot's forward kinematics for this sample, if one was given.
    pub fk: Option<FkCurve>,
}

/// A robot rebuilt by forward kinematics (a `softkin-fk` record): each segment's backbone and
/// the frames where the segments start and where the robot ends.
#[derive(Clone, Debug, PartialEq)]
pub struct FkCurve {
    /// Name in the legend.
    pub name: String,
    /// Each segment's backbone, base → tip `[m]`.
    pub segments: Vec<Vec<Point3>>,
    /// Each segment's base frame, then the end frame.
    pub frames: Vec<TipTriad>,
}

impl FkCurve {
    /// The curve of one record of a `softkin-fk` file (its frames are column-major 4×4
    /// matrices; one that is not a rigid transform is an error that names `source`).
    pub fn from_record(
        name: String,
        source: &str,
        record: &softkin::FkRecord,
    ) -> Result<FkCurve, PlotError> {
        let triad = |m: &[f64; 16], what: String| {
            let f = softkin::frame_from_column_major(m).ok_or_else(|| {
                PlotError::Mismatch(format!(
                    "{source}: sample {:?}: {what} is not a rigid transform",
                    record.id
                ))
            })?;
            let r = f.rotation.to_rotation_matrix();
            let col = |j: usize| r.matrix().column(j).into_owned();
            Ok::<_, PlotError>(TipTriad {
                origin: Point3::from(f.translation.vector),
                t: col(2),
                n: Some(col(0)),
                b: Some(col(1)),
            })
        };
        let mut frames = Vec::with_capacity(record.segments.len() + 1);
        for (k, s) in record.segments.iter().enumerate() {
            frames.push(triad(&s.base_frame, format!("segments[{k}].base_frame"))?);
        }
        frames.push(triad(&record.end_frame, "end_frame".into())?);
        Ok(FkCurve {
            name,
            segments: record
                .segments
                .iter()
                .map(|s| s.backbone.iter().map(|p| Point3::from(*p)).collect())
                .collect(),
            frames,
        })
    }
}

/// Everything [`render_view`] draws.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// The page's title (e.g. the dataset's name).
    pub title: String,
    /// A note shown under the title (e.g. that only some samples are shown); empty for none.
    pub note: String,
    /// The samples, in slider order.
    pub samples: Vec<ViewSample>,
    /// The index in `samples` of the one shown when the page opens.
    pub active: usize,
    /// An inverse-kinematics trajectory (targets, the model's and the true tips), shown with
    /// every sample.
    pub ik: Option<IkTrajectory>,
}

/// What [`View::of_dataset`] shows.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewOptions {
    /// The sample shown when the page opens (default: the dataset's first); always among the
    /// samples shown.
    pub first: Option<String>,
    /// How many points all samples shown may hold together ([`DEFAULT_POINT_BUDGET`]).
    pub point_budget: usize,
}

impl Default for ViewOptions {
    fn default() -> Self {
        ViewOptions {
            first: None,
            point_budget: DEFAULT_POINT_BUDGET,
        }
    }
}

impl View {
    /// The view of `dataset` (named `name`) with the models of `fits` (each named by its
    /// file) and, for robots, the forward kinematics of `fk` (named by its file).
    ///
    /// Every fits file must hold a fit of every sample shown, and every record of `fk` must be
    /// of a sample of the dataset (a prediction's record, of no sample, is shown with every
    /// sample): otherwise the files are of another dataset, an error that says so. A dataset
    /// with more points than `options.point_budget` is shown by an evenly spaced subset of its
    /// samples, and [`View::note`] says which.
    pub fn of_dataset(
        name: &str,
        dataset: &softkin::Dataset,
        fits: &[(String, softkin::FitsFile)],
        fk: Option<(&str, &softkin::FkReport)>,
        options: &ViewOptions,
    ) -> Result<View, PlotError> {
        let samples = &dataset.samples;
        if samples.is_empty() {
            return Err(PlotError::Empty(format!("{name} has no sample")));
        }
        let first = match &options.first {
            Some(id) => samples
                .iter()
                .position(|s| &s.id == id)
                .ok_or_else(|| unknown_sample(name, samples, id))?,
            None => 0,
        };
        let fk = fk
            .map(|(source, report)| FkIndex::new(source, report, samples))
            .transpose()?;
        let budget_per_sample = points_of(&samples[first], fits.len());
        let shown = subset(
            samples.len(),
            first,
            (options.point_budget / budget_per_sample.max(1)).max(1),
        );
        let lookup: Vec<FitsIndex> = fits.iter().map(FitsIndex::new).collect();
        let mut out = Vec::with_capacity(shown.len());
        for &i in &shown {
            out.push(view_sample(name, &samples[i], &lookup, fk.as_ref())?);
        }
        let active = shown.iter().position(|&i| i == first).unwrap_or(0);
        let note = if shown.len() < samples.len() {
            format!(
                "showing {} of the {} samples, evenly spaced (every {:.1}th), to keep the page \
                 small; `--sample ID` opens on another",
                shown.len(),
                samples.len(),
                samples.len() as f64 / shown.len() as f64
            )
        } else {
            String::new()
        };
        Ok(View {
            title: format!("{} — {} samples", file_name(name), samples.len()),
            note,
            samples: out,
            active,
            ik: None,
        })
    }
}

/// The error for a `--sample` that is not in the dataset: the valid ids (the first 20 of
/// many).
fn unknown_sample(name: &str, samples: &[softkin::Sample], id: &str) -> PlotError {
    let ids: Vec<&str> = samples.iter().take(20).map(|s| s.id.as_str()).collect();
    let more = if samples.len() > ids.len() {
        format!(
            ", … ({} in all, the last {:?})",
            samples.len(),
            samples[samples.len() - 1].id
        )
    } else {
        String::new()
    };
    PlotError::Mismatch(format!(
        "{name} has no sample {id:?}; its samples are {}{more}",
        ids.join(", ")
    ))
}

/// The points a view holds for `sample` with `models` models (the page's size grows with them).
fn points_of(sample: &softkin::Sample, models: usize) -> usize {
    let (paths, backbone, segments) = if sample.is_robot() {
        let paths: usize = sample
            .segments
            .iter()
            .flat_map(|s| s.paths.iter().map(Vec::len))
            .sum();
        let backbone = sample
            .segments
            .iter()
            .map(|s| s.backbone.as_ref().map_or(0, Vec::len))
            .sum::<usize>();
        (paths, backbone, sample.segments.len())
    } else {
        let paths: usize = sample.paths.iter().map(Vec::len).sum();
        (paths, sample.backbone.as_ref().map_or(0, Vec::len), 1)
    };
    let backbone = backbone.max(paths / sample.paths.len().max(3));
    paths + backbone + models * (CURVE_POINTS * segments + 8) + 8
}

/// The indices of at most `max` (at least 1) of `n` samples, evenly spaced and in order,
/// `first` among them.
fn subset(n: usize, first: usize, max: usize) -> Vec<usize> {
    if n <= max {
        return (0..n).collect();
    }
    let max = max.max(1);
    let mut shown: Vec<usize> = (0..max).map(|k| k * n / max).collect();
    if !shown.contains(&first) {
        // In place of the nearest one.
        let at = shown
            .iter()
            .enumerate()
            .min_by_key(|(_, &i)| i.abs_diff(first))
            .map_or(0, |(at, _)| at);
        shown[at] = first;
        shown.sort_unstable();
    }
    shown
}

/// A fits file's fits by sample id.
struct FitsIndex<'a> {
    source: &'a str,
    samples: HashMap<&'a str, &'a softkin::SampleFit>,
    robots: HashMap<&'a str, &'a softkin::RobotSampleFit>,
}

impl<'a> FitsIndex<'a> {
    fn new((source, file): &'a (String, softkin::FitsFile)) -> FitsIndex<'a> {
        FitsIndex {
            source,
            samples: file.samples.iter().map(|f| (f.id.as_str(), f)).collect(),
            robots: file.robots.iter().map(|f| (f.id.as_str(), f)).collect(),
        }
    }
}

/// A `softkin-fk` file's records by sample id (a prediction's: one for every sample).
struct FkIndex<'a> {
    source: &'a str,
    name: String,
    records: HashMap<&'a str, &'a softkin::FkRecord>,
    prediction: Option<&'a softkin::FkRecord>,
}

impl<'a> FkIndex<'a> {
    fn new(
        source: &'a str,
        report: &'a softkin::FkReport,
        samples: &[softkin::Sample],
    ) -> Result<FkIndex<'a>, PlotError> {
        let name = format!("forward kinematics ({} bases)", report.bases);
        if report.prediction.is_some() {
            return Ok(FkIndex {
                source,
                name: format!("forward kinematics of the prediction ({})", report.bases),
                records: HashMap::new(),
                prediction: report.samples.first(),
            });
        }
        let ids: std::collections::HashSet<&str> = samples.iter().map(|s| s.id.as_str()).collect();
        if let Some(r) = report.samples.iter().find(|r| !ids.contains(r.id.as_str())) {
            return Err(PlotError::Mismatch(format!(
                "{source} holds the robot {:?}, which is not a sample of the dataset: was it \
                 rebuilt from fits of another dataset?",
                r.id
            )));
        }
        Ok(FkIndex {
            source,
            name,
            records: report.samples.iter().map(|r| (r.id.as_str(), r)).collect(),
            prediction: None,
        })
    }

    fn curve(&self, id: &str) -> Result<Option<FkCurve>, PlotError> {
        self.prediction
            .or_else(|| self.records.get(id).copied())
            .map(|r| FkCurve::from_record(self.name.clone(), self.source, r))
            .transpose()
    }
}

/// One sample of the view, its fits looked up in `fits`.
fn view_sample(
    name: &str,
    s: &softkin::Sample,
    fits: &[FitsIndex],
    fk: Option<&FkIndex>,
) -> Result<ViewSample, PlotError> {
    let missing = |f: &FitsIndex, what: &str| {
        PlotError::Mismatch(format!(
            "{} has no {what}fit of sample {:?}: was it fitted to {name}?",
            f.source, s.id
        ))
    };
    let (shape, segment_bases) = if s.is_robot() {
        let chosen = fits
            .iter()
            .map(|f| {
                let fit = f
                    .robots
                    .get(s.id.as_str())
                    .ok_or_else(|| missing(f, "robot "))?;
                Ok((f.source.to_owned(), (*fit).clone()))
            })
            .collect::<Result<Vec<_>, PlotError>>()?;
        let shape = ShapePlot::from_robot_fits(s.id.clone(), s, &chosen)?;
        let bases = (0..s.segments.len())
            .filter_map(|k| s.segment_sample(k)?.condense().ok())
            .filter_map(|(b, _)| b.points.first().copied())
            .collect();
        (shape, bases)
    } else {
        let chosen = fits
            .iter()
            .map(|f| {
                let fit = f.samples.get(s.id.as_str()).ok_or_else(|| missing(f, ""))?;
                Ok((f.source.to_owned(), (*fit).clone()))
            })
            .collect::<Result<Vec<_>, PlotError>>()?;
        (ShapePlot::from_fits(s.id.clone(), s, &chosen)?, Vec::new())
    };
    let deviations: Vec<String> = shape
        .models
        .iter()
        .map(|m| format!("{} {:.3} mm", escape(&m.name), m.mean_deviation * 1e3))
        .collect();
    let mut caption = format!(
        "sample {}{}",
        escape(&s.id),
        escape(&crate::load_caption(s))
    );
    if !deviations.is_empty() {
        caption += &format!("<br>mean deviation: {}", deviations.join(" · "));
    }
    Ok(ViewSample {
        id: s.id.clone(),
        caption,
        shape,
        segment_bases,
        fk: fk.map(|f| f.curve(&s.id)).transpose()?.flatten(),
    })
}

/// The last component of a path, for a title.
fn file_name(path: &str) -> String {
    Path::new(path)
        .file_name()
        .map_or_else(|| path.to_owned(), |n| n.to_string_lossy().into_owned())
}

/// `text` with `&`, `<` and `>` written as entities (plotly's labels read a little HTML).
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Write `view` to `path` as one self-contained HTML page (plotly.js embedded), atomically: an
/// existing file is replaced only by a complete page.
pub fn render_view(view: &View, path: &Path) -> Result<(), PlotError> {
    let html = view_html(view)?;
    let file = crate::replacement(path)?;
    let result = std::fs::write(file.temp_path(), html).map_err(|e| PlotError::Draw {
        path: path.display().to_string(),
        message: e.to_string(),
    });
    crate::finish(result, file)
}

/// The page of `view`: plotly.js, the figure as JSON, and a few lines of script that draw it.
///
/// When the plot is drawn, the element `#softkin-status` gets `data-ready="yes"` and
/// `data-ready-ms` (milliseconds since the page started loading); every uncaught script error
/// is listed in it (`data-errors`, the count, and one `<li>` each), so that a headless browser's
/// DOM dump shows whether the page worked. The arrow keys step through the samples.
pub fn view_html(view: &View) -> Result<String, PlotError> {
    let plot = figure(view)?;
    // JSON never holds `<` outside strings; inside them `\u003c` keeps `</script>` in a
    // sample id from ending the script.
    let json = plot.to_json().replace('<', "\\u003c");
    let title = escape(&view.title);
    Ok(format!(
        "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"generator\" content=\"softkin {version}\">\n<title>{title}</title>\n\
         <style>html,body{{margin:0;height:100%;font-family:sans-serif}}\
         #softkin-view{{width:100%;height:100%}}</style>\n\
         <script>{ERROR_HOOK}</script>\n{plotly}\n</head>\n<body>\n\
         <div id=\"softkin-view\"></div>\n\
         <ul id=\"softkin-status\" hidden data-ready=\"no\" data-errors=\"0\"></ul>\n\
         <script>\nconst figure = {json};\n{DRAW}</script>\n</body>\n</html>\n",
        version = env!("CARGO_PKG_VERSION"),
        plotly = plotly_js(),
    ))
}

/// Records every uncaught error and rejected promise in `#softkin-status`.
const ERROR_HOOK: &str = r#"
window.softkinError = function (message) {
  const status = document.getElementById("softkin-status");
  if (!status) { window.addEventListener("DOMContentLoaded", () => window.softkinError(message)); return; }
  const item = document.createElement("li");
  item.textContent = String(message);
  status.appendChild(item);
  status.dataset.errors = String(status.children.length);
};
window.addEventListener("error", (e) => window.softkinError(e.message || e));
window.addEventListener("unhandledrejection", (e) => window.softkinError(e.reason));
"#;

/// Draws `figure`, marks the page ready, and steps the slider with the arrow keys.
const DRAW: &str = r#"
const view = document.getElementById("softkin-view");
Plotly.newPlot(view, figure).then(() => {
  const status = document.getElementById("softkin-status");
  status.dataset.readyMs = performance.now().toFixed(0);
  status.dataset.ready = "yes";
  const names = (figure.frames || []).map((f) => f.name);
  let current = figure.layout.sliders ? figure.layout.sliders[0].active : 0;
  view.on("plotly_sliderchange", (e) => { current = e.step._index; });
  document.addEventListener("keydown", (e) => {
    const step = { ArrowRight: 1, ArrowLeft: -1 }[e.key];
    if (!step || names.length === 0) return;
    current = Math.min(names.length - 1, Math.max(0, current + step));
    Plotly.animate(view, [names[current]], { mode: "immediate", frame: { duration: 0, redraw: true }, transition: { duration: 0 } });
    Plotly.relayout(view, { "sliders[0].active": current });
  });
}).catch((e) => window.softkinError(e));
"#;

/// plotly.js from the `plotly` crate, as one `<script>` element (the crate's page also embeds
/// MathJax, which a view does not use).
fn plotly_js() -> String {
    let all = Plot::offline_js_sources();
    match all.find("</script>") {
        Some(end) => all[..end + "</script>".len()].to_owned(),
        None => all,
    }
}

/// A coordinate in metres as drawn: mm, rounded to 0.1 µm (keeps the page small).
fn mm(v: f64) -> f64 {
    (v * 1e7).round() / 1e4
}

/// Polylines as one trace's coordinates, `None` (a gap) between them and at missing points.
#[derive(Default)]
struct Xyz {
    x: Vec<Option<f64>>,
    y: Vec<Option<f64>>,
    z: Vec<Option<f64>>,
}

impl Xyz {
    fn push(&mut self, p: Option<&Point3>) {
        self.x.push(p.map(|p| mm(p.x)));
        self.y.push(p.map(|p| mm(p.y)));
        self.z.push(p.map(|p| mm(p.z)));
    }

    /// Appends `line`, after a gap if the trace already holds a line.
    fn line<'a>(&mut self, line: impl IntoIterator<Item = Option<&'a Point3>>) {
        if !self.x.is_empty() {
            self.push(None);
        }
        for p in line {
            self.push(p);
        }
    }

    fn points(&self) -> impl Iterator<Item = [f64; 3]> + '_ {
        (0..self.x.len()).filter_map(|i| Some([self.x[i]?, self.y[i]?, self.z[i]?]))
    }

    fn trace(self) -> Box<Scatter3D<Option<f64>, Option<f64>, Option<f64>>> {
        Scatter3D::new(self.x, self.y, self.z)
    }
}

/// A tip frame's t, n, b arrows of length `arrow` `[m]`, one line each (with gaps between).
fn triad(xyz: &mut Xyz, tri: &TipTriad, arrow: f64) {
    for v in [Some(tri.t), tri.n, tri.b].into_iter().flatten() {
        let end = tri.origin + v * arrow;
        xyz.line([Some(&tri.origin), Some(&end)]);
    }
}

/// At most about `n` of `points`, evenly spaced, the last included.
fn thinned(points: &[Point3], n: usize) -> Vec<&Point3> {
    let step = points.len().div_ceil(n.max(2)).max(1);
    let mut out: Vec<&Point3> = points.iter().step_by(step).collect();
    if let Some(last) = points.last() {
        if points.len() > 1 && !(points.len() - 1).is_multiple_of(step) {
            out.push(last);
        }
    }
    out
}

/// The traces of one sample, the same ones (in the same order and style) for every sample:
/// surface paths, backbone, segment bases, each model's curve, the reference tip frame, each
/// model's tip frame, the forward-kinematics curve and its frames.
struct SampleTraces {
    traces: Vec<(Xyz, Style)>,
}

/// How a trace is drawn.
#[derive(Clone)]
struct Style {
    name: String,
    colour: Rgb,
    width: f64,
    dash: bool,
    markers: Option<(MarkerSymbol, usize)>,
    /// The legend group (a model's tip frame goes with its curve), and whether this trace
    /// shows the group's legend entry.
    group: String,
    legend: bool,
    /// Letters at the ends of a tip frame's arrows.
    letters: bool,
}

impl Style {
    fn line(name: &str, colour: Rgb, width: f64) -> Style {
        Style {
            name: name.to_owned(),
            colour,
            width,
            dash: false,
            markers: None,
            group: name.to_owned(),
            legend: true,
            letters: false,
        }
    }
}

/// The arrow length of the tip frames `[m]`: 15 % of the largest extent of the data, as in the
/// shape figures.
fn arrow_length(plot: &ShapePlot) -> f64 {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in plot
        .backbone
        .iter()
        .chain(plot.paths.iter().flatten().flatten())
        .chain(plot.models.iter().flat_map(|m| m.points.iter()))
    {
        lo = lo.inf(&p.coords);
        hi = hi.sup(&p.coords);
    }
    0.15 * (hi - lo).max().max(1e-3)
}

impl SampleTraces {
    fn of(s: &ViewSample, models: &[String], fk: Option<&str>, robot: bool) -> SampleTraces {
        let plot = &s.shape;
        let arrow = arrow_length(plot);
        let mut traces = Vec::new();
        let mut paths = Xyz::default();
        for p in &plot.paths {
            paths.line(p.iter().map(Option::as_ref));
        }
        traces.push((paths, Style::line("surface paths", grey(), 2.0)));
        let mut backbone = Xyz::default();
        backbone.line(plot.backbone.iter().map(Some));
        let mut style = Style::line("backbone", black(), 3.0);
        style.markers = Some((MarkerSymbol::Circle, 2));
        traces.push((backbone, style));
        if robot {
            let mut bases = Xyz::default();
            for b in &s.segment_bases {
                bases.push(Some(b));
            }
            let mut style = Style::line("segment bases", black(), 0.0);
            style.markers = Some((MarkerSymbol::Diamond, 5));
            traces.push((bases, style));
        }
        let same = crate::shape::coinciding(plot);
        for (i, name) in models.iter().enumerate() {
            let mut curve = Xyz::default();
            if let Some(m) = plot.models.get(i) {
                curve.line(
                    thinned(&m.points, CURVE_POINTS * s.segment_bases.len().max(1))
                        .into_iter()
                        .map(Some),
                );
            }
            let mut style = Style::line(name, series_colour_rgb(i), 6.0);
            style.dash = same.get(i).is_some_and(Option::is_some);
            traces.push((curve, style));
        }
        let mut reference = Xyz::default();
        triad(&mut reference, &plot.reference, arrow);
        let mut style = Style::line("reference tip frame (t, n, b)", black(), 4.0);
        style.letters = true;
        traces.push((reference, style));
        for (i, name) in models.iter().enumerate() {
            let mut tip = Xyz::default();
            if let Some(m) = plot.models.get(i) {
                triad(&mut tip, &m.tip, arrow * (1.15 + 0.12 * i as f64));
            }
            let mut style = Style::line(&format!("{name} tip frame"), series_colour_rgb(i), 2.0);
            style.group = name.clone();
            style.legend = false;
            traces.push((tip, style));
        }
        if let Some(name) = fk {
            let colour = series_colour_rgb(models.len());
            let (mut curve, mut frames) = (Xyz::default(), Xyz::default());
            if let Some(f) = &s.fk {
                for seg in &f.segments {
                    curve.line(seg.iter().map(Some));
                }
                for tri in &f.frames {
                    triad(&mut frames, tri, 0.5 * arrow);
                }
            }
            traces.push((curve, Style::line(name, colour, 5.0)));
            let mut style = Style::line(&format!("{name}: segment and end frames"), colour, 2.0);
            style.group = name.to_owned();
            style.legend = false;
            traces.push((frames, style));
        }
        SampleTraces { traces }
    }

    fn points(&self) -> impl Iterator<Item = [f64; 3]> + '_ {
        self.traces.iter().flat_map(|(xyz, _)| xyz.points())
    }

    /// The traces with their style (the figure's data), or only their coordinates (a frame's).
    fn into_traces(self, styled: bool) -> Vec<Box<dyn Trace>> {
        self.traces
            .into_iter()
            .map(|(xyz, style)| styled_trace(xyz, &style, styled))
            .collect()
    }
}

fn styled_trace(xyz: Xyz, style: &Style, styled: bool) -> Box<dyn Trace> {
    let letters = style.letters.then(|| {
        // Each arrow is [origin, end, gap]: its letter at the end.
        let n = xyz.x.len();
        (0..n)
            .map(|i| match i % 3 {
                1 => ["t", "n", "b"].get(i / 3).copied().unwrap_or("").to_owned(),
                _ => String::new(),
            })
            .collect::<Vec<String>>()
    });
    let mut line = Line::new().color(style.colour).width(style.width);
    if style.dash {
        line = line.dash(DashType::Dash);
    }
    let trace = xyz.trace();
    if !styled {
        // A frame: the coordinates and what changes between samples.
        return trace.line(line);
    }
    let mode = match (
        style.markers.is_some(),
        style.width > 0.0,
        letters.is_some(),
    ) {
        (true, true, _) => Mode::LinesMarkers,
        (true, false, _) => Mode::Markers,
        (false, _, true) => Mode::LinesText,
        (false, _, false) => Mode::Lines,
    };
    let mut trace = trace
        .name(&style.name)
        .mode(mode)
        .legend_group(&style.group)
        .show_legend(style.legend)
        .connect_gaps(false)
        .line(line);
    if let Some((symbol, size)) = &style.markers {
        trace = trace.marker(
            Marker::new()
                .symbol(symbol.clone())
                .size(*size)
                .color(style.colour),
        );
    }
    if let Some(text) = letters {
        trace = trace.text_array(text).text_position(Position::TopCenter);
    }
    trace
}

/// [`series_colour`] as plotly's colour.
fn series_colour_rgb(i: usize) -> Rgb {
    let c = series_colour(i);
    Rgb::new(c.0, c.1, c.2)
}

/// The inverse-kinematics traces: targets (green circles on a line), the model's tips (purple
/// crosses), the true tips (brown dots).
fn ik_traces(t: &IkTrajectory) -> Vec<(Xyz, Style)> {
    let series = |points: &mut dyn Iterator<Item = &[f64; 3]>| {
        let mut xyz = Xyz::default();
        for p in points {
            xyz.push(Some(&Point3::from(*p)));
        }
        xyz
    };
    let mut target = Style::line("IK target", series_colour_rgb(3), 1.0);
    target.markers = Some((MarkerSymbol::CircleOpen, 5));
    let mut model = Style::line(
        "IK: the model's tip at the pressures found",
        series_colour_rgb(4),
        0.0,
    );
    model.markers = Some((MarkerSymbol::X, 4));
    let mut truth = Style::line("IK: the re-simulated (true) tip", series_colour_rgb(5), 0.0);
    truth.markers = Some((MarkerSymbol::Circle, 3));
    vec![
        (series(&mut t.targets.iter()), target),
        (series(&mut t.model_tips.iter()), model),
        (series(&mut t.true_tips.iter().flatten()), truth),
    ]
}

/// Checks that every number the view draws is finite and of plottable size.
fn check(view: &View) -> Result<(), PlotError> {
    if view.active >= view.samples.len() {
        return Err(PlotError::Empty(format!(
            "the view has {} samples, none at index {}",
            view.samples.len(),
            view.active
        )));
    }
    for s in &view.samples {
        let plot = &s.shape;
        let all = plot
            .backbone
            .iter()
            .chain(plot.paths.iter().flatten().flatten())
            .chain(plot.models.iter().flat_map(|m| m.points.iter()))
            .chain(s.fk.iter().flat_map(|f| f.segments.iter().flatten()));
        crate::check_values(
            &format!("sample {:?}", s.id),
            all.enumerate()
                .flat_map(|(i, p)| p.iter().map(move |&v| (i, v * 1e3))),
        )?;
    }
    if let Some(t) = &view.ik {
        let all = t
            .targets
            .iter()
            .chain(&t.model_tips)
            .chain(t.true_tips.iter().flatten());
        crate::check_values(
            "the IK trajectory",
            all.enumerate()
                .flat_map(|(i, p)| p.iter().map(move |&v| (i, v * 1e3))),
        )?;
    }
    Ok(())
}

/// The plotly figure of `view`: the first sample's traces (styled), one animation frame per
/// sample and a slider over them, the IK traces, and one scene of equal axis scales that holds
/// every sample.
fn figure(view: &View) -> Result<Plot, PlotError> {
    check(view)?;
    let models: Vec<String> = view.samples[view.active]
        .shape
        .models
        .iter()
        .map(|m| m.name.clone())
        .collect();
    let robot = view.samples.iter().any(|s| !s.segment_bases.is_empty());
    let fk = view
        .samples
        .iter()
        .find_map(|s| s.fk.as_ref().map(|f| f.name.clone()));
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    let mut grow = |p: [f64; 3]| {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    };
    let mut plot = Plot::new();
    let mut frames = Vec::with_capacity(view.samples.len());
    for (i, s) in view.samples.iter().enumerate() {
        let traces = SampleTraces::of(s, &models, fk.as_deref(), robot);
        traces.points().for_each(&mut grow);
        let per_sample = traces.traces.len();
        if i == view.active {
            plot.add_traces(SampleTraces::of(s, &models, fk.as_deref(), robot).into_traces(true));
        }
        if view.samples.len() > 1 {
            let mut data = Traces::new();
            for t in traces.into_traces(false) {
                data.push(t);
            }
            frames.push(
                Frame::new()
                    .name(s.id.clone())
                    .data(data)
                    .traces((0..per_sample).collect())
                    .layout(Layout::new().title(title(view, s))),
            );
        }
    }
    if let Some(t) = &view.ik {
        for (xyz, style) in ik_traces(t) {
            xyz.points().for_each(&mut grow);
            plot.add_trace(styled_trace(xyz, &style, true));
        }
    }
    let steps = frames.len();
    for f in frames {
        plot.add_frame(f);
    }
    let mut layout = Layout::new()
        .title(title(view, &view.samples[view.active]))
        .margin(Margin::new().left(0).right(0).top(90).bottom(0))
        .scene(scene(lo, hi));
    if steps > 0 {
        layout = layout.sliders(vec![slider(&view.samples, view.active)?]);
    }
    plot.set_layout(layout);
    plot.set_configuration(
        Configuration::new()
            .responsive(true)
            .display_logo(false)
            .typeset_math(false),
    );
    Ok(plot)
}

/// The title of the view showing sample `s`: the view's title and note, and the sample's
/// caption.
fn title(view: &View, s: &ViewSample) -> Title {
    let mut text = format!("<b>{}</b>", escape(&view.title));
    if !view.note.is_empty() {
        text += &format!(" <i>({})</i>", escape(&view.note));
    }
    text += "<br>";
    text += &s.caption;
    Title::with_text(text)
        .font(Font::new().size(14))
        .x(0.01)
        .x_anchor(plotly::common::Anchor::Left)
}

/// One scene of equal axis scales (mm) that holds every point from `lo` to `hi`, seen from
/// azimuth −60°, elevation 25° (the shape figures' isometric view).
fn scene(lo: [f64; 3], hi: [f64; 3]) -> LayoutScene {
    let span: Vec<f64> = (0..3).map(|k| (hi[k] - lo[k]).max(1e-3)).collect();
    let pad = 0.05 * span.iter().copied().fold(0.0, f64::max);
    let largest = span.iter().copied().fold(0.0, f64::max) + 2.0 * pad;
    let axis = |k: usize, name: &str| {
        Axis::new()
            .title(Title::with_text(format!("{name} [mm]")))
            .range(vec![lo[k] - pad, hi[k] + pad])
            .auto_range(false)
    };
    let ratio = |k: usize| (span[k] + 2.0 * pad) / largest;
    let (az, el) = ((-60f64).to_radians(), 25f64.to_radians());
    let eye = 1.9;
    LayoutScene::new()
        .x_axis(axis(0, "x"))
        .y_axis(axis(1, "y"))
        .z_axis(axis(2, "z"))
        .aspect_mode(AspectMode::Manual)
        .aspect_ratio(AspectRatio::from((ratio(0), ratio(1), ratio(2))))
        .camera(
            Camera::new().eye(
                Eye::new()
                    .x(eye * el.cos() * az.cos())
                    .y(eye * el.cos() * az.sin())
                    .z(eye * el.sin()),
            ),
        )
}

/// The slider over the samples: one step per sample, labelled by its id (the labels of more
/// than 20 steps are hidden, the current one is shown above the slider).
fn slider(samples: &[ViewSample], active: usize) -> Result<Slider, PlotError> {
    let immediate = AnimationOptions::new()
        .mode(AnimationMode::Immediate)
        .frame(FrameSettings::new().duration(0).redraw(true))
        .transition(TransitionSettings::new().duration(0));
    let steps = samples
        .iter()
        .map(|s| {
            SliderStepBuilder::new()
                .label(s.id.clone())
                .animation(Animation::frames(vec![s.id.clone()]).options(immediate.clone()))
                .build()
                .map_err(|e| PlotError::Value(format!("the slider step of {:?}: {e}", s.id)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut slider = Slider::new()
        .active(active as i32)
        .steps(steps)
        .current_value(
            SliderCurrentValue::new()
                .prefix(format!("sample (of {}; ← → step): ", samples.len()))
                .font(Font::new().size(13).color(black())),
        );
    if samples.len() > 20 {
        slider = slider.font(Font::new().color(Rgba::new(0, 0, 0, 0.0)));
    }
    Ok(slider)
}
