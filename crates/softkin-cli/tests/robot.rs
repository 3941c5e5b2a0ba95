//! Robots end to end: `simulate --robot` → `fit` (per segment and chained) → `fk`, and their
//! bad input.

use serde_json::Value;
use std::path::{Path, PathBuf};

mod common;
use common::{softkin, text};

fn arm() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../designs/robots/three-segment-arm.toml")
}

fn read(dir: &Path, name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(name)).unwrap()).unwrap()
}

fn point(v: &Value) -> [f64; 3] {
    [0, 1, 2].map(|i| v[i].as_f64().unwrap())
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn a_simulated_robot_is_fitted_chained_and_rebuilt_by_fk() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let arm = arm();
    let arm = arm.to_str().unwrap();
    let o = softkin(
        &[
            "simulate",
            "--robot",
            arm,
            "--cases",
            "3",
            "--gravity",
            "0,0,9.81",
            "--points",
            "30",
            "-o",
            "arm.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let data = read(d, "arm.json");
    let s0 = &data["samples"][0];
    assert_eq!(s0["pressure"].as_array().unwrap().len(), 9);
    let segs = s0["segments"].as_array().unwrap();
    assert_eq!(segs.len(), 3);
    assert_eq!(segs[2]["paths"].as_array().unwrap().len(), 3);
    assert_eq!(segs[2]["paths"][0].as_array().unwrap().len(), 30);
    assert_eq!(data["source"]["segments"][1]["mounting"]["offset"], 0.01);
    // Segment 1 starts where segment 0 ends, one connector (10 mm) further.
    let end0 = point(&segs[0]["backbone"][29]);
    let start1 = point(&segs[1]["backbone"][0]);
    assert!((dist(end0, start1) - 0.01).abs() < 1e-12);

    let o = softkin(
        &["fit", "arm.json", "--model", "all", "-o", "arm.fits.json"],
        d,
    );
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("segment 2: mean deviation [mm]"), "{out}");
    assert!(out.contains("chained: end position error [mm]"), "{out}");
    let fits = |m: &str| read(d, &format!("arm.fits.{m}.json"));
    let (pcc, hermite) = (fits("pcc"), fits("hermite"));
    let chain_error = |f: &Value| {
        f["samples"][0]["chain"]["tip_position_error"]
            .as_f64()
            .unwrap()
    };
    // The paper's propagation: PCC's chained end strays further than the spline's.
    assert!(chain_error(&pcc) > 10.0 * chain_error(&hermite));
    assert!(chain_error(&hermite) < 1e-5, "{}", chain_error(&hermite));
    let seg1 = &hermite["samples"][0]["segments"][1];
    assert_eq!(seg1["base_frame"].as_array().unwrap().len(), 16);
    assert_eq!(seg1["mounting"].as_array().unwrap().len(), 16);
    assert!(seg1["params"]["m0"].is_number());

    // fk rebuilds the chain from a fits file alone: its end is the chained judgement's.
    let id = s0["id"].as_str().unwrap();
    let data_end = point(&segs[2]["backbone"][29]);
    for (model, measured) in [("hermite", false), ("pcc", false), ("pcc", true)] {
        let file = format!("arm.fits.{model}.json");
        let mut args = vec!["fk", "--fits", &file, "--sample", id, "--points", "5"];
        if measured {
            args.push("--measured-bases");
        }
        let o = softkin(&args, d);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{err}");
        let fk: Value = serde_json::from_str(&out).unwrap();
        assert_eq!(fk["format"], "softkin-fk");
        let rec = &fk["samples"][0];
        assert_eq!(rec["segments"].as_array().unwrap().len(), 3);
        assert_eq!(rec["segments"][1]["frames"].as_array().unwrap().len(), 5);
        let end = &rec["end_frame"];
        let end = [12, 13, 14].map(|i| end[i].as_f64().unwrap());
        let last = &rec["segments"][2]["backbone"][4];
        assert!(dist(end, point(last)) < 1e-12);
        let f = fits(model);
        let want = if measured {
            // On measured bases PCC ends on the data's tip (every arc passes through it).
            0.0
        } else {
            chain_error(&f)
        };
        let got = dist(end, data_end);
        assert!(
            (got - want).abs() < 1e-9,
            "{model} {measured}: {got:e} vs {want:e}"
        );
    }
    // The figure of a robot sample: every model chained.
    let o = softkin(
        &[
            "plot",
            "shape",
            "--dataset",
            "arm.json",
            "--fits",
            "arm.fits.pcc.json",
            "arm.fits.hermite.json",
            "-o",
            "arm.svg",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let svg = std::fs::read_to_string(d.join("arm.svg")).unwrap();
    assert!(svg.contains("hermite (chained)") && svg.contains("pcc (chained)"));
    // The CSV pair carries robots too (a segment column): the same fits from it.
    std::fs::create_dir(d.join("csv")).unwrap();
    let o = softkin(&["convert", "arm.json", "csv"], d);
    assert!(o.status.success(), "{:?}", text(&o));
    let points = std::fs::read_to_string(d.join("csv/points.csv")).unwrap();
    assert!(points.starts_with("id,segment,path,point,x,y,z\n"));
    let o = softkin(
        &["fit", "csv", "--model", "hermite", "-o", "csv.fits.json"],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let from_csv = read(d, "csv.fits.json");
    assert_eq!(
        from_csv["samples"][2]["chain"],
        hermite["samples"][2]["chain"]
    );
    // And the NPZ form.
    let o = softkin(&["convert", "arm.json", "arm.npz"], d);
    assert!(o.status.success(), "{:?}", text(&o));
    let o = softkin(
        &[
            "fit",
            "arm.npz",
            "--model",
            "hermite",
            "-o",
            "npz.fits.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let from_npz = read(d, "npz.fits.json");
    assert_eq!(
        from_npz["samples"][1]["chain"],
        hermite["samples"][1]["chain"]
    );
    // A mix: one fits file per segment.
    let o = softkin(
        &[
            "fk",
            "--fits",
            "arm.fits.pcc.json",
            "arm.fits.epcc.json",
            "arm.fits.hermite.json",
            "-o",
            "mix.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let mix = read(d, "mix.json");
    assert_eq!(mix["samples"].as_array().unwrap().len(), 3);
    assert_eq!(mix["samples"][0]["segments"][1]["model"], "epcc");
}

#[test]
fn bad_robot_input_exits_2_naming_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let arm = arm();
    let arm = arm.to_str().unwrap();
    let expect_2 = |args: &[&str], needle: &str| {
        let o = softkin(args, d);
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {out}\n{err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    };
    expect_2(
        &["simulate", "--robot", arm, "--pressure", "1,2", "-o", "x.json"],
        "--pressure gives 2 value(s) but the robot \"three-segment arm\" has 9 chamber(s) (3 + 3 + 3)",
    );
    expect_2(
        &["simulate", "--robot", arm, "--design", arm, "-o", "x.json"],
        "cannot be used with",
    );
    expect_2(
        &["simulate", "--robot", "no-robot.toml", "-o", "x.json"],
        "cannot read robot no-robot.toml",
    );
    assert!(!d.join("x.json").exists());
    // A robot sample with its middle segment moved sideways and a good one: the bad one is
    // named, the good one fitted and written.
    let o = softkin(
        &[
            "simulate", "--robot", arm, "--cases", "2", "--points", "20", "-o", "arm.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    // `--robot` alone is the built-in arm: the repository's file, the same samples.
    let o = softkin(
        &[
            "simulate", "--robot", "--cases", "2", "--points", "20", "-o", "b.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(read(d, "b.json")["samples"], read(d, "arm.json")["samples"]);
    let mut data = read(d, "arm.json");
    for path in data["samples"][1]["segments"][1]["paths"]
        .as_array_mut()
        .unwrap()
    {
        for p in path.as_array_mut().unwrap() {
            p[0] = (p[0].as_f64().unwrap() + 0.005).into();
        }
    }
    data["samples"][1]["segments"][1]
        .as_object_mut()
        .unwrap()
        .remove("backbone");
    std::fs::write(d.join("bad.json"), data.to_string()).unwrap();
    expect_2(
        &["fit", "bad.json", "--model", "pcc", "-o", "bad.fits.json"],
        "sample 1 (\"case-0002\"): segment 1: its base section does not meet segment 0's end",
    );
    let fits = read(d, "bad.fits.json");
    assert_eq!(fits["samples"].as_array().unwrap().len(), 1);
    assert_eq!(fits["rejected"][0]["index"], 1);
    // train learns a robot, but not from two samples; one-actuator commands say they take one
    // actuator's samples.
    expect_2(
        &[
            "train",
            "--dataset",
            "arm.json",
            "--representation",
            "pcc",
            "--output",
            "m",
        ],
        "2 usable training sample(s); a model needs at least 10",
    );
    assert!(!d.join("m").exists());
    expect_2(
        &["calibrate", "--fea", "arm.json", "-o", "c.toml"],
        "arm.json holds robot samples",
    );
    expect_2(
        &["plot", "errors", "--fits", "bad.fits.json", "-o", "e.svg"],
        "bad.fits.json holds robot fits (1 sample(s) with segments)",
    );
    // fk on one-actuator fits, a sample that is not there, the wrong number of files.
    let o = softkin(&["simulate", "--points", "10", "-o", "one.json"], d);
    assert!(o.status.success());
    let o = softkin(
        &["fit", "one.json", "--model", "pcc", "-o", "one.fits.json"],
        d,
    );
    assert!(o.status.success());
    expect_2(
        &["fk", "--fits", "one.fits.json"],
        "one.fits.json holds no robot fits (1 one-actuator fit(s))",
    );
    expect_2(
        &["fk", "--fits", "bad.fits.json", "--sample", "case-0002"],
        "bad.fits.json has no robot sample \"case-0002\"",
    );
    expect_2(
        &["fk", "--fits", "bad.fits.json", "bad.fits.json"],
        "2 fits files given for sample \"case-0001\" of 3 segments",
    );
    expect_2(
        &["fk", "--fits", "bad.fits.json", "--points", "1"],
        "--points must be between 2",
    );
    expect_2(
        &["fk", "--fits", "bad.fits.json", "-o", "bad.fits.json"],
        "would overwrite the fits file",
    );
}

#[test]
fn backbone_only_robot_data_is_fitted_with_the_robot_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let arm_file = arm();
    let arm = arm_file.to_str().unwrap();
    let o = softkin(
        &[
            "simulate",
            "--robot",
            arm,
            "--cases",
            "2",
            "--gravity",
            "0,0,9.81",
            "-o",
            "arm.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    // Motion capture of the centre line only: the paths dropped.
    let mut data = read(d, "arm.json");
    for s in data["samples"].as_array_mut().unwrap() {
        for seg in s["segments"].as_array_mut().unwrap() {
            seg.as_object_mut().unwrap().remove("paths");
        }
    }
    std::fs::write(d.join("bb.json"), data.to_string()).unwrap();
    // Without the robot file the second segment's base cannot be measured.
    let o = softkin(&["fit", "bb.json", "--model", "pcc", "-o", "a.json"], d);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("segment 1"), "{err}");
    // With it, the mountings stand in; the chain is judged (no normal measured at the end).
    let fit = |robot: &str, out: &str| {
        softkin(
            &[
                "fit", "bb.json", "--model", "all", "--robot", robot, "-o", out,
            ],
            d,
        )
    };
    let o = fit(arm, "bb.fits.json");
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    let with_paths = softkin(
        &["fit", "arm.json", "--model", "hermite", "-o", "p.fits.json"],
        d,
    );
    assert!(with_paths.status.success());
    let (bb, paths) = (read(d, "bb.fits.hermite.json"), read(d, "p.fits.json"));
    for i in 0..2 {
        let chain = |f: &Value| {
            f["samples"][i]["chain"]["tip_position_error"]
                .as_f64()
                .unwrap()
        };
        // The backbone-only chain is as good as the one measured from the paths (the rod is
        // nearly untwisted: its double-reflection tip frames are its own).
        assert!(chain(&bb) < 1e-4, "{}", chain(&bb));
        let base = |f: &Value, k: usize| -> Vec<f64> {
            f["samples"][i]["segments"][k]["base_frame"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        };
        for k in 1..3 {
            let (a, b) = (base(&bb, k), base(&paths, k));
            let dp = ((a[12] - b[12]).powi(2) + (a[13] - b[13]).powi(2) + (a[14] - b[14]).powi(2))
                .sqrt();
            assert!(dp < 1e-4, "sample {i} segment {k}: bases {dp:e} m apart");
        }
    }
    // A robot file with another segment count rejects every sample, naming it.
    let two = std::fs::read_to_string(&arm_file).unwrap();
    let cut = two.rfind("[[segments]]").unwrap();
    let folder = arm_file.parent().unwrap().to_path_buf();
    let short = d.join("two.toml");
    std::fs::write(
        &short,
        two[..cut].replace("design = \"", &format!("design = \"{}/", folder.display())),
    )
    .unwrap();
    let o = fit(short.to_str().unwrap(), "c.json");
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("3 segments, but the robot description has 2")
            && err.contains("two.toml (2 segments)"),
        "{err}"
    );
}

#[test]
fn a_robot_is_learned_predicted_rebuilt_by_fk_and_evaluated_chained() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let arm = arm();
    let arm = arm.to_str().unwrap();
    for (cases, seed, prefix) in [("60", "1", "train"), ("12", "2", "test")] {
        let o = softkin(
            &[
                "simulate",
                "--robot",
                arm,
                "--cases",
                cases,
                "--seed",
                seed,
                "--gravity",
                "0,0,9.81",
                "--points",
                "12",
                "--id-prefix",
                prefix,
                "-o",
                &format!("{prefix}.json"),
            ],
            d,
        );
        assert!(o.status.success(), "{:?}", text(&o));
    }
    for networks in ["one", "per-segment"] {
        let o = softkin(
            &[
                "train",
                "--dataset",
                "train.json",
                "--representation",
                "hermite",
                "--epochs",
                "40",
                "--networks",
                networks,
                "-o",
                networks,
            ],
            d,
        );
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}\n{err}");
        assert!(
            out.contains("hermite robot model: 3 segments, 9 inputs"),
            "{out}"
        );
        let meta = read(&d.join(networks), "robot.json");
        assert_eq!(meta["format"], "softkin-robot-model");
        assert_eq!(meta["networks"], networks.replace('-', "_"));
        let folders = meta["folders"].as_array().unwrap().len();
        assert_eq!(folders, if networks == "one" { 1 } else { 3 });
        // The mountings measured in the data are the robot file's: 60° about the axis, 10 mm.
        let m = &meta["mountings"][0];
        assert!((m[0].as_f64().unwrap() - 0.5).abs() < 1e-9, "{m}");
        assert!((m[14].as_f64().unwrap() - 0.01).abs() < 1e-9, "{m}");
    }
    let pressure = "100mbar,0,50mbar,0,120mbar,0,80mbar,0,20mbar";
    let o = softkin(
        &[
            "predict",
            "--model",
            "one",
            "--pressure",
            pressure,
            "--points",
            "9",
            "-o",
            "pred.json",
        ],
        d,
    );
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("hermite robot of 3 segments: end at"), "{out}");
    let pred = read(d, "pred.json");
    let segs = pred["segments"].as_array().unwrap();
    assert_eq!(segs.len(), 3);
    assert_eq!(pred["backbone"].as_array().unwrap().len(), 27);
    assert!(segs[0].get("mounting").is_none() && segs[1].get("mounting").is_some());
    // Each segment starts where the one below ends, one 10 mm connector further.
    let end0 = point(&segs[0]["backbone"][8]);
    let start1 = point(&segs[1]["backbone"][0]);
    assert!(
        (dist(end0, start1) - 0.01).abs() < 1e-9,
        "{}",
        dist(end0, start1)
    );
    // fk rebuilds the prediction's robot, on the model's mountings or the robot file's (equal).
    let tip: Vec<f64> = serde_json::from_value(pred["tip_frame"].clone()).unwrap();
    for extra in [&[][..], &["--robot", arm][..]] {
        let mut args = vec![
            "fk",
            "--prediction",
            "pred.json",
            "--points",
            "9",
            "-o",
            "fk.json",
        ];
        args.extend_from_slice(extra);
        let o = softkin(&args, d);
        assert!(o.status.success(), "{:?}", text(&o));
        let fk = read(d, "fk.json");
        let end: Vec<f64> = serde_json::from_value(fk["samples"][0]["end_frame"].clone()).unwrap();
        for (a, b) in end.iter().zip(&tip) {
            assert!((a - b).abs() < 1e-9, "{end:?} vs {tip:?}");
        }
        let seg2 = &fk["samples"][0]["segments"][2]["backbone"];
        assert!(dist(point(&seg2[8]), [tip[12], tip[13], tip[14]]) < 1e-9);
    }
    // Judged chained and per segment on held-out cases.
    let o = softkin(
        &[
            "evaluate",
            "--model",
            "per-segment",
            "--dataset",
            "test.json",
            "-o",
            "ev.json",
        ],
        d,
    );
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("on 12 test samples"), "{out}");
    assert!(out.contains("chained (the robot rebuilt"), "{out}");
    assert!(out.contains("segment 2 (its own shape"), "{out}");
    let ev = read(d, "ev.json");
    assert_eq!(ev["samples"].as_array().unwrap().len(), 12);
    assert_eq!(ev["per_segment"].as_array().unwrap().len(), 3);
    let end_error = ev["chained"]["tip_position_error"]["mean"]
        .as_f64()
        .unwrap();
    // The held-out arm ends lie 2.8 mm from their mean on average (4.8 mm at most): a model
    // that predicted one pose would err that much. The trained one errs 0.27 mm; 1 mm leaves
    // room for another platform's arithmetic and still fails a model that learned nothing.
    assert!(end_error > 0.0 && end_error < 1e-3, "{end_error}");

    // Bad input, each named: a pressure count of another robot, a one-actuator prediction given
    // to fk, a robot file of another robot.
    let o = softkin(&["predict", "--model", "one", "--pressure", "0,0,0"], d);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("9 inputs"), "{err}");
    std::fs::write(
        d.join("single.json"),
        r#"{"format": "softkin-prediction", "version": 1, "params": {}}"#,
    )
    .unwrap();
    let o = softkin(&["fk", "--prediction", "single.json"], d);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("a prediction of one actuator (no `segments`)"),
        "{err}"
    );
    let design = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../designs/bending-actuator.toml");
    std::fs::write(
        d.join("two.toml"),
        format!(
            "[[segments]]\ndesign = {:?}\n[[segments]]\ndesign = {:?}\n",
            design.display().to_string(),
            design.display().to_string()
        ),
    )
    .unwrap();
    let o = softkin(
        &["fk", "--prediction", "pred.json", "--robot", "two.toml"],
        d,
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("has 2 segments but the prediction pred.json has 3"),
        "{err}"
    );
}

#[test]
fn backbone_only_robot_data_is_learned_with_the_robot_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let arm = arm();
    let arm = arm.to_str().unwrap();
    let o = softkin(
        &[
            "simulate",
            "--robot",
            arm,
            "--cases",
            "14",
            "--gravity",
            "0,0,9.81",
            "--points",
            "12",
            "-o",
            "arm.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let mut data = read(d, "arm.json");
    for s in data["samples"].as_array_mut().unwrap() {
        for seg in s["segments"].as_array_mut().unwrap() {
            seg.as_object_mut().unwrap().remove("paths");
        }
    }
    std::fs::write(d.join("bb.json"), data.to_string()).unwrap();
    let train = |extra: &[&str]| {
        let mut args = vec![
            "train",
            "--dataset",
            "bb.json",
            "--representation",
            "pcc",
            "--epochs",
            "10",
            "-o",
            "m",
        ];
        args.extend_from_slice(extra);
        softkin(&args, d)
    };
    // Without the robot file no segment above the first has a base frame: nothing to learn.
    let o = train(&[]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("segment 1"), "{err}");
    let o = train(&["--robot", arm]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("pcc robot model: 3 segments"), "{out}");
    let o = softkin(
        &[
            "evaluate",
            "--model",
            "m",
            "--dataset",
            "bb.json",
            "--robot",
            arm,
        ],
        d,
    );
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("on 14 test samples"), "{out}");
    // --robot on one actuator's data says so.
    let o = softkin(
        &[
            "simulate", "--cases", "12", "--points", "10", "-o", "one.json",
        ],
        d,
    );
    assert!(o.status.success());
    let o = softkin(
        &[
            "train",
            "--dataset",
            "one.json",
            "--representation",
            "pcc",
            "--robot",
            arm,
            "-o",
            "m1",
        ],
        d,
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--robot is for robot datasets"), "{err}");
}

#[test]
fn robot_ik_places_the_end_of_the_chain_and_is_verified_on_the_recorded_robot() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let arm = arm();
    let arm = arm.to_str().unwrap();
    let o = softkin(
        &[
            "simulate",
            "--robot",
            arm,
            "--cases",
            "60",
            "--seed",
            "1",
            "--gravity",
            "0,0,9.81",
            "--points",
            "12",
            "-o",
            "train.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let o = softkin(
        &[
            "train",
            "--dataset",
            "train.json",
            "--representation",
            "hermite",
            "--epochs",
            "60",
            "-o",
            "arm-model",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    // The model's own end at some pressures is a reachable target, frame and all.
    let o = softkin(
        &[
            "predict",
            "--model",
            "arm-model",
            "--pressure",
            "100mbar,0,50mbar,0,120mbar,0,80mbar,0,20mbar",
            "-o",
            "pred.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let tip: Vec<f64> = serde_json::from_value(read(d, "pred.json")["tip_frame"].clone()).unwrap();
    let v = |c: usize| format!("{},{},{}", tip[4 * c], tip[4 * c + 1], tip[4 * c + 2]);
    let (target, tangent, normal) = (v(3), v(2), v(0));
    let o = softkin(
        &[
            "ik",
            "--model",
            "arm-model",
            "--target",
            &target,
            "--tangent",
            &tangent,
            "--normal",
            &normal,
            "--verify",
            "-o",
            "ik.json",
        ],
        d,
    );
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("1 of 1 target(s) reached"), "{out}");
    let ik = read(d, "ik.json");
    assert_eq!(ik["segments"], 3);
    assert_eq!(ik["verify"]["robot"], "recorded");
    let r = &ik["results"][0];
    assert_eq!(r["reached"], true, "{r}");
    assert!(r["normal_error_deg"].as_f64().unwrap() < 0.01, "{r}");
    let per_segment = r["segment_pressure"].as_array().unwrap();
    assert_eq!(per_segment.len(), 3);
    assert!(per_segment.iter().all(|s| s.as_array().unwrap().len() == 3));
    // The re-simulated end: its frame, and its distance from the target (the model's error,
    // a small network trained briefly: below 5 mm on an arm of 0.33 m).
    let frame = r["verified"]["frame"].as_array().unwrap();
    assert_eq!(frame.len(), 16);
    let true_error = r["verified"]["position_error"].as_f64().unwrap();
    assert!(true_error > 0.0 && true_error < 5e-3, "{true_error}");
    // The same robot file given by name is accepted; another robot is refused by its hashes.
    let o = softkin(
        &[
            "ik",
            "--model",
            "arm-model",
            "--target",
            &target,
            "--verify",
            "--robot",
            arm,
            "-o",
            "ik2.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let design = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../designs/soft-plain.toml");
    let other = std::fs::read_to_string(arm)
        .unwrap()
        .replace("../thick-walls.toml", &design.display().to_string());
    std::fs::write(d.join("other.toml"), other).unwrap();
    let o = softkin(
        &[
            "ik",
            "--model",
            "arm-model",
            "--target",
            &target,
            "--verify",
            "--robot",
            "other.toml",
        ],
        d,
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("not the robot the model"), "{err}");
    assert!(err.contains("hashes to"), "{err}");
    // A trajectory from a file, with the CSV results: every target reached, warm-started.
    let csv = format!("id,x,y,z\na,{target}\nb,{}\n", {
        let p: Vec<f64> = target.split(',').map(|x| x.parse().unwrap()).collect();
        format!("{},{},{}", p[0] + 5e-4, p[1], p[2])
    });
    std::fs::write(d.join("path.csv"), csv).unwrap();
    let o = softkin(
        &[
            "ik",
            "--model",
            "arm-model",
            "--targets",
            "path.csv",
            "-o",
            "path-out.csv",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let table = std::fs::read_to_string(d.join("path-out.csv")).unwrap();
    let header: Vec<&str> = table.lines().next().unwrap().split(',').collect();
    assert!(
        header.contains(&"p8") && header.contains(&"normal_z"),
        "{header:?}"
    );
    assert_eq!(table.lines().count(), 3);
    // Out of reach: the closest pose, exit status 3. Not a number, a --design: refused.
    let o = softkin(&["ik", "--model", "arm-model", "--target", "0,0,1"], d);
    assert_eq!(o.status.code(), Some(3), "{:?}", text(&o));
    let o = softkin(&["ik", "--model", "arm-model", "--target", "nan,0,0.3"], d);
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    let o = softkin(
        &[
            "ik",
            "--model",
            "arm-model",
            "--target",
            &target,
            "--verify",
            "--design",
            design.to_str().unwrap(),
        ],
        d,
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("is a robot model"), "{err}");
}

/// The issue's measure of robot IK: 20 targets drawn by re-simulating random pressures on the
/// hanging built-in arm, solved by a spline robot model and re-simulated.
#[test]
#[ignore = "slow tier: trains a robot model on 400 simulated arms (cargo test -- --ignored)"]
fn robot_ik_reaches_re_simulated_targets_within_a_millimetre() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (cases, seed, name) in [("400", "1", "train.json"), ("20", "9", "test.json")] {
        let o = softkin(
            &[
                "simulate",
                "--robot",
                "--cases",
                cases,
                "--seed",
                seed,
                "--gravity",
                "0,0,9.81",
                "-o",
                name,
            ],
            d,
        );
        assert!(o.status.success(), "{:?}", text(&o));
    }
    let o = softkin(
        &[
            "train",
            "--dataset",
            "train.json",
            "--representation",
            "hermite",
            "--epochs",
            "300",
            "-o",
            "arm-model",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let test = read(d, "test.json");
    let mut csv = String::from("id,x,y,z\n");
    for s in test["samples"].as_array().unwrap() {
        let end = point(
            s["segments"][2]["backbone"]
                .as_array()
                .unwrap()
                .last()
                .unwrap(),
        );
        csv += &format!(
            "{},{},{},{}\n",
            s["id"].as_str().unwrap(),
            end[0],
            end[1],
            end[2]
        );
    }
    std::fs::write(d.join("targets.csv"), csv).unwrap();
    let o = softkin(
        &[
            "ik",
            "--model",
            "arm-model",
            "--targets",
            "targets.csv",
            "--verify",
            "-o",
            "ik.json",
        ],
        d,
    );
    let report = read(d, "ik.json");
    assert!(
        o.status.success() || o.status.code() == Some(3),
        "{:?}",
        text(&o)
    );
    let reached = report["summary"]["reached"].as_u64().unwrap();
    assert!(reached >= 19, "{reached} of 20 reached");
    let mut errors: Vec<f64> = report["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["verified"]["position_error"].as_f64().unwrap())
        .collect();
    errors.sort_by(f64::total_cmp);
    // Measured 0.08–0.10 mm (median) on the project's VM; the target is 1 mm.
    assert!(
        errors[10] <= 1e-3,
        "median re-simulated end error {:e} m",
        errors[10]
    );
}
