//! `softkin view`: the page's figure, its bad input, and the demo's page in a real browser
//! (headless Chromium, no network).

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{softkin, text};

/// The models' colours in the figures (softkin-plot's series colours 0, 1, 2: pcc, epcc,
/// hermite in model order).
const MODEL_COLOURS: [[u8; 3]; 3] = [[214, 39, 40], [255, 127, 14], [31, 119, 180]];

/// The plotly figure (data, layout, frames) a view page draws.
fn figure(html: &str) -> Value {
    let start = html
        .find("const figure = ")
        .expect("the page holds its figure")
        + 15;
    let end = start + html[start..].find(";\n").expect("the figure ends");
    serde_json::from_str(&html[start..end]).expect("the figure is JSON")
}

/// The trace of `figure` named `name`.
fn trace<'a>(figure: &'a Value, name: &str) -> &'a Value {
    let data = figure["data"].as_array().unwrap();
    data.iter().find(|t| t["name"] == name).unwrap_or_else(|| {
        let names: Vec<&Value> = data.iter().map(|t| &t["name"]).collect();
        panic!("no trace {name:?} among {names:?}")
    })
}

/// Runs softkin in `d`, asserting success; its stdout.
fn ok(args: &[&str], d: &Path) -> String {
    let o = softkin(args, d);
    let (out, err) = text(&o);
    assert!(o.status.success(), "softkin {args:?}:\n{out}\n{err}");
    out
}

/// Runs softkin in `d`, asserting exit status 2; its stderr.
fn refused(args: &[&str], d: &Path) -> String {
    let o = softkin(args, d);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "softkin {args:?}:\n{out}\n{err}");
    err
}

/// A sweep of `cases` and its fits by all three models, in `d`.
fn sweep(d: &Path, cases: &str) {
    ok(
        &[
            "simulate",
            "--cases",
            cases,
            "--points",
            "20",
            "--gravity",
            "0,-9.81,0",
            "-o",
            "s.json",
        ],
        d,
    );
    ok(
        &["fit", "s.json", "--representation", "all", "-o", "f.json"],
        d,
    );
}

#[test]
fn a_view_holds_every_sample_with_each_model_in_its_colour_on_equal_scales() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    sweep(d, "6");
    let out = ok(
        &[
            "view",
            "--dataset",
            "s.json",
            "--fits",
            "f.pcc.json",
            "f.epcc.json",
            "f.hermite.json",
            "--sample",
            "case-0004",
            "-o",
            "v.html",
        ],
        d,
    );
    assert!(out.contains("wrote v.html (6 of 6 samples"), "{out}");
    let html = std::fs::read_to_string(d.join("v.html")).unwrap();
    // Self-contained: plotly.js inside, no script loaded from elsewhere.
    assert!(html.contains("plotly.js v3"), "plotly.js is not embedded");
    assert!(!html.contains("<script src"), "the page loads a script");
    let fig = figure(&html);
    let frames = fig["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 6);
    let slider = &fig["layout"]["sliders"][0];
    assert_eq!(slider["steps"].as_array().unwrap().len(), 6);
    // It opens on --sample: its traces are the figure's, its step the slider's.
    assert_eq!(slider["active"], 3);
    assert_eq!(frames[3]["name"], "case-0004");
    for (name, [r, g, b]) in ["pcc", "epcc", "hermite"].into_iter().zip(MODEL_COLOURS) {
        let t = trace(&fig, name);
        assert_eq!(t["type"], "scatter3d");
        assert_eq!(t["line"]["color"], format!("rgb({r}, {g}, {b})"), "{name}");
        let tip = trace(&fig, &format!("{name} tip frame"));
        assert_eq!(tip["line"]["color"], t["line"]["color"]);
    }
    // The backbone in mm: its base at the origin, its tip at the fits' tip.
    let fits: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("f.pcc.json")).unwrap()).unwrap();
    let tip_frame = &fits["samples"][3]["tip_frame"];
    let backbone = trace(&fig, "backbone");
    let last = |axis: &str| {
        backbone[axis]
            .as_array()
            .unwrap()
            .last()
            .unwrap()
            .as_f64()
            .unwrap()
    };
    for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
        let want = tip_frame[12 + k].as_f64().unwrap() * 1e3;
        assert!(
            (last(axis) - want).abs() < 1e-3,
            "{axis}: {} vs {want} mm",
            last(axis)
        );
        assert_eq!(backbone[axis][0].as_f64().unwrap(), 0.0);
    }
    // The reference frame lettered t, n, b.
    let reference = trace(&fig, "reference tip frame (t, n, b)");
    let letters: Vec<&str> = reference["text"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|t| t.as_str())
        .filter(|t| !t.is_empty())
        .collect();
    assert_eq!(letters, ["t", "n", "b"]);
    // Equal scales: each axis's share of the aspect ratio is its share of the largest range.
    let scene = &fig["layout"]["scene"];
    assert_eq!(scene["aspectmode"], "manual");
    let span = |a: &str| {
        let r = scene[format!("{a}axis")]["range"]
            .as_array()
            .unwrap()
            .clone();
        r[1].as_f64().unwrap() - r[0].as_f64().unwrap()
    };
    let largest = span("x").max(span("y")).max(span("z"));
    for a in ["x", "y", "z"] {
        let ratio = scene["aspectratio"][a].as_f64().unwrap();
        assert!((ratio - span(a) / largest).abs() < 1e-9, "{a}: {ratio}");
    }
    // Every frame's points lie inside the fixed ranges.
    for f in frames {
        for t in f["data"].as_array().unwrap() {
            for a in ["x", "y", "z"] {
                let r = scene[format!("{a}axis")]["range"].as_array().unwrap();
                let (lo, hi) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
                for v in t[a].as_array().unwrap().iter().filter_map(Value::as_f64) {
                    assert!(lo <= v && v <= hi, "{a} = {v} outside {lo}..{hi}");
                }
            }
        }
    }
}

#[test]
fn bad_input_is_refused_by_name_and_an_existing_page_is_kept() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    sweep(d, "3");
    std::fs::write(d.join("v.html"), "an earlier page").unwrap();
    let kept = || std::fs::read_to_string(d.join("v.html")).unwrap();
    // An unknown sample: the valid ids.
    let err = refused(
        &[
            "view",
            "--dataset",
            "s.json",
            "--sample",
            "nope",
            "-o",
            "v.html",
        ],
        d,
    );
    assert!(
        err.contains("no sample \"nope\"") && err.contains("case-0001, case-0002, case-0003"),
        "{err}"
    );
    assert_eq!(kept(), "an earlier page");
    // Fits of another dataset: the file named.
    ok(
        &[
            "simulate",
            "--cases",
            "2",
            "--id-prefix",
            "other",
            "-o",
            "o.json",
        ],
        d,
    );
    ok(
        &[
            "fit",
            "o.json",
            "--representation",
            "pcc",
            "-o",
            "o.pcc.json",
        ],
        d,
    );
    let err = refused(
        &[
            "view",
            "--dataset",
            "s.json",
            "--fits",
            "o.pcc.json",
            "-o",
            "v.html",
        ],
        d,
    );
    assert!(
        err.contains("o.pcc.json has no fit of sample \"case-0001\""),
        "{err}"
    );
    assert_eq!(kept(), "an earlier page");
    // Not a fits file; not an HTML name; an output that is an input.
    let err = refused(
        &[
            "view",
            "--dataset",
            "s.json",
            "--fits",
            "s.json",
            "-o",
            "v.html",
        ],
        d,
    );
    assert!(err.contains("s.json is not a softkin-fits file"), "{err}");
    let err = refused(&["view", "--dataset", "s.json", "-o", "v.json"], d);
    assert!(err.contains("must end in .html"), "{err}");
    let err = refused(
        &[
            "view",
            "--dataset",
            "s.json",
            "--ik",
            "v.html",
            "-o",
            "v.html",
        ],
        d,
    );
    assert!(
        err.contains("would overwrite the IK results v.html"),
        "{err}"
    );
    let err = refused(
        &[
            "view",
            "--dataset",
            "s.json",
            "--fk",
            "f.pcc.json",
            "-o",
            "v.html",
        ],
        d,
    );
    assert!(err.contains("f.pcc.json is not a softkin-fk file"), "{err}");
    assert_eq!(kept(), "an earlier page");
    // Without fits: the data alone.
    ok(&["view", "--dataset", "s.json", "-o", "v.html"], d);
    let fig = figure(&kept());
    trace(&fig, "backbone");
    assert_eq!(fig["frames"].as_array().unwrap().len(), 3);
}

#[test]
fn a_robot_is_drawn_segment_by_segment_with_its_forward_kinematics() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate",
            "--robot",
            "--cases",
            "2",
            "--points",
            "15",
            "--gravity",
            "0,0,9.81",
            "-o",
            "arm.json",
        ],
        d,
    );
    ok(
        &["fit", "arm.json", "--representation", "all", "-o", "f.json"],
        d,
    );
    ok(&["fk", "--fits", "f.hermite.json", "-o", "fk.json"], d);
    ok(
        &[
            "view",
            "--dataset",
            "arm.json",
            "--fits",
            "f.pcc.json",
            "f.hermite.json",
            "--fk",
            "fk.json",
            "-o",
            "arm.html",
        ],
        d,
    );
    let fig = figure(&std::fs::read_to_string(d.join("arm.html")).unwrap());
    assert_eq!(fig["frames"].as_array().unwrap().len(), 2);
    let bases = trace(&fig, "segment bases");
    assert_eq!(bases["x"].as_array().unwrap().len(), 3, "three segments");
    trace(&fig, "pcc (chained)");
    trace(&fig, "hermite (chained)");
    // The forward kinematics: three segments, separated by gaps, ending where the fk file says.
    let fk_trace = trace(&fig, "forward kinematics (chained bases)");
    let xs = fk_trace["x"].as_array().unwrap();
    assert_eq!(
        xs.iter().filter(|v| v.is_null()).count(),
        2,
        "gaps between segments"
    );
    let fk: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("fk.json")).unwrap()).unwrap();
    let end = fk["samples"][0]["end_frame"][12].as_f64().unwrap() * 1e3;
    let last = xs.last().unwrap().as_f64().unwrap();
    assert!((last - end).abs() < 1e-3, "{last} vs {end} mm");
    // A forward-kinematics file of another dataset is refused by name.
    ok(
        &[
            "simulate",
            "--robot",
            "--cases",
            "1",
            "--points",
            "15",
            "--id-prefix",
            "b",
            "-o",
            "b.json",
        ],
        d,
    );
    ok(
        &[
            "fit",
            "b.json",
            "--representation",
            "pcc",
            "-o",
            "b.pcc.json",
        ],
        d,
    );
    ok(&["fk", "--fits", "b.pcc.json", "-o", "bfk.json"], d);
    let err = refused(
        &[
            "view",
            "--dataset",
            "arm.json",
            "--fk",
            "bfk.json",
            "-o",
            "arm.html",
        ],
        d,
    );
    assert!(err.contains("bfk.json holds the robot \"b-0001\""), "{err}");
}

/// Chromium on `PATH` (Debian's `chromium`); with `SOFTKIN_BROWSER_TESTS=1` (CI) its absence
/// fails.
fn chromium() -> Option<PathBuf> {
    let found = std::env::var_os("PATH").and_then(|p| {
        std::env::split_paths(&p)
            .map(|d| d.join("chromium"))
            .find(|c| c.is_file())
    });
    if found.is_none() {
        assert!(
            std::env::var("SOFTKIN_BROWSER_TESTS").as_deref() != Ok("1"),
            "SOFTKIN_BROWSER_TESTS=1 but chromium is not on PATH (apt-get install -y chromium)"
        );
        eprintln!(
            "note: chromium not installed; skipping the browser test (apt-get install -y chromium)"
        );
    }
    found
}

/// Headless `chromium` on `page` with `args`, no network (a dead proxy, every host unresolved),
/// a fresh profile in `profile`, killed after 120 s: its stdout and stderr.
fn headless(chromium: &Path, page: &Path, profile: &Path, args: &[&str]) -> (String, String) {
    let url = format!("file://{}", page.display());
    let o = Command::new("timeout")
        .args(["-s", "KILL", "120"])
        .arg(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            // WebGL in software (SwiftShader): the page is ours.
            "--enable-unsafe-swiftshader",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--proxy-server=127.0.0.1:9",
            "--host-resolver-rules=MAP * ~NOTFOUND",
            "--enable-logging=stderr",
            "--v=0",
            "--window-size=1200,900",
            // Time enough for plotly.js to draw; the page is done long before.
            "--virtual-time-budget=20000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(&url)
        .output()
        .expect("run timeout and chromium");
    assert!(
        o.status.success(),
        "chromium {args:?} failed ({}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The attribute `name` of the element that starts at `at` in `html`.
fn attribute<'a>(html: &'a str, at: usize, name: &str) -> Option<&'a str> {
    let tag = &html[at..at + html[at..].find('>')?];
    let start = tag.find(&format!("{name}=\""))? + name.len() + 2;
    Some(&tag[start..start + tag[start..].find('"')?])
}

#[test]
#[cfg_attr(
    browser_missing,
    ignore = "chromium was not on PATH when this test was built (apt-get install -y chromium; \
              SOFTKIN_BROWSER_TESTS=1 makes its absence a failure)"
)]
fn the_demos_view_opens_offline_in_a_headless_browser_and_shows_the_models() {
    let Some(chromium) = chromium() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(&["demo", "--output", "demo"], d);
    let page = d.join("demo/view.html");
    let html = std::fs::read_to_string(&page).unwrap();
    // The demo's sweep (200 samples, three models) and its IK circle, within 10 MB.
    assert!(html.len() < 10_000_000, "view.html is {} bytes", html.len());
    let fig = figure(&html);
    assert_eq!(fig["frames"].as_array().unwrap().len(), 200);
    assert_eq!(trace(&fig, "IK target")["x"].as_array().unwrap().len(), 25);
    drop(fig);
    // The page draws its plot and logs no script error.
    let (dom, log) = headless(&chromium, &page, &d.join("profile-dom"), &["--dump-dom"]);
    let at = dom
        .find("id=\"softkin-status\"")
        .map(|i| dom[..i].rfind('<').unwrap())
        .unwrap_or_else(|| {
            panic!(
                "no status element in the DOM:\n{}",
                &dom[..dom.len().min(2000)]
            )
        });
    let errors = &dom[at..at + dom[at..].find("</ul>").unwrap_or(0)];
    assert_eq!(
        attribute(&dom, at, "data-errors"),
        Some("0"),
        "script errors: {errors}"
    );
    assert_eq!(
        attribute(&dom, at, "data-ready"),
        Some("yes"),
        "the plot was not drawn"
    );
    let uncaught: Vec<&str> = log.lines().filter(|l| l.contains("Uncaught")).collect();
    assert!(
        uncaught.is_empty(),
        "console errors:\n{}",
        uncaught.join("\n")
    );
    // The screenshot: not blank, and every model's colour drawn.
    let shot = d.join("shot.png");
    let arg = format!("--screenshot={}", shot.display());
    headless(&chromium, &page, &d.join("profile-shot"), &[&arg]);
    let decoder = png::Decoder::new(std::fs::File::open(&shot).expect("a screenshot"));
    let mut reader = decoder.read_info().expect("the screenshot is a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("the screenshot decodes");
    let channels = info.color_type.samples();
    assert!(channels >= 3, "{:?}", info.color_type);
    let pixels: Vec<[u8; 3]> = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    let total = pixels.len();
    let white = pixels.iter().filter(|p| p.iter().all(|&c| c > 245)).count();
    assert!(
        white < total * 99 / 100,
        "the screenshot is blank: {white} of {total} pixels white"
    );
    for (name, colour) in ["pcc", "epcc", "hermite"].iter().zip(MODEL_COLOURS) {
        let near = pixels
            .iter()
            .filter(|p| (0..3).all(|k| p[k].abs_diff(colour[k]) <= 12))
            .count();
        assert!(
            near >= 30,
            "{name}'s colour {colour:?}: {near} pixels in the screenshot"
        );
    }
}
