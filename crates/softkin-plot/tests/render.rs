//! Each figure kind rendered to SVG and PNG from small fixtures, and the files checked.

use softkin::{integrate_profile, surface_paths_along, Point3, Vector3};
use softkin_plot::{
    render_errors, render_ik, render_shape, render_training, ErrorSeries, IkTrajectory,
    LossHistory, ModelCurve, ShapePlot, TipTriad,
};
use std::path::Path;

fn shape_fixture() -> ShapePlot {
    let (pts, tans) = integrate_profile(0.1, 25, |s| (8.0 * (1.0 - 5.0 * s), 2.5 - 8.0 * s));
    let paths = surface_paths_along(&pts, &tans, 0.0175, 3);
    let tip = *pts.last().unwrap();
    let t = *tans.last().unwrap();
    let n = (Vector3::x() - t * t.x).normalize();
    let shifted = |dx: f64| -> Vec<Point3> {
        pts.iter()
            .map(|p| p + Vector3::new(dx, 0.0, 0.0) * (p.z / 0.1))
            .collect()
    };
    ShapePlot {
        title: "fixture: sample case-1".into(),
        backbone: pts.clone(),
        paths: paths
            .into_iter()
            .map(|p| p.into_iter().map(Some).collect())
            .collect(),
        reference: TipTriad {
            origin: tip,
            t,
            n: Some(n),
            b: Some(t.cross(&n)),
        },
        models: ["pcc", "epcc", "hermite"]
            .iter()
            .enumerate()
            .map(|(i, name)| ModelCurve {
                name: name.to_string(),
                points: shifted(0.002 * (2 - i) as f64),
                mean_deviation: 1e-3 / (1 + i) as f64,
                deviation: (0..=10)
                    .map(|k| (0.01 * k as f64, 0.002 * (2 - i) as f64 * k as f64 / 10.0))
                    .collect(),
                tip: TipTriad {
                    origin: tip,
                    t,
                    n: Some(n),
                    b: None,
                },
            })
            .collect(),
    }
}

fn errors_fixture() -> Vec<ErrorSeries> {
    (0..3)
        .map(|i| ErrorSeries {
            name: ["pcc", "epcc", "hermite"][i].into(),
            mean_deviation: (0..40)
                .map(|k| 1e-4 * (1.0 + k as f64 / 10.0) / (1 + 5 * i) as f64)
                .collect(),
            tangent: (0..40)
                .map(|k| if i == 2 { 1e-14 } else { 5.0 + k as f64 * 0.1 })
                .collect(),
            normal: (0..40).map(|k| 0.1 + k as f64 * 0.01).collect(),
            binormal: (0..40).map(|k| 7.0 - k as f64 * 0.1).collect(),
        })
        .collect()
}

fn training_fixture() -> LossHistory {
    LossHistory {
        title: "training of a hermite model".into(),
        epochs: (1..=50).map(f64::from).collect(),
        train: (1..=50).map(|e| 1.0 / f64::from(e)).collect(),
        validation: (1..=50).map(|e| 1.2 / f64::from(e) + 0.01).collect(),
        kept_epoch: Some(42.0),
        y_label: String::new(),
    }
}

/// Set `SOFTKIN_KEEP_FIGURES=DIR` to keep the rendered fixtures for a look.
fn keep(path: &Path) {
    if let Ok(dir) = std::env::var("SOFTKIN_KEEP_FIGURES") {
        let _ = std::fs::copy(path, Path::new(&dir).join(path.file_name().unwrap()));
    }
}

fn check_svg(path: &Path, labels: &[&str], min_paths: usize) {
    let svg = std::fs::read_to_string(path).unwrap();
    assert!(
        svg.starts_with("<svg") || svg.contains("<svg"),
        "not an SVG"
    );
    assert!(svg.trim_end().ends_with("</svg>"), "SVG not closed");
    for l in labels {
        assert!(svg.contains(l), "SVG lacks label {l:?}");
    }
    let lines = svg.matches("<polyline").count()
        + svg.matches("<path").count()
        + svg.matches("<line").count();
    assert!(
        lines >= min_paths,
        "SVG has {lines} line elements, expected ≥ {min_paths}"
    );
}

/// Width, height and the share of pixels that are not white, from a PNG file.
fn png_stats(path: &Path) -> (u32, u32, f64) {
    keep(path);
    let img = image::open(path).unwrap().to_rgb8();
    let (w, h) = img.dimensions();
    let ink = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    (w, h, ink as f64 / (w * h) as f64)
}

#[test]
fn shape_plot_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let plot = shape_fixture();
    let svg = dir.path().join("shape.svg");
    render_shape(&plot, &svg, (1400, 1100)).unwrap();
    // 3 paths + 3 models in 4 views, plus arrows.
    check_svg(
        &svg,
        &[
            "x [mm]",
            "z [mm]",
            "y [mm]",
            "isometric",
            "pcc (mean dev. 1.000 mm)",
            "hermite (mean dev. 0.333 mm)",
            "distance of the backbone from each model",
            "arc length along the backbone [mm]",
        ],
        24,
    );
    assert!(!std::fs::read_to_string(&svg)
        .unwrap()
        .contains("here, dashed"));
    // A model whose curve is another's (EPCC with no straight ends is PCC) is drawn dashed and
    // named so in the legend.
    let mut same = shape_fixture();
    same.models[1].points = same.models[0].points.clone();
    render_shape(&same, &svg, (1400, 1100)).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.contains("epcc (= pcc here, dashed; mean dev. 0.500 mm)"),
        "legend"
    );
    let png = dir.path().join("shape.png");
    render_shape(&plot, &png, (1400, 1100)).unwrap();
    let (w, h, ink) = png_stats(&png);
    assert_eq!((w, h), (1400, 1100));
    assert!(ink > 0.01 && ink < 0.6, "PNG ink fraction {ink}");
}

#[test]
fn errors_plot_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("errors.svg");
    render_errors(&errors_fixture(), &svg, (1200, 900)).unwrap();
    check_svg(
        &svg,
        &[
            "mean deviation [mm]",
            "tip tangent error",
            "hermite",
            // The spline's tip tangent errors (all 1e-14°) are a note, not a box at the floor.
            "all ≤ 1e-14",
        ],
        12,
    );
    assert!(!std::fs::read_to_string(&svg)
        .unwrap()
        .contains("drawn at it"));
    // Exact zeros among a model's values are said to be zeros, not read off the floor.
    let mut zeros = errors_fixture();
    zeros[1].normal[0] = 0.0;
    zeros[1].normal[1] = 0.0;
    render_errors(&zeros, &svg, (1200, 900)).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("2 × exactly 0 (at the floor)"), "zero note");
    // Whole decades on the mean-deviation axis (1.3e-5 to 4.9e-4 mm here): 1e-5 … 1e-3.
    assert!(
        text.contains("\n1e-5\n") && text.contains("\n1e-3\n"),
        "decade labels"
    );
    let png = dir.path().join("errors.png");
    render_errors(&errors_fixture(), &png, (1000, 800)).unwrap();
    let (w, h, ink) = png_stats(&png);
    assert_eq!((w, h), (1000, 800));
    assert!(ink > 0.01, "PNG ink fraction {ink}");
}

#[test]
fn training_plot_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("t.svg");
    render_training(&training_fixture(), &svg, (900, 600)).unwrap();
    check_svg(
        &svg,
        &["epoch", "training", "validation", "kept weights: epoch 42"],
        2,
    );
    keep(&svg);
    // Losses from 0.02 to 1.2: the axis spans whole decades, 0.01 to 10, both ends labelled.
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.contains("\n0.01\n") && text.contains("\n10\n"),
        "decade labels"
    );
    let png = dir.path().join("t.png");
    render_training(&training_fixture(), &png, (800, 500)).unwrap();
    let (w, h, ink) = png_stats(&png);
    assert_eq!((w, h), (800, 500));
    assert!(ink > 0.005, "PNG ink fraction {ink}");
}

/// A circle of 12 targets of radius 1 mm, model tips on them, true tips 20 µm off.
fn ik_fixture() -> IkTrajectory {
    let targets: Vec<[f64; 3]> = (0..=12)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 12.0;
            [1e-3 * a.cos(), -0.0159 + 1e-3 * a.sin(), 0.0997]
        })
        .collect();
    IkTrajectory {
        title: "ik fixture".into(),
        model_tips: targets.clone(),
        true_tips: targets
            .iter()
            .map(|p| Some([p[0] + 2e-5, p[1], p[2]]))
            .collect(),
        actuation: (0..=12)
            .map(|i| vec![1e4 + 500.0 * i as f64, 1.2e4, 8e3])
            .collect(),
        names: vec!["p0".into(), "p1".into(), "p2".into()],
        pressures: true,
        targets,
    }
}

#[test]
fn ik_plot_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("ik.svg");
    render_ik(&ik_fixture(), &svg, (1400, 650)).unwrap();
    check_svg(
        &svg,
        &[
            "ik fixture",
            "x [mm]",
            "pressure found [mbar]",
            "true tip error [µm]",
            "p2",
            "re-simulated (true) tip",
        ],
        4,
    );
    // The error panel's scale comes from the data: 20 µm errors, axis to 23 µm.
    keep(&svg);
    assert!(std::fs::read_to_string(&svg).unwrap().contains("\n20.0\n"));
    let png = dir.path().join("ik.png");
    render_ik(&ik_fixture(), &png, (1400, 650)).unwrap();
    let (w, h, ink) = png_stats(&png);
    assert_eq!((w, h), (1400, 650));
    assert!(ink > 0.01 && ink < 0.6, "PNG ink fraction {ink}");
    let mut short = ik_fixture();
    short.true_tips.pop();
    let e = render_ik(&short, &dir.path().join("s.svg"), (800, 600)).unwrap_err();
    assert!(e.to_string().contains("differ in length"), "{e}");
}

#[test]
fn bad_requests_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let e =
        render_training(&training_fixture(), &dir.path().join("t.jpg"), (100, 100)).unwrap_err();
    assert!(e.to_string().contains(".svg or .png"), "{e}");
    let e = render_errors(&[], &dir.path().join("e.svg"), (100, 100)).unwrap_err();
    assert!(e.to_string().contains("nothing to draw"), "{e}");
    let e = render_shape(
        &shape_fixture(),
        &dir.path().join("no/such/dir/s.png"),
        (800, 600),
    )
    .unwrap_err();
    assert!(e.to_string().contains("cannot draw"), "{e}");
}

#[test]
fn a_figure_that_fails_while_drawing_leaves_the_old_file_untouched() {
    // The history has epochs but no drawable loss: the failure comes after the backend is
    // made, which must not truncate the file to a blank figure.
    let dir = tempfile::tempdir().unwrap();
    let bad = softkin_plot::LossHistory {
        title: "bad".into(),
        epochs: vec![1.0, 2.0],
        train: vec![f64::NAN, -1.0],
        validation: vec![],
        kept_epoch: None,
        y_label: String::new(),
    };
    for name in ["fig.svg", "fig.png"] {
        let path = dir.path().join(name);
        std::fs::write(&path, b"the old figure").unwrap();
        let e = softkin_plot::render_training(&bad, &path, (400, 300)).unwrap_err();
        assert!(e.to_string().contains("no positive finite loss"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), b"the old figure");
    }
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "no temporary file is left: {names:?}");
    // A folder that does not exist is named plainly.
    let e = softkin_plot::render_training(&bad, &dir.path().join("no/such/fig.svg"), (400, 300))
        .unwrap_err();
    assert!(e.to_string().contains("does not exist"), "{e}");
}

#[test]
fn the_deviation_panel_is_the_fits_mean_deviation_along_the_body() {
    // A backbone of varying curvature, fitted with every model: the mean of the drawn
    // distances is each fit's mean deviation, and the spline's distances are the smallest.
    let (pts, tans) = integrate_profile(0.1, 25, |s| (8.0 * (1.0 - 5.0 * s), 2.5 - 8.0 * s));
    let sample = softkin::Sample {
        id: "case-1".into(),
        pressure: vec![],
        inputs: vec![],
        gravity: Vector3::zeros(),
        paths: surface_paths_along(&pts, &tans, 0.0175, 3)
            .into_iter()
            .map(|p| p.into_iter().map(Some).collect())
            .collect(),
        backbone: None,
        tip_frame: None,
        segments: Vec::new(),
    };
    let fits: Vec<(String, softkin::SampleFit)> = softkin::Model::ALL
        .iter()
        .map(|&m| {
            let f = softkin::fit_sample(&sample, m, &softkin::FitOptions::default()).unwrap();
            (m.to_string(), f)
        })
        .collect();
    let plot = ShapePlot::from_fits("t".into(), &sample, &fits).unwrap();
    for m in &plot.models {
        assert_eq!(m.deviation.len(), pts.len());
        let mean = m.deviation.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64;
        assert!(
            (mean - m.mean_deviation).abs() <= 1e-6 * m.mean_deviation.max(1e-9),
            "{}: panel mean {mean:e} m, fit {:e} m",
            m.name,
            m.mean_deviation
        );
        // Arc length runs from 0 to the backbone's length (0.1 m).
        let s_end = m.deviation.last().unwrap().0;
        assert!((s_end - 0.1).abs() < 1e-3, "{s_end}");
    }
}

/// A robot of three arcs (a spline is near an arc but not on it, so its chained curve strays a
/// little): the figure's chained deviations average to the fit's chained mean deviation, and
/// its end triad lies where the chained judgement says.
#[test]
fn a_robot_is_drawn_chained_as_it_is_judged() {
    use softkin::{
        fit_robot_sample, surface_paths, CcArc, Chain, Configuration, FitOptions, Model, Mounting,
        Sample, Segment,
    };
    let arcs = [(9.0, 0.3), (14.0, -1.0), (6.0, 2.0)].map(|(kappa, phi)| CcArc {
        kappa,
        phi,
        length: 0.1,
    });
    let m = Mounting {
        twist: 1.0,
        offset: 0.01,
    }
    .frame();
    let chain = Chain::new(
        arcs.iter().map(|a| Configuration::Pcc(*a)).collect(),
        vec![m; 2],
    )
    .unwrap();
    let segments = arcs
        .iter()
        .zip(chain.base_frames())
        .map(|(a, base)| Segment {
            paths: surface_paths(a, 0.0175, 3, 20, 256)
                .into_iter()
                .map(|p| p.into_iter().map(|x| Some(base * x)).collect())
                .collect(),
            ..Default::default()
        })
        .collect();
    let sample = Sample::from_segments("arm", segments);
    let fit = fit_robot_sample(&sample, Model::Hermite, &FitOptions::default()).unwrap();
    let robot_fit = softkin::RobotSampleFit {
        id: "arm".into(),
        segments: fit.segments,
        chain: fit.chain.clone(),
    };
    let plot =
        ShapePlot::from_robot_fits("arm".into(), &sample, &[("h".into(), robot_fit.clone())])
            .unwrap();
    assert_eq!(plot.backbone.len(), 60);
    assert_eq!(plot.paths.len(), 3);
    assert_eq!(
        plot.paths[0].len(),
        62,
        "three segments' points with two breaks"
    );
    let model = &plot.models[0];
    assert_eq!(model.name, "hermite (chained)");
    let mean = model.deviation.iter().map(|d| d.1).sum::<f64>() / model.deviation.len() as f64;
    assert!(
        (mean - fit.chain.mean_deviation).abs() < 1e-9 * fit.chain.mean_deviation,
        "{mean:e} vs {:e}",
        fit.chain.mean_deviation
    );
    let gap = (model.tip.origin - plot.reference.origin).norm();
    assert!((gap - fit.chain.tip_position_error).abs() < 1e-12);
    assert!(gap > 0.0);
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("robot.svg");
    render_shape(&plot, &svg, (1200, 900)).unwrap();
    check_svg(&svg, &["hermite (chained)"], 10);
    // A fit of another robot is refused by name.
    let mut other = robot_fit;
    other.segments.pop();
    let e = ShapePlot::from_robot_fits("arm".into(), &sample, &[("h".into(), other)]).unwrap_err();
    assert!(
        e.to_string()
            .contains("the fit has 2 segments, the sample 3"),
        "{e}"
    );
}
