//! The real `softkin` binary on files in a temporary folder, good input and bad.

use serde_json::{json, Value};
use std::path::Path;
use std::process::Command;

mod common;
use common::{softkin, text};

/// The thick-walled actuator: the FEA tests' small test design, whose 10 mm tetrahedra solve in
/// seconds, where the soft default needs its fine extruded mesh.
const THICK_WALLS: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../designs/thick-walls.toml"
);

/// Three paths around an arc bending toward −x, n points each.
fn arc_paths(n: usize, kappa: f64) -> Value {
    let r = 0.0175;
    let paths: Vec<Value> = [180.0f64, 300.0, 60.0]
        .iter()
        .map(|a| {
            let a = a.to_radians();
            let pts: Vec<Value> = (0..n)
                .map(|i| {
                    let s = 0.1 * i as f64 / (n - 1) as f64;
                    let th = kappa * s;
                    // Backbone bends toward −x: x = −(1 − cos)/κ, z = sin/κ; frame n = (cos th,0,−sin th)·(−1)...
                    let (bx, bz) = (-(1.0 - th.cos()) / kappa, th.sin() / kappa);
                    let nvec = [th.cos(), 0.0, th.sin()]; // RMF normal (starts +x)
                    let (c, sn) = (a.cos(), a.sin());
                    json!([bx + r * c * nvec[0], r * sn, bz + r * c * nvec[2]])
                })
                .collect();
            Value::Array(pts)
        })
        .collect();
    Value::Array(paths)
}

fn dataset(samples: Vec<Value>) -> String {
    json!({ "format": "softkin-dataset", "version": 1, "source": { "kind": "measured" }, "samples": samples })
        .to_string()
}

fn good_sample(id: &str, kappa: f64) -> Value {
    json!({ "id": id, "pressure": [23000.0, 0.0, 0.0], "paths": arc_paths(20, kappa) })
}

/// `softkin fit --model pcc d.json -o f.json`: the dataset may be given positionally and
/// `--output` as `-o`; giving the dataset twice, or not at all, is a usage error (status 2).
#[test]
fn fit_takes_the_dataset_positionally_and_o_for_output() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("d.json"),
        dataset(vec![good_sample("a", 5.0)]),
    )
    .unwrap();
    let o = softkin(
        &["fit", "--model", "pcc", "d.json", "-o", "f.json"],
        dir.path(),
    );
    let (out, err) = text(&o);
    assert!(o.status.success(), "stdout {out}\nstderr {err}");
    let f: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("f.json")).unwrap()).unwrap();
    assert_eq!(f["samples"][0]["id"], "a");
    assert_eq!(f["dataset"]["file"], "d.json");
    let twice = softkin(
        &["fit", "--model", "pcc", "d.json", "--dataset", "d.json"],
        dir.path(),
    );
    assert_eq!(twice.status.code(), Some(2));
    assert!(
        text(&twice).1.contains("cannot be used with"),
        "{}",
        text(&twice).1
    );
    let none = softkin(&["fit", "--model", "pcc"], dir.path());
    assert_eq!(none.status.code(), Some(2));
    assert!(text(&none).1.contains("--dataset"), "{}", text(&none).1);
}

/// One name per concept: `--representation` (its older name `--model` works, unlisted) and the
/// objective as `mean_deviation` / `least_squares` (the older `mean`, `least-squares` work).
#[test]
fn fit_takes_the_older_spellings_of_its_names_unlisted() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("d.json"),
        dataset(vec![good_sample("a", 5.0)]),
    )
    .unwrap();
    let fit = |args: &[&str], out: &str| -> Value {
        let mut all = vec!["fit", "d.json", "-o", out];
        all.extend_from_slice(args);
        let o = softkin(&all, dir.path());
        assert!(o.status.success(), "{args:?}: {}", text(&o).1);
        serde_json::from_str::<Value>(&std::fs::read_to_string(dir.path().join(out)).unwrap())
            .unwrap()["samples"]
            .clone()
    };
    let hermite = ["--representation", "hermite"];
    let mean = fit(
        &[&hermite[..], &["--objective", "mean_deviation"]].concat(),
        "a.json",
    );
    assert_eq!(
        mean,
        fit(&["--model", "hermite", "--objective", "mean"], "b.json")
    );
    assert_eq!(mean, fit(&hermite, "c.json"));
    let squares = fit(
        &[&hermite[..], &["--objective", "least_squares"]].concat(),
        "f.json",
    );
    assert_eq!(
        squares,
        fit(
            &[&hermite[..], &["--objective", "least-squares"]].concat(),
            "e.json"
        )
    );
    let help = text(&softkin(&["fit", "--help"], dir.path())).0;
    assert!(help.contains("--representation"), "{help}");
    assert!(
        help.contains("mean_deviation") && help.contains("least_squares"),
        "{help}"
    );
    assert!(
        !help.contains("--model") && !help.contains("aliases"),
        "{help}"
    );
    let help = text(&softkin(&["train", "--help"], dir.path())).0;
    assert!(
        help.contains("--representation") && !help.contains("--model"),
        "{help}"
    );
}

#[test]
fn fit_all_writes_three_files_and_a_table() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("d.json"),
        dataset(vec![good_sample("a", 5.0), good_sample("b", 8.0)]),
    )
    .unwrap();
    let o = softkin(
        &[
            "fit",
            "--model",
            "all",
            "--input",
            "d.json",
            "--output",
            "fits.json",
        ],
        dir.path(),
    );
    let (out, err) = text(&o);
    assert!(o.status.success(), "stdout {out}\nstderr {err}");
    for m in ["pcc", "epcc", "hermite"] {
        let f: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(format!("fits.{m}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(f["format"], "softkin-fits");
        assert_eq!(f["model"], m);
        assert_eq!(f["samples"].as_array().unwrap().len(), 2);
        assert!(
            out.contains(&format!("{m}: 2 of 2 samples fitted")),
            "{out}"
        );
    }
    // On exact arcs PCC is exact: its mean deviation is 0 to print precision.
    let pcc: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("fits.pcc.json")).unwrap())
            .unwrap();
    let kappa = pcc["samples"][0]["params"]["kappa"].as_f64().unwrap();
    assert!((kappa - 5.0).abs() < 1e-9, "κ {kappa}");
    let phi = pcc["samples"][0]["params"]["phi"].as_f64().unwrap();
    assert!(
        (phi.abs() - std::f64::consts::PI).abs() < 1e-9,
        "bends toward −x: φ {phi}"
    );
    assert!(
        out.contains("mean deviation [mm]") && out.contains("tip binormal error [°]"),
        "{out}"
    );
}

#[test]
fn default_output_name_and_single_model() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("run7.json"),
        dataset(vec![good_sample("a", 5.0)]),
    )
    .unwrap();
    let o = softkin(
        &["fit", "--model", "hermite", "--input", "run7.json"],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(dir.path().join("run7.hermite.fits.json").is_file());
    let o = softkin(
        &[
            "fit",
            "--model",
            "pcc",
            "--input",
            "run7.json",
            "--output",
            "exact.json",
        ],
        dir.path(),
    );
    assert!(o.status.success());
    assert!(dir.path().join("exact.json").is_file());
}

fn expect_exit_2(dir: &Path, args: &[&str], needles: &[&str]) -> String {
    let o = softkin(args, dir);
    let (out, err) = text(&o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "args {args:?}\nstdout {out}\nstderr {err}"
    );
    for n in needles {
        assert!(err.contains(n), "stderr lacks {n:?}:\n{err}");
    }
    err
}

#[test]
fn malformed_json_exits_2_naming_the_line_and_keeps_old_output() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("fits.json"), "precious").unwrap();
    std::fs::write(dir.path().join("bad.json"), "{\n  \"format\": \"softkin-dataset\",\n  \"samples\": [ {\"id\": \"a\", \"paths\": [[[0, 0, NaN]]]} ]\n}").unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "fit",
            "--model",
            "pcc",
            "--input",
            "bad.json",
            "--output",
            "fits.json",
        ],
        &["bad.json", "line 3"],
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("fits.json")).unwrap(),
        "precious"
    );
}

#[test]
fn bad_samples_are_named_and_the_good_ones_still_fitted() {
    let dir = tempfile::tempdir().unwrap();
    let mut unequal = good_sample("unequal", 5.0);
    unequal["paths"][1].as_array_mut().unwrap().pop();
    let mut two = good_sample("two-paths", 5.0);
    two["paths"].as_array_mut().unwrap().pop();
    let mut stringy = good_sample("stringy", 5.0);
    stringy["paths"][2][4][1] = json!("NaN");
    let samples = vec![
        good_sample("ok-1", 4.0),
        unequal,
        two,
        stringy,
        good_sample("ok-2", 6.0),
    ];
    std::fs::write(dir.path().join("d.json"), dataset(samples)).unwrap();
    let err = expect_exit_2(
        dir.path(),
        &["fit", "--model", "hermite", "--input", "d.json", "--output", "f.json"],
        &[
            "sample 1 (\"unequal\"): paths[1] has 19 points but paths[0] has 20",
            "sample 2 (\"two-paths\"): paths: 2 path(s) given; a backbone needs at least 3",
            "sample 3 (\"stringy\"): paths[2][4][1] must be a finite number, found the string \"NaN\"",
            "--allow-rejected",
        ],
    );
    let f: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("f.json")).unwrap()).unwrap();
    let ids: Vec<&str> = f["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["ok-1", "ok-2"], "{err}");
    assert_eq!(f["rejected"].as_array().unwrap().len(), 3);
    let o = softkin(
        &[
            "fit",
            "--model",
            "hermite",
            "--input",
            "d.json",
            "--output",
            "f.json",
            "--allow-rejected",
        ],
        dir.path(),
    );
    assert!(o.status.success());
}

#[test]
fn whole_file_problems_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("empty.json"), dataset(vec![])).unwrap();
    expect_exit_2(
        dir.path(),
        &["fit", "--model", "pcc", "--input", "empty.json"],
        &["no samples"],
    );
    std::fs::write(
        dir.path().join("fits.json"),
        json!({"format": "softkin-fits", "samples": []}).to_string(),
    )
    .unwrap();
    expect_exit_2(
        dir.path(),
        &["fit", "--model", "pcc", "--input", "fits.json"],
        &["softkin-fits file is not a dataset"],
    );
    expect_exit_2(
        dir.path(),
        &["fit", "--model", "pcc", "--input", "missing.json"],
        &["cannot read dataset missing.json"],
    );
    expect_exit_2(
        dir.path(),
        &["fit", "--model", "circle", "--input", "empty.json"],
        &["circle"],
    );
    std::fs::write(
        dir.path().join("d.json"),
        dataset(vec![good_sample("a", 5.0)]),
    )
    .unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "fit",
            "--model",
            "pcc",
            "--input",
            "d.json",
            "--output",
            "no/such/dir/f.json",
        ],
        &["does not exist"],
    );
}

#[test]
fn csv_with_missing_markers_and_a_bad_row() {
    let dir = tempfile::tempdir().unwrap();
    let mut samples = String::from("id,p0,p1,p2,gx,gy,gz\n");
    let mut points = String::from("id,path,point,x,y,z\n");
    for (id, kappa) in [("m1", 5.0), ("m2", 7.0), ("tipless", 6.0), ("broken", 6.0)] {
        samples.push_str(&format!("{id},23000,0,0,0,-9.81,0\n"));
        let paths = arc_paths(12, kappa);
        for (k, path) in paths.as_array().unwrap().iter().enumerate() {
            for (i, p) in path.as_array().unwrap().iter().enumerate() {
                let missing = (id == "m1" && k == 1 && (i == 4 || i == 5))
                    || (id == "tipless" && k == 2 && i == 11);
                if missing {
                    points.push_str(&format!("{id},{k},{i},,,\n"));
                } else if id == "broken" && k == 0 && i == 3 {
                    points.push_str(&format!("{id},{k},{i},nan,0,0\n"));
                } else {
                    points.push_str(&format!("{id},{k},{i},{},{},{}\n", p[0], p[1], p[2]));
                }
            }
        }
    }
    std::fs::write(dir.path().join("samples.csv"), samples).unwrap();
    std::fs::write(dir.path().join("points.csv"), points).unwrap();
    let err = expect_exit_2(
        dir.path(),
        &[
            "fit",
            "--model",
            "pcc",
            "--input",
            "samples.csv",
            "--output",
            "f.json",
        ],
        &[
            "(\"tipless\"): path 2's tip point (point 11) is missing",
            "(\"broken\"): points.csv line",
            "x is \"nan\"",
        ],
    );
    let f: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("f.json")).unwrap()).unwrap();
    let fits = f["samples"].as_array().unwrap();
    assert_eq!(fits.len(), 2, "{err}");
    // The markers missing at two indices of m1 do not pull the backbone off the arc.
    let m1 = fits.iter().find(|s| s["id"] == "m1").unwrap();
    assert!(m1["mean_deviation"].as_f64().unwrap() < 2e-5, "{m1}");
    assert!((m1["params"]["kappa"].as_f64().unwrap() - 5.0).abs() < 1e-9);
    // The folder form reads the same pair.
    let o = softkin(
        &[
            "fit",
            "--model",
            "pcc",
            "--input",
            ".",
            "--output",
            "g.json",
            "--allow-rejected",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
}

#[test]
fn demo_hermite_beats_pcc_under_gravity() {
    let dir = tempfile::tempdir().unwrap();
    let o = softkin(&["demo", "--output", "out"], dir.path());
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    for needle in [
        "paper-1: 230 mbar ch0, no gravity",
        "paper-2: 232 mbar ch0+1, gravity −y",
        "mean dev [mm]",
        "out/sweep.json",
    ] {
        assert!(out.contains(needle), "demo output lacks {needle:?}:\n{out}");
    }
    let read = |m: &str| -> Value {
        serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(format!("out/fits-paper-cases.{m}.json")))
                .unwrap(),
        )
        .unwrap()
    };
    let (pcc, hermite) = (read("pcc"), read("hermite"));
    let dev = |f: &Value, j: usize| f["samples"][j]["mean_deviation"].as_f64().unwrap();
    // Case 2 is the gravity case: the spline follows the varying curvature, the arc cannot.
    assert!(
        dev(&hermite, 1) < 0.2 * dev(&pcc, 1),
        "hermite {} vs pcc {}",
        dev(&hermite, 1),
        dev(&pcc, 1)
    );
    // Pressure alone bends the actuator away from chamber 0: the tip moves toward −x, far (the
    // soft default bends past 90° at 230 mbar; CalculiX puts its tip at x = −68.5 mm). The
    // calibrated rod's tip is off CalculiX's by 1.3 % of the 97 mm length at worst on the
    // held-out solves (the design's `[calibration]`); the fitted arc's tip lies at −68.54 mm
    // here, and 2 mm allows for the calibration's error.
    let tip_x = pcc["samples"][0]["tip_frame"][12].as_f64().unwrap();
    assert!(
        (tip_x - -0.0685).abs() < 2e-3,
        "tip x {tip_x}, CalculiX −0.0685 m"
    );
    // The inverse-kinematics circle: every target reached by the model, the re-simulated tips
    // within the learned model's error (its held-out tip error is ~0.8 mm on the soft default;
    // the circle has a radius of 4 mm), the figure drawn.
    let ik: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/ik-circle.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(ik["summary"]["reached"], 25, "{}", ik["summary"]);
    let mut true_errors: Vec<f64> = ik["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["verified"]["position_error"].as_f64().unwrap())
        .collect();
    true_errors.sort_by(f64::total_cmp);
    assert!(
        true_errors[12] < 1.5e-3 && true_errors[24] < 3e-3,
        "re-simulated tip errors {true_errors:?} m"
    );
    assert!(dir.path().join("out/ik-circle.png").exists());
    assert!(out.contains("25 of 25 targets reached"), "{out}");
    // The robot study: 200 hanging cases, every model judged per segment and chained; the
    // paper's propagation shows as PCC's chained end straying far more than the spline's.
    assert!(
        out.contains("robot: three-segment arm — 200 of 200 seeded cases"),
        "{out}"
    );
    let robot = |m: &str| -> Value {
        serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(format!("out/fits-robot.{m}.json"))).unwrap(),
        )
        .unwrap()
    };
    let median_end = |f: &Value| {
        let mut v: Vec<f64> = f["samples"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["chain"]["tip_position_error"].as_f64().unwrap())
            .collect();
        assert_eq!(v.len(), 200);
        v.sort_by(f64::total_cmp);
        v[100]
    };
    let (p, h) = (median_end(&robot("pcc")), median_end(&robot("hermite")));
    assert!(p > 100.0 * h, "pcc {p:e} m vs hermite {h:e} m");
    assert!(dir.path().join("out/shape-robot.png").exists());
    // Robot IK: the arm's end round the circle with both robot models, re-simulated; every
    // target reached by each model, the spline's true end nearer the targets than PCC's.
    assert!(
        out.contains("robot inverse kinematics: the arm's end round a circle"),
        "{out}"
    );
    let true_median = |m: &str| -> f64 {
        let report: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(format!("out/ik-arm-{m}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(report["segments"], 3);
        assert_eq!(report["summary"]["reached"], 25, "{m}");
        let mut e: Vec<f64> = report["results"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["verified"]["position_error"].as_f64().unwrap())
            .collect();
        e.sort_by(f64::total_cmp);
        e[12]
    };
    let (h, p) = (true_median("hermite"), true_median("pcc"));
    // Measured 0.15 mm and 0.36 mm.
    assert!(h < 0.3e-3 && p > 1.5 * h, "hermite {h:e} m, pcc {p:e} m");
    assert!(dir.path().join("out/ik-arm-hermite.png").exists());
    assert!(dir.path().join("out/model-robot-pcc/robot.json").exists());
}

#[test]
fn simulate_one_case_and_a_seeded_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let o = softkin(
        &[
            "simulate",
            "--pressure",
            "230mbar,0,0",
            "--points",
            "30",
            "--output",
            "one.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let d: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("one.json")).unwrap())
            .unwrap();
    assert_eq!(d["format"], "softkin-dataset");
    let s = &d["samples"][0];
    assert_eq!(s["pressure"], json!([23000.0, 0.0, 0.0]));
    assert_eq!(s["paths"].as_array().unwrap().len(), 3);
    assert_eq!(s["paths"][0].as_array().unwrap().len(), 30);
    for name in ["a.json", "b.json"] {
        let o = softkin(
            &[
                "simulate",
                "--cases",
                "20",
                "--seed",
                "7",
                "--gravity",
                "0,-9.81,0",
                "--output",
                name,
            ],
            dir.path(),
        );
        assert!(o.status.success(), "{:?}", text(&o));
    }
    let a = std::fs::read(dir.path().join("a.json")).unwrap();
    assert_eq!(
        a,
        std::fs::read(dir.path().join("b.json")).unwrap(),
        "same seed, same file"
    );
    let d: Value = serde_json::from_slice(&a).unwrap();
    assert_eq!(d["samples"].as_array().unwrap().len(), 20);
    // The dataset names its design and the fingerprint of the design's physics.
    let hash = softkin_sim::default_design().physics_hash();
    assert_eq!(d["source"]["design_hash"], json!(hash));
    assert!(hash.starts_with("fnv1a64:") && hash.len() == 24, "{hash}");
    // The sweep's dataset fits.
    let o = softkin(
        &[
            "fit", "--model", "hermite", "--input", "a.json", "--output", "fa.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
}

/// A design with a recorded working range: sweeps default to it, and a sweep beyond it is
/// warned about before it starts.
#[test]
fn sweeps_default_to_the_working_range_and_warn_beyond_it() {
    let dir = tempfile::tempdir().unwrap();
    let design = format!(
        "{}\n[range]\nmax_pressure = 10000.0\nlimit_pressure = 15000.0\n",
        softkin_sim::THICK_WALLS_TOML
    );
    std::fs::write(dir.path().join("d.toml"), &design).unwrap();
    let o = softkin(
        &[
            "simulate", "--design", "d.toml", "--cases", "4", "--output", "s.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(!text(&o).1.contains("warning"), "{:?}", text(&o));
    let d: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("s.json")).unwrap()).unwrap();
    assert_eq!(d["source"]["sweep"]["max_pressure"], json!([1e4, 1e4, 1e4]));
    let o = softkin(
        &[
            "simulate",
            "--design",
            "d.toml",
            "--cases",
            "4",
            "--pressure",
            "200mbar,0,0",
            "--output",
            "b.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let err = text(&o).1;
    assert!(
        err.contains(
            "warning: the sweep reaches 200.0 mbar in chamber 0, beyond the design's \
                      working range ([range] max_pressure = 100.0 mbar)"
        ) && err.contains("balloons near 150.0 mbar"),
        "{err}"
    );
}

#[test]
fn simulate_bad_input_exits_2_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    expect_exit_2(
        dir.path(),
        &["simulate", "--pressure", "1,2", "--output", "x.json"],
        &["3 chamber(s)"],
    );
    expect_exit_2(
        dir.path(),
        &["simulate", "--pressure", "lots,0,0", "--output", "x.json"],
        &["\"lots\" is not a pressure"],
    );
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../designs/thick-walls.toml"
    ))
    .unwrap();
    let bad = good.replace("length = 0.100", "length = -0.1");
    std::fs::write(dir.path().join("neg.toml"), bad).unwrap();
    expect_exit_2(
        dir.path(),
        &["simulate", "--design", "neg.toml", "--output", "x.json"],
        &["neg.toml", "length"],
    );
    let outside = good.replacen("outer_radius = 0.0095", "outer_radius = 0.0200", 1);
    std::fs::write(dir.path().join("out.toml"), outside).unwrap();
    expect_exit_2(
        dir.path(),
        &["simulate", "--design", "out.toml", "--output", "x.json"],
        &["chambers[0].outer_radius"],
    );
    assert!(!dir.path().join("x.json").exists());
}

#[test]
fn unconverged_cases_are_recorded_as_failed() {
    let dir = tempfile::tempdir().unwrap();
    // One iteration is too few for any case with gravity across the actuator.
    let o = softkin(
        &[
            "simulate",
            "--cases",
            "3",
            "--gravity",
            "0,-9.81,0",
            "--max-iterations",
            "1",
            "--output",
            "f.json",
        ],
        dir.path(),
    );
    let (out, err) = text(&o);
    assert!(
        err.contains("failed: case-0001") && err.contains("not converged: residual"),
        "{err}"
    );
    let d: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("f.json")).unwrap()).unwrap();
    let (solved, failed) = (
        d["samples"].as_array().unwrap().len(),
        d["failed"].as_array().unwrap().len(),
    );
    assert_eq!(solved + failed, 3);
    assert!(failed > 0);
    // A dataset without a single solved case is written (failures recorded) but exits 2.
    assert_eq!(
        o.status.code(),
        Some(if solved == 0 { 2 } else { 0 }),
        "{out}\n{err}"
    );
    assert!(out.contains("failed"), "{out}");
}

#[test]
fn hostile_numbers_and_indices_are_rejected_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let mut huge = good_sample("huge", 5.0);
    huge["paths"][0][3] = json!([0.0, 0.0, 1e200]);
    let mut tipless = good_sample("tipless", 5.0);
    tipless["paths"][1][19] = Value::Null;
    let mut two = good_sample("two", 5.0);
    two["paths"].as_array_mut().unwrap().pop();
    std::fs::write(
        dir.path().join("d.json"),
        dataset(vec![two, tipless, huge, good_sample("ok", 5.0)]),
    )
    .unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "fit", "--model", "epcc", "--input", "d.json", "--output", "f.json",
        ],
        &[
            "sample 0 (\"two\")",
            "sample 1 (\"tipless\"): path 1's tip point",
            "sample 2 (\"huge\"): paths[0][3][2] is 1e200 m",
        ],
    );
    let f: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("f.json")).unwrap()).unwrap();
    assert_eq!(f["samples"].as_array().unwrap().len(), 1);
    std::fs::write(dir.path().join("samples.csv"), "id,p0\na,1\nb,1\n").unwrap();
    let mut points = String::from("id,path,point,x,y,z\na,0,18446744073709551615,0,0,0\n");
    for i in 0..3 {
        points.push_str(&format!("b,backbone,{i},0,0,{}\n", 0.05 * i as f64));
    }
    points.push_str("b,backbone,3,,,\n");
    std::fs::write(dir.path().join("points.csv"), points).unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "fit",
            "--model",
            "pcc",
            "--input",
            "samples.csv",
            "--output",
            "g.json",
        ],
        &[
            "(\"a\"): points.csv line 2: point is",
            "(\"b\"): the backbone's tip point is a missing marker",
        ],
    );
    expect_exit_2(
        dir.path(),
        &["simulate", "--grid", "100000", "--output", "x.json"],
        &["at most"],
    );
    expect_exit_2(
        dir.path(),
        &["simulate", "--cases", "100000000000", "--output", "x.json"],
        &["between 1 and"],
    );
}

#[test]
fn plot_commands_and_their_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    // The demo with its stdout closed before the first line (`softkin demo | head -0`): it
    // still finishes, exits 0 and writes every file.
    let mut child = Command::new(env!("CARGO_BIN_EXE_softkin"))
        .args(["demo", "--output", "d"])
        .current_dir(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run softkin demo");
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{:?}: {err}", o.status);
    assert!(!err.contains("panicked"), "{err}");
    for f in [
        "shape-paper-1.png",
        "shape-paper-2.png",
        "errors-sweep.png",
        "ik-circle.png",
        "ik-circle.json",
        "fits-robot.hermite.json",
    ] {
        assert!(dir.path().join("d").join(f).is_file(), "demo file {f}");
    }
    let fits: Vec<String> = ["pcc", "epcc", "hermite"]
        .iter()
        .map(|m| format!("d/fits-paper-cases.{m}.json"))
        .collect();
    let mut args = vec![
        "plot",
        "shape",
        "--dataset",
        "d/paper-cases.json",
        "--sample",
        "paper-2",
        "--output",
        "s.svg",
        "--fits",
    ];
    args.extend(fits.iter().map(String::as_str));
    let o = softkin(&args, dir.path());
    assert!(o.status.success(), "{:?}", text(&o));
    let svg = std::fs::read_to_string(dir.path().join("s.svg")).unwrap();
    assert!(
        svg.contains("hermite (mean dev.") && svg.contains("x–z"),
        "legend and views"
    );
    let o = softkin(
        &[
            "plot",
            "errors",
            "--output",
            "e.png",
            "--fits",
            "d/fits-sweep.pcc.json",
            "d/fits-sweep.hermite.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    // Unknown sample.
    expect_exit_2(
        dir.path(),
        &[
            "plot",
            "shape",
            "--dataset",
            "d/paper-cases.json",
            "--fits",
            "d/fits-paper-cases.pcc.json",
            "--sample",
            "nope",
            "--output",
            "x.png",
        ],
        &["no sample \"nope\"", "paper-1"],
    );
    // Fits from another dataset: same ids, other shapes.
    let o = softkin(
        &[
            "simulate",
            "--cases",
            "2",
            "--seed",
            "5",
            "--output",
            "other.json",
        ],
        dir.path(),
    );
    assert!(o.status.success());
    let o = softkin(
        &[
            "simulate",
            "--cases",
            "2",
            "--seed",
            "6",
            "--output",
            "mine.json",
        ],
        dir.path(),
    );
    assert!(o.status.success());
    let o = softkin(
        &[
            "fit",
            "--model",
            "hermite",
            "--input",
            "other.json",
            "--output",
            "other-fits.json",
        ],
        dir.path(),
    );
    assert!(o.status.success());
    expect_exit_2(
        dir.path(),
        &[
            "plot",
            "shape",
            "--dataset",
            "mine.json",
            "--fits",
            "other-fits.json",
            "--output",
            "x.png",
        ],
        &["was not fitted to this dataset"],
    );
    expect_exit_2(
        dir.path(),
        &[
            "plot",
            "shape",
            "--dataset",
            "d/paper-cases.json",
            "--fits",
            "d/paper-cases.json",
            "--output",
            "x.png",
        ],
        &["not a softkin-fits file"],
    );
    // Unwritable output, and a format plotters cannot write.
    expect_exit_2(
        dir.path(),
        &[
            "plot",
            "errors",
            "--fits",
            "d/fits-sweep.pcc.json",
            "--output",
            "no/dir/e.png",
        ],
        &["no/dir/e.png", "the folder no/dir does not exist"],
    );
    expect_exit_2(
        dir.path(),
        &[
            "plot",
            "errors",
            "--fits",
            "d/fits-sweep.pcc.json",
            "--output",
            "e.pdf",
        ],
        &[".svg or .png"],
    );
    expect_exit_2(
        dir.path(),
        &[
            "plot", "training", "--model", "nowhere", "--output", "t.png",
        ],
        &["model folder"],
    );
}

#[test]
fn train_predict_evaluate_and_their_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let ok = |args: &[&str]| {
        let o = softkin(args, dir.path());
        assert!(o.status.success(), "{args:?}: {:?}", text(&o));
        text(&o).0
    };
    ok(&[
        "simulate",
        "--cases",
        "60",
        "--seed",
        "3",
        "--pressure",
        "200mbar,200mbar,200mbar",
        "--points",
        "20",
        "--output",
        "train.json",
    ]);
    ok(&[
        "simulate",
        "--cases",
        "10",
        "--seed",
        "4",
        "--pressure",
        "200mbar,200mbar,200mbar",
        "--points",
        "20",
        "--output",
        "test.json",
    ]);
    let out = ok(&[
        "train",
        "--dataset",
        "train.json",
        "--model",
        "hermite",
        "--hidden",
        "16,16",
        "--epochs",
        "150",
        "--seed",
        "1",
        "--output",
        "m",
    ]);
    assert!(
        out.contains("hermite model: 3 inputs (p0, p1, p2) → 8 outputs"),
        "{out}"
    );
    for f in ["model.json", "model.safetensors"] {
        assert!(dir.path().join("m").join(f).is_file(), "{f}");
    }
    let out = ok(&[
        "predict",
        "--model",
        "m",
        "--pressure",
        "100mbar,0,0",
        "--output",
        "p.json",
    ]);
    assert!(out.contains("hermite configuration"), "{out}");
    let p: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("p.json")).unwrap()).unwrap();
    assert_eq!(p["backbone"].as_array().unwrap().len(), 50);
    assert_eq!(p["tip_frame"].as_array().unwrap().len(), 16);
    // Pressure in chamber 0 bends away from it: the predicted tip lies at x < 0, where the rod
    // puts it. The rod's tip is 28.5 mm off the axis; the model predicts it within 0.5 mm, and
    // 2 mm (7 % of the deflection) fails a model that bends the wrong amount.
    let predicted: Vec<f64> = (12..15)
        .map(|i| p["tip_frame"][i].as_f64().unwrap())
        .collect();
    assert!(predicted[0] < 0.0, "{p}");
    ok(&[
        "simulate",
        "--pressure",
        "100mbar,0,0",
        "--points",
        "20",
        "--output",
        "one.json",
    ]);
    let one: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("one.json")).unwrap())
            .unwrap();
    let paths = one["samples"][0]["paths"].as_array().unwrap();
    let rod_tip: Vec<f64> = (0..3)
        .map(|i| {
            paths
                .iter()
                .map(|path| path[19][i].as_f64().unwrap())
                .sum::<f64>()
                / paths.len() as f64
        })
        .collect();
    let apart = rod_tip
        .iter()
        .zip(&predicted)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        apart < 2e-3,
        "predicted tip {predicted:?}, the rod's {rod_tip:?}: {apart} m apart"
    );
    // Beyond the training range (0–200 mbar per chamber): predicted, with a warning.
    let o = softkin(
        &[
            "predict",
            "--model",
            "m",
            "--pressure",
            "400mbar,0,0",
            "--output",
            "far.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(
        text(&o)
            .1
            .contains("warning: p0 = 40000 lies outside the training range [")
            && text(&o).1.contains("extrapolates"),
        "{:?}",
        text(&o)
    );
    let o = softkin(
        &[
            "predict",
            "--model",
            "m",
            "--pressure",
            "100mbar,0,0",
            "--output",
            "p.json",
        ],
        dir.path(),
    );
    assert!(!text(&o).1.contains("warning"), "{:?}", text(&o));
    // evaluate on samples beyond the range and under another gravity: said, and evaluated.
    let o = softkin(
        &[
            "simulate",
            "--cases",
            "4",
            "--pressure",
            "300mbar,300mbar,300mbar",
            "--gravity",
            "0,-9.81,0",
            "--id-prefix",
            "far-",
            "--output",
            "far-data.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let o = softkin(
        &[
            "evaluate",
            "--model",
            "m",
            "--dataset",
            "far-data.json",
            "--output",
            "e.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let (_, err) = text(&o);
    assert!(
        err.contains("of 4 test samples lie outside the training range (first: far-"),
        "{err}"
    );
    assert!(
        err.contains("4 of 4 test samples have another gravity than the model was trained under"),
        "{err}"
    );
    assert!(dir.path().join("e.json").is_file());
    // Outputs that are inputs, or in no folder, are refused before any work; the inputs stay.
    let meta = std::fs::read(dir.path().join("m/model.json")).unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "predict",
            "--model",
            "m",
            "--pressure",
            "0,0,0",
            "-o",
            "m/model.json",
        ],
        &["--output m/model.json lies inside the model folder m"],
    );
    assert_eq!(
        std::fs::read(dir.path().join("m/model.json")).unwrap(),
        meta
    );
    let data = std::fs::read(dir.path().join("test.json")).unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "evaluate",
            "--model",
            "m",
            "--dataset",
            "test.json",
            "-o",
            "test.json",
        ],
        &["--output test.json would overwrite the dataset test.json"],
    );
    assert_eq!(std::fs::read(dir.path().join("test.json")).unwrap(), data);
    std::fs::write(dir.path().join("d.toml"), softkin_sim::DEFAULT_DESIGN_TOML).unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "simulate",
            "--design",
            "d.toml",
            "--pressure",
            "0,0,0",
            "-o",
            "d.toml",
        ],
        &["--output d.toml would overwrite the design file d.toml"],
    );
    expect_exit_2(
        dir.path(),
        &[
            "simulate",
            "--cases",
            "100000",
            "-o",
            "no/such/folder/s.json",
        ],
        &[
            "cannot write --output no/such/folder/s.json",
            "the folder no/such/folder does not exist",
        ],
    );
    // A pressure model takes pressures, not --inputs.
    expect_exit_2(
        dir.path(),
        &[
            "predict", "--model", "m", "--inputs", "1,2,3", "--output", "x.json",
        ],
        &["give --pressure, not --inputs"],
    );
    let out = ok(&[
        "evaluate",
        "--model",
        "m",
        "--dataset",
        "test.json",
        "--output",
        "e.json",
    ]);
    assert!(
        out.contains("mean deviation [mm]") && out.contains("p95") && out.contains("spread"),
        "{out}"
    );
    let e: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("e.json")).unwrap()).unwrap();
    assert_eq!(e["samples"].as_array().unwrap().len(), 10);
    ok(&["plot", "training", "--model", "m", "--output", "t.svg"]);
    // Bad input.
    expect_exit_2(
        dir.path(),
        &[
            "predict",
            "--model",
            "m",
            "--pressure",
            "1,2",
            "--output",
            "x.json",
        ],
        &["3"],
    );
    expect_exit_2(
        dir.path(),
        &["predict", "--model", "nowhere", "--pressure", "1,2,3"],
        &["nowhere"],
    );
    expect_exit_2(
        dir.path(),
        &[
            "predict",
            "--model",
            "m",
            "--representation",
            "pcc",
            "--pressure",
            "1,2,3",
        ],
        &["hermite"],
    );
    expect_exit_2(
        dir.path(),
        &[
            "evaluate",
            "--model",
            "m",
            "--representation",
            "epcc",
            "--dataset",
            "test.json",
        ],
        &["hermite"],
    );
    expect_exit_2(
        dir.path(),
        &[
            "train",
            "--dataset",
            "train.json",
            "--model",
            "pcc",
            "--learning-rate",
            "0",
            "--output",
            "m2",
        ],
        &["learning_rate"],
    );
    let measured = json!({ "format": "softkin-dataset", "version": 1, "samples": [good_sample("a", 5.0), good_sample("b", 6.0)] });
    let mut measured = measured;
    for s in measured["samples"].as_array_mut().unwrap() {
        s.as_object_mut().unwrap().remove("pressure");
    }
    std::fs::write(dir.path().join("measured.json"), measured.to_string()).unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "train",
            "--dataset",
            "measured.json",
            "--model",
            "pcc",
            "--output",
            "m3",
        ],
        &["no pressures"],
    );
    assert!(!dir.path().join("m3").exists());
}

/// Whether gmsh and ccx are installed; with `SOFTKIN_FEA_TESTS=1` (CI) their absence fails.
fn fea_tools() -> bool {
    let have = ["gmsh", "ccx"].iter().all(|t| {
        std::env::var_os("PATH")
            .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(t).is_file()))
    });
    if !have {
        assert!(
            std::env::var("SOFTKIN_FEA_TESTS").as_deref() != Ok("1"),
            "SOFTKIN_FEA_TESTS=1 but gmsh/ccx are missing"
        );
        eprintln!("note: gmsh/ccx not installed; skipping the real FEA run (apt-get install -y gmsh calculix-ccx)");
    }
    have
}

#[test]
fn fea_without_the_tools_says_how_to_install_them() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_softkin"))
        .args(["fea", "--pressure", "100mbar,0,0", "--campaign", "c"])
        .current_dir(dir.path())
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("apt-get install -y gmsh calculix-ccx"),
        "{err}"
    );
    expect_exit_2(dir.path(), &["fea", "--campaign", "c"], &["--pressure"]);
    expect_exit_2(
        dir.path(),
        &[
            "fea",
            "collect",
            "--campaign",
            "nowhere",
            "--output",
            "d.json",
        ],
        &["nowhere"],
    );
}

/// The increments of each `*STATIC` step of a deck (first, period, smallest, largest).
fn static_increments(deck: std::path::PathBuf) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(&deck).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    lines
        .windows(2)
        .filter(|w| w[0].starts_with("*STATIC"))
        .map(|w| w[1].split(',').map(|x| x.trim().parse().unwrap()).collect())
        .collect()
}

/// A case whose ccx fails makes `fea` exit 3 (a failure of this run, not bad input); a rerun
/// keeps it failed and runs nothing; `--retry-failed` with a working ccx solves it.
#[test]
#[cfg(target_os = "linux")]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    not(fea_tools_missing),
    ignore = "slow tier: runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn a_failed_case_exits_3_and_retry_failed_redoes_it() {
    use std::os::unix::fs::PermissionsExt;
    if !fea_tools() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let ccx = bin.join("ccx");
    std::fs::write(
        &ccx,
        "#!/bin/sh\ncase \"$1\" in --version|-v) echo 'This is Version 2.20'; exit 0;; esac\n\
         echo ' *ERROR: a broken solver'; exit 1\n",
    )
    .unwrap();
    std::fs::set_permissions(&ccx, std::fs::Permissions::from_mode(0o755)).unwrap();
    // A design that names its own load increments: the deck takes them.
    let design = std::fs::read_to_string(THICK_WALLS).unwrap();
    assert!(
        design.contains("\n[mesh]"),
        "{THICK_WALLS} has a [mesh] table"
    );
    let design = design.replacen(
        "\n[mesh]",
        "\n[mesh]\nmax_increment = 0.5\nmin_increment = 0.002",
        1,
    );
    std::fs::write(dir.path().join("design.toml"), design).unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let fea = |extra: &[&str], path: &str| {
        let mut args = vec![
            "fea",
            "--pressure",
            "100mbar,0,0",
            "--design",
            "design.toml",
            "--mesh-size",
            "0.010",
            "--points",
            "20",
            "--campaign",
            "c",
        ];
        args.extend_from_slice(extra);
        Command::new(env!("CARGO_BIN_EXE_softkin"))
            .args(&args)
            .current_dir(dir.path())
            .env("PATH", path)
            .output()
            .unwrap()
    };
    let o = fea(&[], &path);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(3), "{out}\n{err}");
    assert!(out.contains("1 failed"), "{out}");
    let status = std::fs::read_to_string(dir.path().join("c/case-0001/status.json")).unwrap();
    assert!(status.contains("\"failed\""), "{status}");
    let steps = static_increments(dir.path().join("c/case-0001/job.inp"));
    assert!(!steps.is_empty());
    for v in steps {
        assert_eq!(v, [0.5, 1.0, 0.002, 0.5], "the design's [mesh] increments");
    }
    // Rerun: nothing runs this time, so nothing failed this time.
    let o = fea(&[], &path);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    assert!(
        text(&o)
            .1
            .contains("1 of the skipped cases failed in an earlier run"),
        "{:?}",
        text(&o)
    );
    // The real ccx, asked to retry.
    let real = std::env::var("PATH").unwrap_or_default();
    let o = fea(&["--retry-failed"], &real);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    assert!(text(&o).0.contains("1 done"), "{:?}", text(&o));
}

#[test]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    not(fea_tools_missing),
    ignore = "slow tier: runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn fea_campaign_end_to_end_on_a_coarse_mesh() {
    if !fea_tools() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "fea",
        "--pressure",
        "100mbar,0,0",
        "--gravity",
        "0,-9.81,0",
        "--design",
        THICK_WALLS,
        "--mesh-size",
        "0.010",
        "--points",
        "20",
        "--max-increment",
        "0.2",
        "--campaign",
        "c",
    ];
    let o = softkin(&args, dir.path());
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(
        text(&o).0.contains("1 done, 0 at a limit point, 0 failed"),
        "{:?}",
        text(&o)
    );
    // --max-increment reaches both static steps (gravity, then the pressure ramp) as their
    // first and largest increment.
    let increments = static_increments(dir.path().join("c/case-0001/job.inp"));
    assert_eq!(increments.len(), 2, "{increments:?}");
    for v in increments {
        assert_eq!(v, [0.2, 1.0, 1e-3, 0.2]);
    }
    // Rerunning resumes: nothing is recomputed.
    let o = softkin(&args, dir.path());
    assert!(
        text(&o)
            .0
            .contains("0 done, 0 at a limit point, 0 failed, 1 already finished"),
        "{:?}",
        text(&o)
    );
    let o = softkin(
        &["fea", "collect", "--campaign", "c", "--output", "fea.json"],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let d: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("fea.json")).unwrap())
            .unwrap();
    // The campaign folder lost: a new one resumes from the collected dataset and solves
    // nothing again; its collection holds the same samples.
    let mut resumed: Vec<&str> = args.to_vec();
    *resumed.last_mut().unwrap() = "c2";
    resumed.extend(["--resume-from", "fea.json"]);
    let o = softkin(&resumed, dir.path());
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(
        out.contains("1 solved case(s) imported from fea.json"),
        "{out}"
    );
    assert!(
        out.contains("0 done, 0 at a limit point, 0 failed, 1 already finished"),
        "{out}"
    );
    let o = softkin(
        &[
            "fea",
            "collect",
            "--campaign",
            "c2",
            "--output",
            "fea2.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let d2: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("fea2.json")).unwrap())
            .unwrap();
    assert_eq!(d2["samples"], d["samples"]);
    assert_eq!(d2["source"]["cases"][0]["imported_from"], "fea.json");
    // `fea import` into an existing folder: a missing file, or one of another design, is
    // refused with exit status 2.
    expect_exit_2(
        dir.path(),
        &["fea", "import", "--campaign", "c2", "missing.json"],
        &["missing.json"],
    );
    let mut other = d.clone();
    other["source"]["design_hash"] = json!("fnv1a64:0000000000000000");
    std::fs::write(dir.path().join("other.json"), other.to_string()).unwrap();
    expect_exit_2(
        dir.path(),
        &["fea", "import", "--campaign", "c2", "other.json"],
        &["other.json", "another design"],
    );
    let full = d["samples"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["id"] == "case-0001")
        .expect("full-load sample");
    assert_eq!(full["paths"].as_array().unwrap().len(), 3);
    let tip = full["paths"][0].as_array().unwrap().last().unwrap().clone();
    assert!(
        tip[1].as_f64().unwrap() < -5e-3,
        "gravity −y sags the tip: {tip}"
    );
    let o = softkin(
        &[
            "fit", "--model", "all", "--input", "fea.json", "--output", "f.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let h: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("f.hermite.json")).unwrap())
            .unwrap();
    let p: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("f.pcc.json")).unwrap())
            .unwrap();
    let last = |f: &Value| {
        f["samples"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["id"] == "case-0001")
            .unwrap()["mean_deviation"]
            .as_f64()
            .unwrap()
    };
    assert!(
        last(&h) < last(&p),
        "under gravity the spline beats the arc on FEA data too"
    );
}

/// Samples left out of training or evaluation are named by their position in the file, also
/// when samples before them were rejected on reading.
#[test]
fn samples_left_out_of_training_are_named_by_file_position() {
    let dir = tempfile::tempdir().unwrap();
    let mut samples: Vec<Value> = Vec::new();
    // File position 0: two paths only, rejected on reading.
    let mut two_paths = good_sample("two-paths", 5.0);
    two_paths["paths"].as_array_mut().unwrap().truncate(2);
    samples.push(two_paths);
    for i in 1..14 {
        let mut s = good_sample(&format!("ok-{i}"), 2.0 + i as f64);
        s["pressure"] = json!([1000.0 * (2.0 + i as f64), 0.0, 0.0]);
        samples.push(s);
    }
    // File position 5: reads fine, but its backbone has no length: no fit.
    let flat: Vec<Value> = (0..3)
        .map(|_| Value::Array((0..20).map(|_| json!([0.0, 0.0, 0.0])).collect()))
        .collect();
    samples[5] = json!({ "id": "flat", "pressure": [7000.0, 0.0, 0.0], "paths": flat });
    std::fs::write(dir.path().join("data.json"), dataset(samples)).unwrap();
    let o = softkin(
        &[
            "train",
            "--dataset",
            "data.json",
            "--model",
            "hermite",
            "--hidden",
            "8",
            "--epochs",
            "20",
            "--drop-constant-inputs",
            "--output",
            "m",
        ],
        dir.path(),
    );
    let (_, err) = text(&o);
    // Rejected samples make the exit status 2 (as for fit); the model is still written.
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(dir.path().join("m").join("model.json").exists());
    assert!(err.contains("rejected: sample 0 (\"two-paths\")"), "{err}");
    assert!(
        err.contains("left out of training: sample 5 (\"flat\")"),
        "{err}"
    );
    let o = softkin(
        &[
            "evaluate",
            "--model",
            "m",
            "--dataset",
            "data.json",
            "--output",
            "e.json",
        ],
        dir.path(),
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("not evaluated: sample 5 (\"flat\")"), "{err}");
    let e: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("e.json")).unwrap()).unwrap();
    assert_eq!(e["rejected"][0]["index"], json!(5), "{e}");
}

#[test]
fn a_closed_stdout_pipe_loses_no_file_and_no_exit_status() {
    // `softkin fit --model all … | head -0`: the reader is gone before the first line.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("d.json"),
        dataset(vec![good_sample("a", 5.0), good_sample("b", 8.0)]),
    )
    .unwrap();
    let run = |args: &[&str]| {
        let mut child = Command::new(env!("CARGO_BIN_EXE_softkin"))
            .args(args)
            .current_dir(dir.path())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("run softkin");
        drop(child.stdout.take()); // close the pipe's read end
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{args:?}: {:?}\n{err}", out.status);
        assert!(!err.contains("panicked"), "{err}");
    };
    run(&[
        "fit",
        "--model",
        "all",
        "--input",
        "d.json",
        "--output",
        "fits.json",
    ]);
    for m in ["pcc", "epcc", "hermite"] {
        assert!(dir.path().join(format!("fits.{m}.json")).exists(), "{m}");
    }
    run(&[
        "simulate",
        "--pressure",
        "230mbar,0,0",
        "--output",
        "one.json",
    ]);
    assert!(dir.path().join("one.json").exists());
    // The learning commands too: a sweep, a model, its evaluation and a prediction.
    run(&[
        "simulate",
        "--cases",
        "12",
        "--pressure",
        "200mbar,200mbar,200mbar",
        "--points",
        "12",
        "--output",
        "s.json",
    ]);
    run(&[
        "train",
        "--dataset",
        "s.json",
        "--model",
        "pcc",
        "--epochs",
        "3",
        "--output",
        "m",
    ]);
    assert!(dir.path().join("m/model.json").exists());
    run(&[
        "evaluate",
        "--model",
        "m",
        "--dataset",
        "s.json",
        "--output",
        "e.json",
    ]);
    assert!(dir.path().join("e.json").exists());
    run(&[
        "predict",
        "--model",
        "m",
        "--pressure",
        "1kPa,0,0",
        "--output",
        "p.json",
    ]);
    assert!(dir.path().join("p.json").exists());
}

/// Fake `gmsh` and `ccx` on PATH: versions on request, otherwise record their pid and sleep
/// (a mesher that never finishes), for the signal and orphan tests.
#[cfg(target_os = "linux")]
fn fake_tools(dir: &Path) -> String {
    use std::os::unix::fs::PermissionsExt;
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    for (name, version) in [("gmsh", "4.8.4"), ("ccx", "This is Version 2.20")] {
        let p = bin.join(name);
        std::fs::write(
            &p,
            format!(
                "#!/bin/sh\ncase \"$1\" in --version|-v) echo '{version}'; exit 0;; esac\n\
                 echo $$ > {}/{name}.pid\nexec sleep 60\n",
                dir.display()
            ),
        )
        .unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    )
}

#[cfg(target_os = "linux")]
fn wait_for_pid(file: &Path) -> u32 {
    for _ in 0..200 {
        if let Ok(t) = std::fs::read_to_string(file) {
            if let Ok(p) = t.trim().parse() {
                return p;
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(25));
    }
    panic!("{} never appeared", file.display());
}

#[cfg(target_os = "linux")]
fn gone(pid: u32) -> bool {
    for _ in 0..200 {
        let alive = std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .map(|s| !s.contains(") Z "))
            .unwrap_or(false);
        if !alive {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(25));
    }
    false
}

#[cfg(target_os = "linux")]
#[test]
fn fea_stops_its_tools_on_sigterm_and_leaves_no_orphan_when_killed() {
    for signal in ["-TERM", "-INT", "-KILL"] {
        let dir = tempfile::tempdir().unwrap();
        let path = fake_tools(dir.path());
        let child = Command::new(env!("CARGO_BIN_EXE_softkin"))
            .args(["fea", "--pressure", "100mbar,0,0", "--campaign", "c"])
            .current_dir(dir.path())
            .env("PATH", &path)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let gmsh = wait_for_pid(&dir.path().join("gmsh.pid"));
        let ok = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(ok.success());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        if signal == "-KILL" {
            assert_eq!(out.status.code(), None, "killed by the signal");
        } else {
            assert_eq!(out.status.code(), Some(130), "{signal}: {err}");
            assert!(err.contains("stopped by a signal"), "{err}");
        }
        assert!(
            gone(gmsh),
            "{signal}: the fake gmsh (pid {gmsh}) outlived softkin"
        );
    }
}

/// The pid of a running `ccx` whose working folder lies under `dir`, if any.
#[cfg(target_os = "linux")]
fn ccx_under(dir: &Path) -> Option<u32> {
    let dir = dir.canonicalize().ok()?;
    std::fs::read_dir("/proc").ok()?.find_map(|e| {
        let e = e.ok()?;
        let pid: u32 = e.file_name().to_str()?.parse().ok()?;
        let comm = std::fs::read_to_string(e.path().join("comm")).ok()?;
        let cwd = std::fs::read_link(e.path().join("cwd")).ok()?;
        (comm.trim() == "ccx" && cwd.starts_with(&dir)).then_some(pid)
    })
}

#[test]
#[cfg(target_os = "linux")]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    not(fea_tools_missing),
    ignore = "slow tier: runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn a_killed_fea_leaves_no_real_ccx_running_and_the_rerun_solves_the_case() {
    if !fea_tools() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let fea = || {
        Command::new(env!("CARGO_BIN_EXE_softkin"))
            .args([
                "fea",
                "--pressure",
                "100mbar,0,0",
                "--design",
                THICK_WALLS,
                "--mesh-size",
                "0.010",
                "--points",
                "20",
                "--campaign",
                "c",
            ])
            .current_dir(dir.path())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut child = fea();
    // Wait for the real solver to start (gmsh meshes first).
    let mut ccx = None;
    for _ in 0..2400 {
        ccx = ccx_under(dir.path());
        if ccx.is_some() || child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(25));
    }
    let Some(ccx) = ccx else {
        let out = child.wait_with_output().unwrap();
        panic!("ccx never ran: {:?}", text(&out))
    };
    child.kill().unwrap(); // SIGKILL: softkin gets no chance to clean up
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), None, "killed by the signal");
    assert!(
        gone(ccx),
        "the real ccx (pid {ccx}) outlived a SIGKILLed softkin"
    );
    // The rerun finds the dead run's lock stale and solves the case to the end.
    let out = fea().wait_with_output().unwrap();
    let (o, e) = text(&out);
    assert_eq!(out.status.code(), Some(0), "{o}\n{e}");
    let status = std::fs::read_to_string(dir.path().join("c/case-0001/status.json")).unwrap();
    assert!(status.contains("\"done\""), "{status}");
    assert!(ccx_under(dir.path()).is_none(), "a ccx is still running");
}

#[test]
fn fit_refuses_to_overwrite_its_input_and_a_failed_plot_keeps_the_old_figure() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(vec![good_sample("a", 5.0), good_sample("b", 8.0)]);
    std::fs::write(dir.path().join("d.json"), &data).unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "fit", "--model", "pcc", "--input", "d.json", "--output", "./d.json",
        ],
        &["overwrite the input"],
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("d.json")).unwrap(),
        data
    );
    // A figure, then a plot that fails (a sample that is not there): the figure stays.
    let o = softkin(
        &[
            "fit", "--model", "pcc", "--input", "d.json", "--output", "f.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let plot = |sample: &str| {
        softkin(
            &[
                "plot",
                "shape",
                "--dataset",
                "d.json",
                "--fits",
                "f.json",
                "--sample",
                sample,
                "--output",
                "shape.svg",
            ],
            dir.path(),
        )
    };
    let o = plot("a");
    assert!(o.status.success(), "{:?}", text(&o));
    let before = std::fs::read(dir.path().join("shape.svg")).unwrap();
    assert!(before.len() > 1000);
    let o = plot("nosuch");
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    assert_eq!(std::fs::read(dir.path().join("shape.svg")).unwrap(), before);
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn a_non_utf8_dataset_is_named_with_its_byte() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = dataset(vec![good_sample("a", 5.0)]).into_bytes();
    bytes.splice(10..10, [0xff]);
    std::fs::write(dir.path().join("d.json"), bytes).unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "fit", "--model", "pcc", "--input", "d.json", "--output", "f.json",
        ],
        &["byte 10 (0xff) is not UTF-8"],
    );
    // A design, a cases file and a model's metadata the same way.
    let mut design = softkin_sim::DEFAULT_DESIGN_TOML.as_bytes().to_vec();
    design.splice(3..3, [0xfe]);
    std::fs::write(dir.path().join("d.toml"), &design).unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "simulate",
            "--design",
            "d.toml",
            "--pressure",
            "0,0,0",
            "--output",
            "s.json",
        ],
        &["d.toml: byte 3 (0xfe) is not UTF-8"],
    );
    std::fs::write(dir.path().join("c.csv"), b"p0,p1,p2\n1\xe9,0,0\n").unwrap();
    expect_exit_2(
        dir.path(),
        &["fea", "--cases-file", "c.csv", "--campaign", "C"],
        &["c.csv: byte 10 (0xe9) is not UTF-8"],
    );
    std::fs::create_dir(dir.path().join("m")).unwrap();
    std::fs::write(dir.path().join("m/model.json"), b"{\"format\xff\": 1}").unwrap();
    std::fs::write(dir.path().join("m/model.safetensors"), b"").unwrap();
    expect_exit_2(
        dir.path(),
        &["predict", "--model", "m", "--pressure", "0,0,0"],
        &["model.json: byte 8 (0xff) is not UTF-8"],
    );
}

#[test]
fn train_refuses_a_constant_input_by_name_or_drops_it() {
    let dir = tempfile::tempdir().unwrap();
    // Chamber 2 never pressurised.
    let o = softkin(
        &[
            "simulate",
            "--cases",
            "25",
            "--pressure",
            "100mbar,100mbar,0",
            "--points",
            "15",
            "--output",
            "t.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let train = |extra: &[&str]| {
        let mut args = vec![
            "train",
            "--dataset",
            "t.json",
            "--model",
            "pcc",
            "--epochs",
            "20",
            "--output",
            "m",
        ];
        args.extend_from_slice(extra);
        softkin(&args, dir.path())
    };
    let o = train(&[]);
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    let (_, err) = text(&o);
    assert!(
        err.contains("p2 = 0") && err.contains("--drop-constant-inputs"),
        "{err}"
    );
    assert!(!dir.path().join("m").exists());
    let o = train(&["--drop-constant-inputs"]);
    assert!(o.status.success(), "{:?}", text(&o));
    let (_, err) = text(&o);
    assert!(err.contains("trained without p2"), "{err}");
    // 25 samples for 3 inputs.
    assert!(
        err.contains("25 training samples for 3 network inputs") && err.contains("fewer than 10"),
        "{err}"
    );
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("m/model.json")).unwrap()).unwrap();
    assert_eq!(meta["dropped_inputs"], serde_json::json!(["p2"]));
    // Away from the training value, predict says so.
    let o = softkin(
        &["predict", "--model", "m", "--pressure", "5000,2000,10000"],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let (_, err) = text(&o);
    assert!(err.contains("p2"), "{err}");
    // ik keeps the dropped input at its training value (its box is the training range).
    let o = softkin(
        &[
            "ik",
            "--model",
            "m",
            "--target=-0.001,0.0005,0.1",
            "--output",
            "ik.json",
        ],
        dir.path(),
    );
    assert!(matches!(o.status.code(), Some(0 | 3)), "{:?}", text(&o));
    let ik: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("ik.json")).unwrap()).unwrap();
    let p = &ik["results"][0]["pressure"];
    assert_eq!(p[2], serde_json::json!(0.0), "{ik}");
    assert!(p[0].as_f64().unwrap().is_finite(), "{ik}");
}

#[test]
fn train_and_evaluate_exit_2_on_rejected_samples_like_fit() {
    let dir = tempfile::tempdir().unwrap();
    let o = softkin(
        &[
            "simulate", "--cases", "20", "--seed", "5", "--points", "15", "--output", "t.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let mut d: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("t.json")).unwrap()).unwrap();
    d["samples"][3]["paths"][1].as_array_mut().unwrap().pop();
    std::fs::write(dir.path().join("bad.json"), d.to_string()).unwrap();
    let train = |extra: &[&str]| {
        let mut args = vec![
            "train",
            "--dataset",
            "bad.json",
            "--model",
            "pcc",
            "--hidden",
            "8",
            "--epochs",
            "3",
            "--output",
            "m",
        ];
        args.extend(extra);
        softkin(&args, dir.path())
    };
    let o = train(&[]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("case-0004") && err.contains("--allow-rejected"),
        "{err}"
    );
    assert!(
        dir.path().join("m").join("model.json").exists(),
        "the model is still written"
    );
    assert!(train(&["--allow-rejected"]).status.success());
    let eval = |extra: &[&str]| {
        let mut args = vec!["evaluate", "--model", "m", "--dataset", "bad.json"];
        args.extend(extra);
        softkin(&args, dir.path())
    };
    assert_eq!(eval(&[]).status.code(), Some(2));
    assert!(eval(&["--allow-rejected"]).status.success());
}

#[test]
fn physically_impossible_input_is_refused_with_the_key_or_flag_named() {
    let dir = tempfile::tempdir().unwrap();
    // Below vacuum, and far beyond any elastomer (the rod would stretch 100 mm to a metre).
    expect_exit_2(
        dir.path(),
        &["simulate", "--pressure", "-5bar,0,0", "--output", "a.json"],
        &["below vacuum"],
    );
    expect_exit_2(
        dir.path(),
        &["simulate", "--pressure", "1e12,0,0", "--output", "a.json"],
        &["--allow-beyond-range"],
    );
    let o = softkin(
        &[
            "simulate",
            "--design",
            THICK_WALLS,
            "--pressure",
            "20bar,0,0",
            "--allow-beyond-range",
            "--output",
            "a.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    // Gravity beyond 100 g (a unit slip, or a hostile number), for the rod and FEA alike.
    expect_exit_2(
        dir.path(),
        &[
            "simulate",
            "--pressure",
            "0,0,0",
            "--gravity",
            "0,1e300,0",
            "-o",
            "g.json",
        ],
        &[
            "--gravity: |g| = 1e300 m/s² is beyond 100 g",
            "--allow-beyond-range",
        ],
    );
    expect_exit_2(
        dir.path(),
        &[
            "fea",
            "--pressure",
            "0,0,0",
            "--gravity",
            "0,-9810,0",
            "--campaign",
            "g",
        ],
        &["--gravity: |g| = 9.81e3 m/s² is beyond 100 g"],
    );
    // Within the pressure bound, but 3 bar curls the slender soft design until its outer fibres
    // stretch by 100 %: beyond the rod's range of validity, refused; kept when allowed.
    let slender = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../designs/soft-slender.toml"
    );
    let args = [
        "simulate",
        "--design",
        slender,
        "--pressure",
        "3bar,0,0",
        "--output",
        "s.json",
    ];
    expect_exit_2(
        dir.path(),
        &args,
        &[
            "case-0001",
            "+101.5 %, beyond the rod model's range of validity (-30 % to +50 %",
            "--allow-beyond-range",
        ],
    );
    let o = softkin(&[&args[..], &["--allow-beyond-range"]].concat(), dir.path());
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("1 sample(s) strain fibres beyond") && err.contains("were kept"),
        "{err}"
    );
    // The same bound for FEA cases from a CSV file, named by row, before any tool runs.
    std::fs::write(
        dir.path().join("cases.csv"),
        "p0,p1,p2\n1000,0,0\n1e12,0,0\n",
    )
    .unwrap();
    expect_exit_2(
        dir.path(),
        &["fea", "--cases-file", "cases.csv", "--campaign", "c"],
        &["case-0002 (data row 2)", "--allow-beyond-range"],
    );
    // A design written in millimetres, and a Yeoh law that softens.
    let mm = softkin_sim::THICK_WALLS_TOML.replace("length = 0.100", "length = 100.0");
    std::fs::write(dir.path().join("mm.toml"), mm).unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "simulate",
            "--design",
            "mm.toml",
            "--pressure",
            "0,0,0",
            "--output",
            "a.json",
        ],
        &["length", "millimetres"],
    );
    let soft = softkin_sim::DEFAULT_DESIGN_TOML.replacen(
        "yeoh = [19000.0, 900.0, 0.0]",
        "yeoh = [19000, -90000, 0]",
        1,
    );
    assert_ne!(soft, softkin_sim::DEFAULT_DESIGN_TOML);
    std::fs::write(dir.path().join("soft.toml"), soft).unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "simulate",
            "--design",
            "soft.toml",
            "--pressure",
            "0,0,0",
            "--output",
            "a.json",
        ],
        &["body.yeoh", "unstable"],
    );
}

#[test]
fn train_refuses_fewer_than_ten_samples() {
    let dir = tempfile::tempdir().unwrap();
    let o = softkin(
        &[
            "simulate", "--cases", "5", "--points", "15", "--output", "few.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    expect_exit_2(
        dir.path(),
        &[
            "train",
            "--dataset",
            "few.json",
            "--model",
            "pcc",
            "--output",
            "m",
        ],
        &["5 usable training sample(s)", "at least 10"],
    );
    assert!(!dir.path().join("m").exists(), "nothing is written");
}

#[test]
fn npz_and_csv_forms_through_simulate_convert_and_fit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = softkin(
        &[
            "simulate",
            "--cases",
            "4",
            "--gravity",
            "0,-9.81,0",
            "--output",
            "s.npz",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    // NPZ → JSON → CSV → NPZ: the same samples, so the same fits.
    for (from, to) in [("s.npz", "s.json"), ("s.json", "s.csv"), ("s.csv", "t.npz")] {
        let o = softkin(&["convert", from, to], d);
        assert!(o.status.success(), "{from} → {to}: {:?}", text(&o));
    }
    assert!(d.join("points.csv").is_file());
    let fit = |input: &str, out: &str| {
        let o = softkin(
            &["fit", "--model", "pcc", "--input", input, "--output", out],
            d,
        );
        assert!(o.status.success(), "{:?}", text(&o));
        let v: Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(out)).unwrap()).unwrap();
        v["samples"].clone()
    };
    let from_npz = fit("s.npz", "a.json");
    assert_eq!(from_npz.as_array().unwrap().len(), 4);
    assert_eq!(from_npz, fit("s.json", "b.json"));
    assert_eq!(from_npz, fit("t.npz", "c.json"));
    // Bad input: not an NPZ, the output the input, a form that cannot hold the data.
    std::fs::write(d.join("bad.npz"), b"PK\x03\x04 not really").unwrap();
    let o = softkin(&["convert", "bad.npz", "x.json"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).1.contains("bad.npz") && text(&o).1.contains("not an NPZ file"),
        "{:?}",
        text(&o)
    );
    assert!(!d.join("x.json").exists());
    let o = softkin(&["convert", "s.json", "s.json"], d);
    assert_eq!(o.status.code(), Some(2));
    let before = std::fs::read(d.join("s.json")).unwrap();
    assert_eq!(std::fs::read(d.join("s.json")).unwrap(), before);
    let mut v: Value = serde_json::from_slice(&before).unwrap();
    v["samples"][1]["paths"][0].as_array_mut().unwrap().pop();
    v["samples"][1]["paths"][1].as_array_mut().unwrap().pop();
    v["samples"][1]["paths"][2].as_array_mut().unwrap().pop();
    v["samples"][1]["backbone"].as_array_mut().unwrap().pop();
    std::fs::write(d.join("ragged.json"), v.to_string()).unwrap();
    let o = softkin(&["convert", "ragged.json", "r.npz"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o)
            .1
            .contains("sample 1 (\"case-0002\") differs from sample 0"),
        "{:?}",
        text(&o)
    );
    assert!(!d.join("r.npz").exists());
}

#[test]
fn a_sweep_beyond_the_memory_is_refused_before_solving() {
    let dir = tempfile::tempdir().unwrap();
    let o = softkin(
        &[
            "simulate", "--cases", "10000000", "--points", "1000", "--output", "big.json",
        ],
        dir.path(),
    );
    if std::fs::read_to_string("/proc/meminfo").is_err() {
        return; // the check needs Linux's MemAvailable
    }
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    assert!(
        text(&o).1.contains("would need about 5600.0 GB"),
        "{:?}",
        text(&o)
    );
    assert!(!dir.path().join("big.json").exists());
}

#[test]
fn a_dataset_larger_than_the_memory_is_refused_before_reading() {
    if std::fs::read_to_string("/proc/meminfo").is_err() {
        return; // the check needs Linux's MemAvailable
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Sparse files of 1 TB: their size is on record, their bytes take no disk.
    let sparse = |name: &str| {
        let f = std::fs::File::create(d.join(name)).unwrap();
        f.set_len(1 << 40).unwrap();
    };
    sparse("big.json");
    sparse("big.npz");
    std::fs::create_dir(d.join("csv")).unwrap();
    std::fs::write(d.join("csv/samples.csv"), "id\n").unwrap();
    sparse("csv/points.csv");
    for (input, form, need) in [
        ("big.json", "as JSON", "2199.0 GB"),
        ("big.npz", "as NPZ", "5497.6 GB"),
        ("csv", "as CSV", "2748.8 GB"),
    ] {
        let o = softkin(&["fit", input, "--model", "pcc", "-o", "f.json"], d);
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains(&format!("{input}: the dataset is 1099.5 GB {form}"))
                && err.contains(&format!("reading it needs about {need}"))
                && err.contains("split it"),
            "{err}"
        );
        assert!(!err.contains("memory allocation failed"), "{err}");
    }
    assert!(!d.join("f.json").exists());
}

#[test]
fn units_in_any_case_id_prefixes_and_the_new_flag_names() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = |args: &[&str]| {
        let o = softkin(args, d);
        assert!(o.status.success(), "{args:?}: {:?}", text(&o));
        o
    };
    let pressure = |file: &str| -> f64 {
        let v: Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(file)).unwrap()).unwrap();
        v["samples"][0]["pressure"][0].as_f64().unwrap()
    };
    for (given, pa) in [
        ("23KPA", 23_000.0),
        ("230MBar", 23_000.0),
        ("0.023MPa", 23_000.0),
        ("1psi", 6_894.757_293_168_361),
    ] {
        run(&[
            "simulate",
            "--pressure",
            &format!("{given},0,0"),
            "--output",
            "u.json",
        ]);
        assert!((pressure("u.json") - pa).abs() < 1e-9 * pa, "{given}");
    }
    expect_exit_2(
        d,
        &["simulate", "--pressure", "1mpa,0,0", "--output", "u.json"],
        &["`MPa`"],
    );
    // Sweeps with their own ids, and a warning for identical cases.
    let o = run(&[
        "simulate",
        "--grid",
        "2",
        "--pressure",
        "0,0,0.2bar",
        "--id-prefix",
        "held",
        "--output",
        "g.json",
    ]);
    assert!(
        text(&o).1.contains("only 2 distinct pressure sets"),
        "{:?}",
        text(&o)
    );
    let g: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("g.json")).unwrap()).unwrap();
    assert_eq!(g["samples"][7]["id"], "held-0008");
    // --representation/--dataset, with --model/--input still working.
    run(&[
        "fit",
        "--representation",
        "pcc",
        "--dataset",
        "g.json",
        "--output",
        "a.json",
    ]);
    run(&[
        "fit", "--model", "pcc", "--input", "g.json", "--output", "b.json",
    ]);
    let fits = |f: &str| -> Value {
        serde_json::from_str::<Value>(&std::fs::read_to_string(d.join(f)).unwrap()).unwrap()
            ["samples"]
            .clone()
    };
    assert_eq!(fits("a.json"), fits("b.json"));
}

#[test]
fn train_all_writes_one_model_per_representation() {
    let dir = tempfile::tempdir().unwrap();
    let o = softkin(
        &[
            "simulate", "--cases", "20", "--seed", "6", "--points", "15", "--output", "t.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let o = softkin(
        &[
            "train",
            "--dataset",
            "t.json",
            "--representation",
            "all",
            "--hidden",
            "8",
            "--epochs",
            "3",
            "--output",
            "m",
        ],
        dir.path(),
    );
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}{err}");
    assert!(
        !dir.path().join("m").exists(),
        "no model under the bare name"
    );
    for model in ["pcc", "epcc", "hermite"] {
        let folder = dir.path().join(format!("m-{model}"));
        let meta: Value =
            serde_json::from_str(&std::fs::read_to_string(folder.join("model.json")).unwrap())
                .unwrap();
        assert_eq!(meta["representation"], model, "{meta}");
        // The weights get the mode of every other file written (not safetensors' private 0600).
        use std::os::unix::fs::PermissionsExt;
        let mode = |f: &str| {
            std::fs::metadata(folder.join(f))
                .unwrap()
                .permissions()
                .mode()
        };
        assert_eq!(mode("model.safetensors"), mode("model.json"));
        assert!(out.contains(&format!("{model} model: ")), "{out}");
        assert!(out.contains(&format!("→ m-{model}\n")), "{out}");
        // Each one loads and predicts.
        let o = softkin(
            &[
                "predict",
                "--model",
                &format!("m-{model}"),
                "--pressure",
                "100mbar,0,0",
            ],
            dir.path(),
        );
        assert!(o.status.success(), "{model}: {:?}", text(&o));
    }
}

/// A missing model folder is named once, by the library's words (not "cannot load the model m:
/// the model folder m does not exist").
#[test]
fn a_missing_model_folder_is_named_once() {
    let dir = tempfile::tempdir().unwrap();
    let o = softkin(
        &["predict", "--model", "nosuch", "--pressure", "0,0,0"],
        dir.path(),
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("cannot load the model: the model folder nosuch does not exist"),
        "{err}"
    );
    assert_eq!(err.matches("nosuch").count(), 1, "{err}");
}

/// `demo --fea` checks what the FEA needs (gmsh and ccx on PATH, a mesh size that resolves the
/// actuator) before the minutes of simulation, fitting and training, and writes nothing.
#[test]
fn demo_fea_refuses_a_bad_mesh_size_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let o = softkin(
        &["demo", "--fea", "--fea-mesh-size", "1m", "--output", "out"],
        dir.path(),
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "stdout {out}\nstderr {err}");
    assert!(
        err.contains("--fea-mesh-size") || err.contains("--fea needs gmsh"),
        "{err}"
    );
    assert!(out.is_empty(), "{out}");
    // Refused before the output folder is made.
    assert!(!dir.path().join("out").exists());
}

/// `fea --axial-size` takes a length with a unit, like `--mesh-size`.
#[test]
fn implausible_pressures_are_rejected_by_name_and_do_not_widen_the_trained_range() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = softkin(
        &[
            "simulate", "--cases", "30", "--points", "12", "-o", "s.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
    v["samples"][0]["pressure"][0] = json!(1e300);
    v["samples"][1]["pressure"][1] = json!(-5e5);
    std::fs::write(d.join("bad.json"), v.to_string()).unwrap();
    let o = softkin(
        &[
            "train",
            "--dataset",
            "bad.json",
            "--representation",
            "pcc",
            "--epochs",
            "3",
            "-o",
            "m",
        ],
        d,
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("sample 0 (\"case-0001\"): pressure[0] is 1e300 Pa, beyond a plausible")
            && err.contains("sample 1 (\"case-0002\"): pressure[1] is -500000 Pa, below vacuum"),
        "{err}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("m/model.json")).unwrap()).unwrap();
    let max = m["normalisation"]["input_max"][0].as_f64().unwrap();
    assert!(max < 1e5, "the recorded range reaches {max} Pa");
    assert_eq!(
        m["training"]["train_rows"].as_u64().unwrap()
            + m["training"]["validation_rows"].as_u64().unwrap(),
        28
    );
}

#[test]
fn evaluate_warns_when_the_data_is_of_another_design() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for args in [
        &[
            "simulate", "--cases", "30", "--points", "12", "-o", "own.json",
        ][..],
        &[
            "simulate",
            "--design",
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../designs/thick-walls.toml"
            ),
            "--cases",
            "4",
            "--points",
            "12",
            "-o",
            "thick.json",
        ],
        &[
            "train",
            "--dataset",
            "own.json",
            "--representation",
            "pcc",
            "--epochs",
            "3",
            "-o",
            "m",
        ],
    ] {
        let o = softkin(args, d);
        assert!(o.status.success(), "{args:?}: {:?}", text(&o));
    }
    let o = softkin(&["evaluate", "--model", "m", "--dataset", "own.json"], d);
    assert!(o.status.success());
    assert!(!text(&o).1.contains("another design"), "{:?}", text(&o));
    let o = softkin(&["evaluate", "--model", "m", "--dataset", "thick.json"], d);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(
        text(&o)
            .1
            .contains("warning: m was trained on a design with hash")
            && text(&o).1.contains("thick.json is of another design"),
        "{:?}",
        text(&o)
    );
}

#[test]
fn fea_time_limits_are_refused_by_name_before_any_folder_is_made() {
    let dir = tempfile::tempdir().unwrap();
    for (flag, v) in [
        ("--timeout", "0"),
        ("--timeout", "-1"),
        ("--timeout", "NaN"),
        ("--timeout", "4e7"),
        ("--stall-timeout", "1e300"),
    ] {
        let arg = format!("{flag}={v}");
        let err = expect_exit_2(
            dir.path(),
            &["fea", "--pressure", "1kPa,0,0", &arg, "--campaign", "camp"],
            &[flag, "a year at most"],
        );
        assert!(!err.contains("0000000000"), "a number in 300 digits: {err}");
        assert!(!dir.path().join("camp").exists(), "{arg}");
    }
}

#[test]
fn fea_axial_size_takes_units_like_the_mesh_size() {
    let dir = tempfile::tempdir().unwrap();
    let o = softkin(
        &["fea", "--axial-size", "8 furlongs", "--campaign", "c"],
        dir.path(),
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "stdout {out}\nstderr {err}");
    assert!(
        err.contains("is not a length") && err.contains("8mm"),
        "{err}"
    );
    assert!(!dir.path().join("c").exists(), "nothing written");
    // With a unit the option is accepted (the run then stops on what comes next: here a
    // mesh of no design file).
    let o = softkin(
        &[
            "fea",
            "--axial-size",
            "8mm",
            "--design",
            "missing.toml",
            "--campaign",
            "c",
        ],
        dir.path(),
    );
    let (_, err) = text(&o);
    assert!(!err.contains("--axial-size"), "{err}");
    assert!(err.contains("missing.toml"), "{err}");
}

#[test]
fn train_refuses_one_shape_under_every_input_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    // 20 samples that are all the same arc, whatever their pressures say.
    let samples: Vec<Value> = (0..20)
        .map(|i| {
            let mut s = good_sample(&format!("s{i}"), 4.0);
            s["pressure"] = json!([
                1000.0 * i as f64,
                500.0 * (i % 7) as f64,
                300.0 * (i % 3) as f64
            ]);
            s
        })
        .collect();
    std::fs::write(dir.path().join("same.json"), dataset(samples)).unwrap();
    expect_exit_2(
        dir.path(),
        &[
            "train",
            "--dataset",
            "same.json",
            "--representation",
            "hermite",
            "--output",
            "m",
        ],
        &["every one of the 8 targets", "nothing to learn"],
    );
    assert!(!dir.path().join("m").exists(), "nothing is written");
}

/// The campaign options of the `fea slurm` tests (a small Latin hypercube of the test design).
const SLURM_CAMPAIGN: &[&str] = &[
    "fea",
    "slurm",
    "--design",
    THICK_WALLS,
    "--mesh-size",
    "0.010",
    "--cases",
    "4",
    "--campaign",
    "camp",
];

#[test]
fn fea_slurm_refuses_bad_options_naming_the_flag_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let bad: &[(&[&str], &str)] = &[
        (&["--tasks", "0"], "--tasks: 0 array tasks"),
        (&["--tasks", "5"], "--tasks: 5 tasks for 4 case(s)"),
        (
            &["--tasks", "2", "--time", "2h"],
            "--time: `2h` is not a Slurm time",
        ),
        (
            &["--tasks", "2", "--time", "0"],
            "--time: 0 s is not a time limit",
        ),
        (
            &["--tasks", "2", "--cpus-per-task", "0"],
            "--cpus-per-task: 0 CPUs",
        ),
        (
            &["--tasks", "2", "--jobs", "2"],
            "--jobs: 2 cases at a time in a task of 1 CPU",
        ),
        (
            &["--tasks", "2", "--partition", "a b"],
            "--partition: `a b`",
        ),
        (
            &["--tasks", "2", "--sbatch=--array=0-9"],
            "--sbatch: `--array=0-9`",
        ),
        (
            &["--tasks", "2", "--sbatch", "mem=4G"],
            "--sbatch: `mem=4G` is not an sbatch option",
        ),
        (
            &["--tasks", "2", "--shard", "0/2"],
            "--shard: the array's tasks share",
        ),
        (
            &["--tasks", "2", "--threads", "4"],
            "--threads: each array task's",
        ),
        (
            &["--tasks", "2", "--softkin", "no-such-binary"],
            "--softkin: ",
        ),
    ];
    for (extra, needle) in bad {
        let mut args = SLURM_CAMPAIGN.to_vec();
        args.extend_from_slice(extra);
        expect_exit_2(dir.path(), &args, &[needle]);
        assert!(
            !dir.path().join("camp").exists(),
            "{extra:?} wrote the folder"
        );
    }
    // An existing folder of another campaign is refused and kept as it was.
    let mut args = SLURM_CAMPAIGN.to_vec();
    args.extend_from_slice(&["--tasks", "2"]);
    let o = softkin(&args, dir.path());
    assert!(o.status.success(), "{:?}", text(&o));
    let array = std::fs::read_to_string(dir.path().join("camp/slurm/array.sbatch")).unwrap();
    let mut other = args.clone();
    other.extend_from_slice(&["--seed", "9", "--time", "90"]);
    expect_exit_2(dir.path(), &other, &["the folder holds another campaign"]);
    assert_eq!(
        std::fs::read_to_string(dir.path().join("camp/slurm/array.sbatch")).unwrap(),
        array
    );
}

#[test]
fn fea_slurm_writes_the_campaign_and_its_jobs_and_says_how_to_submit() {
    let dir = tempfile::tempdir().unwrap();
    let mut args = SLURM_CAMPAIGN.to_vec();
    args.extend_from_slice(&[
        "--tasks",
        "2",
        "--cpus-per-task",
        "4",
        "--jobs",
        "2",
        "--time",
        "1-12",
        "--partition",
        "long",
        "--sbatch=--account=proj",
        "--timeout",
        "3600",
    ]);
    let o = softkin(&args, dir.path());
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out} {err}");
    let camp = dir.path().canonicalize().unwrap().join("camp");
    assert!(
        out.contains("4 case(s), 4 to solve by 2 array task(s) of 4 CPU(s)"),
        "{out}"
    );
    assert!(
        out.contains(&format!("submit with: {}/slurm/submit.sh", camp.display())),
        "{out}"
    );
    assert!(camp.join("campaign.json").exists());
    let array = std::fs::read_to_string(camp.join("slurm/array.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=0-1\n",
        "#SBATCH --cpus-per-task=4\n",
        "#SBATCH --time=1-12:00:00\n",
        "#SBATCH --partition=long\n",
        "#SBATCH --account=proj\n",
        "threads=$(( ${SLURM_CPUS_PER_TASK:-4} / 2 ))\n",
    ] {
        assert!(array.contains(line), "{line:?} not in\n{array}");
    }
    // The running binary, by its absolute path, resumes the folder as it was created.
    let exe = Path::new(env!("CARGO_BIN_EXE_softkin"))
        .canonicalize()
        .unwrap();
    assert!(
        array.contains(&format!(
            "exec '{}' fea --campaign '{}' --jobs 2 --threads \"$threads\" --wait-locked \
             --timeout 3600\n",
            exe.display(),
            camp.display()
        )),
        "{array}"
    );
    let collect = std::fs::read_to_string(camp.join("slurm/collect.sbatch")).unwrap();
    assert!(
        collect.contains(&format!("--output '{}.json'", camp.display())),
        "{collect}"
    );
    // The folder alone resumes; a design or mesh option without the load is refused.
    expect_exit_2(
        dir.path(),
        &["fea", "--campaign", "camp", "--mesh-size", "0.008"],
        &["--mesh-size without a load"],
    );
    expect_exit_2(
        dir.path(),
        &["fea", "--campaign", "camp", "--threads", "0"],
        &["--threads: 0 threads"],
    );
}
