//! `softkin calibrate` end to end: rod data made with known terms is calibrated back, the
//! held-out split of the dataset is honoured, and bad datasets are refused with exit status 2,
//! nothing written.

use serde_json::Value;
use std::path::Path;
use std::process::Output;

mod common;
use common::softkin;

fn ok(o: &Output) -> String {
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "stdout {out}\nstderr {}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

fn refused(o: &Output) -> String {
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const TRUTH: &str = "\n[calibration]\nbending_stiffness = 0.8\naxial_stiffness = 1.2\n\
                     chamber_force = 1.15\nchamber_force_growth = 2.0\n\
                     chamber_force_coupling = 0.6\n";

/// d.toml (the thick-walled design), truth.toml (it with known terms) and data.json: rod solves of
/// the truth with and without gravity, the solve `case-0003` held out.
fn setup(dir: &Path) {
    let design = softkin_sim::THICK_WALLS_TOML;
    std::fs::write(dir.join("d.toml"), design).unwrap();
    std::fs::write(dir.join("truth.toml"), format!("{design}{TRUTH}")).unwrap();
    for (out, seed, gravity) in [("a.json", "1", None), ("b.json", "2", Some("0,-9.81,0"))] {
        let mut args = vec![
            "simulate",
            "--design",
            "truth.toml",
            "--cases",
            "8",
            "--seed",
            seed,
            "--output",
            out,
        ];
        if let Some(g) = gravity {
            args.extend(["--gravity", g]);
        }
        ok(&softkin(&args, dir));
    }
    let read = |f: &str| -> Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join(f)).unwrap()).unwrap()
    };
    let mut a = read("a.json");
    let b = read("b.json");
    let samples = a["samples"].as_array_mut().unwrap();
    for s in b["samples"].as_array().unwrap() {
        let mut s = s.clone();
        s["id"] = Value::from(s["id"].as_str().unwrap().replace("case", "grav"));
        samples.push(s);
    }
    a["source"]["holdout"] = serde_json::json!(["case-0003", "grav-0006"]);
    // The rod solves of the truth stand in for an FEA campaign (calibrate takes only those).
    std::fs::write(dir.join("rod.json"), a.to_string()).unwrap();
    a["source"]["kind"] = Value::from("fea");
    std::fs::write(dir.join("data.json"), a.to_string()).unwrap();
}

#[test]
fn calibrate_recovers_the_terms_and_reports_the_held_out_solves() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let out = ok(&softkin(
        &[
            "calibrate",
            "--design",
            "d.toml",
            "--fea",
            "data.json",
            "--output",
            "cal.toml",
        ],
        dir.path(),
    ));
    assert!(
        out.contains("14 samples of 14 solves (2 held out)"),
        "{out}"
    );
    let cal = softkin_sim::Design::from_toml_str(
        &std::fs::read_to_string(dir.path().join("cal.toml")).unwrap(),
    )
    .unwrap();
    let t = cal.calibration.expect("the output has [calibration]");
    for (got, want) in [
        (t.bending_stiffness, 0.8),
        (t.axial_stiffness, 1.2),
        (t.chamber_force, 1.15),
        (t.chamber_force_growth, 2.0),
        (t.chamber_force_coupling, 0.6),
    ] {
        assert!((got - want).abs() < 1e-5 * want, "{got} against {want}");
    }
    let p = t.provenance.expect("provenance is recorded");
    assert_eq!((p.samples, p.solves, p.held_out_solves), (14, 14, 2));
    // Calibrating the calibrated design again replaces its table, heading and all.
    ok(&softkin(
        &[
            "calibrate",
            "--design",
            "cal.toml",
            "--fea",
            "data.json",
            "--output",
            "again.toml",
            "--report",
            "again.report.json",
        ],
        dir.path(),
    ));
    let again = std::fs::read_to_string(dir.path().join("again.toml")).unwrap();
    for needle in [
        "[calibration]",
        "[calibration.provenance]",
        "by `softkin calibrate`",
    ] {
        assert_eq!(again.matches(needle).count(), 1, "{needle} in:\n{again}");
    }
    assert_eq!(p.dataset, "data.json");
    assert!(p.dataset_hash.starts_with("fnv1a64:"));
    assert!(p.tip_error_max.unwrap() < 1e-7, "{p:?}");
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("cal.report.json")).unwrap())
            .unwrap();
    assert_eq!(report["format"], "softkin-calibration-report");
    let rows = report["samples"].as_array().unwrap();
    assert_eq!(rows.len(), 16);
    let held: Vec<&str> = rows
        .iter()
        .filter(|r| r["split"] == "held_out")
        .map(|r| r["id"].as_str().unwrap())
        .collect();
    assert_eq!(held, ["case-0003", "grav-0006"]);
    let before = report["summary"]["held_out"]["uncalibrated"]["tip_error_mean"]
        .as_f64()
        .unwrap();
    assert!(
        before > 0.01,
        "the uncalibrated rod is off by {before} of L"
    );
    // The calibrated design simulates with its terms: it reproduces the truth.
    ok(&softkin(
        &[
            "simulate",
            "--design",
            "cal.toml",
            "--pressure",
            "200mbar,0,0",
            "--output",
            "c.json",
        ],
        dir.path(),
    ));
    ok(&softkin(
        &[
            "simulate",
            "--design",
            "truth.toml",
            "--pressure",
            "200mbar,0,0",
            "--output",
            "t.json",
        ],
        dir.path(),
    ));
    let tip = |f: &str| -> Vec<f64> {
        let v: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join(f)).unwrap()).unwrap();
        v["samples"][0]["backbone"]
            .as_array()
            .unwrap()
            .last()
            .unwrap()
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let (c, t) = (tip("c.json"), tip("t.json"));
    let d = c
        .iter()
        .zip(&t)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(d < 1e-8, "calibrated tip {c:?} against {t:?}");
}

#[test]
fn bad_datasets_are_refused_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let run = |fea: &str, design: &str| {
        softkin(
            &[
                "calibrate",
                "--design",
                design,
                "--fea",
                fea,
                "--output",
                "cal.toml",
            ],
            dir.path(),
        )
    };
    // Another design.
    let other = softkin_sim::THICK_WALLS_TOML.replace("length = 0.100", "length = 0.120");
    assert_ne!(other, softkin_sim::THICK_WALLS_TOML);
    std::fs::write(dir.path().join("other.toml"), other).unwrap();
    let e = refused(&run("data.json", "other.toml"));
    assert!(e.contains("another design"), "{e}");
    // A rod dataset, and FEA without gravity (the terms cannot be told apart).
    let e = refused(&run("rod.json", "d.toml"));
    assert!(
        e.contains("rod.json is not an FEA dataset (its source.kind is `simulate`)"),
        "{e}"
    );
    let mut no_gravity: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("data.json")).unwrap())
            .unwrap();
    no_gravity["samples"]
        .as_array_mut()
        .unwrap()
        .retain(|s| s["id"].as_str().unwrap().starts_with("case"));
    no_gravity["source"]["holdout"] = serde_json::json!(["case-0003"]);
    std::fs::write(dir.path().join("flat.json"), no_gravity.to_string()).unwrap();
    let e = refused(&run("flat.json", "d.toml"));
    assert!(e.contains("no sample has gravity"), "{e}");
    // A failed case, a missing one, a held-out solve that is not there, no design hash.
    let base: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("data.json")).unwrap())
            .unwrap();
    let variant = |name: &str, edit: &dyn Fn(&mut Value)| {
        let mut v = base.clone();
        edit(&mut v);
        std::fs::write(dir.path().join(name), v.to_string()).unwrap();
    };
    variant("failed.json", &|v| {
        v["failed"] = serde_json::json!([{ "id": "case-0009", "pressure": [1.0, 2.0, 3.0],
            "gravity": [0.0, 0.0, 0.0], "reason": "failed: ccx stopped" }]);
    });
    let e = refused(&run("failed.json", "d.toml"));
    assert!(
        e.contains("case-0009") && e.contains("did not finish"),
        "{e}"
    );
    variant("unfinished.json", &|v| {
        v["source"]["unfinished"] = serde_json::json!(["case-0011"]);
    });
    let e = refused(&run("unfinished.json", "d.toml"));
    assert!(e.contains("case-0011") && e.contains("missing"), "{e}");
    variant("holdout.json", &|v| {
        v["source"]["holdout"] = serde_json::json!(["case-0042"]);
    });
    let e = refused(&run("holdout.json", "d.toml"));
    assert!(e.contains("case-0042"), "{e}");
    // --partial calibrates on what finished: the failed solve's every sample left out, the
    // unfinished and the held-out solve without samples said on stderr.
    variant("partial.json", &|v| {
        v["failed"] = serde_json::json!([{ "id": "case-0005", "pressure": [1.0, 2.0, 3.0],
            "gravity": [0.0, 0.0, 0.0], "reason": "failed: ccx stopped" }]);
        v["source"]["unfinished"] = serde_json::json!(["case-0011"]);
        v["source"]["holdout"] = serde_json::json!(["case-0003", "case-0042"]);
    });
    let o = softkin(
        &[
            "calibrate",
            "--partial",
            "--design",
            "d.toml",
            "--fea",
            "partial.json",
            "--output",
            "partial.toml",
        ],
        dir.path(),
    );
    let out = ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        out.contains("14 samples of 14 solves (1 held out)"),
        "{out}"
    );
    assert!(
        err.contains("left out 1 failed solve(s): case-0005")
            && err.contains("1 case(s) were not finished")
            && err.contains("held-out solve(s) without samples skipped: case-0042"),
        "{err}"
    );
    std::fs::remove_file(dir.path().join("partial.toml")).unwrap();
    std::fs::remove_file(dir.path().join("partial.report.json")).unwrap();
    variant("nohash.json", &|v| {
        v["source"].as_object_mut().unwrap().remove("design_hash");
    });
    let e = refused(&run("nohash.json", "d.toml"));
    assert!(e.contains("design_hash"), "{e}");
    // A sample that is not valid (a path point that is not a number) is named.
    variant("bad.json", &|v| {
        v["samples"][2]["paths"][0][5] = serde_json::json!(["x", 0.0, 0.0]);
    });
    let e = refused(&run("bad.json", "d.toml"));
    assert!(e.contains("case-0003"), "{e}");
    // Too few solves to determine the terms.
    variant("few.json", &|v| {
        let s = v["samples"].as_array_mut().unwrap();
        s.retain(|x| x["id"].as_str().unwrap().starts_with("grav"));
        s.truncate(1);
        v["source"]["holdout"] = Value::Null;
    });
    let e = refused(&run("few.json", "d.toml"));
    assert!(e.contains("too few cases"), "{e}");
    // The output may not overwrite an input.
    let e = refused(&softkin(
        &[
            "calibrate",
            "--design",
            "d.toml",
            "--fea",
            "data.json",
            "--output",
            "d.toml",
        ],
        dir.path(),
    ));
    assert!(e.contains("input"), "{e}");
    assert!(!dir.path().join("cal.toml").exists());
    assert!(!dir.path().join("cal.report.json").exists());
}

#[test]
fn fea_collect_exits_3_on_a_partial_campaign_and_writes_the_holdout() {
    let dir = tempfile::tempdir().unwrap();
    let design = softkin_sim::default_design();
    let cases: Vec<softkin_fea::LoadCase> = (0..4)
        .map(|i| softkin_fea::LoadCase::pressures(vec![1e3 * i as f64, 0.0, 0.0]))
        .collect();
    softkin_fea::Campaign::create_or_resume(
        &dir.path().join("camp"),
        &design,
        &softkin_fea::MeshSettings::from_design(&design, 3),
        &softkin_fea::FeaOptions::default(),
        &cases,
    )
    .unwrap();
    let collect = |extra: &[&str]| {
        let mut args = vec!["fea", "collect", "--campaign", "camp", "--output", "d.json"];
        args.extend(extra);
        softkin(&args, dir.path())
    };
    let o = collect(&["--holdout-every", "2"]);
    assert_eq!(o.status.code(), Some(3), "{o:?}");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("0 done") && out.contains("4 pending"), "{out}");
    let d: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("d.json")).unwrap()).unwrap();
    assert_eq!(
        d["source"]["holdout"],
        serde_json::json!(["case-0002", "case-0004"])
    );
    assert_eq!(d["source"]["counts"]["pending"], 4);
    let o = collect(&["--partial"]);
    assert!(o.status.success(), "{o:?}");
}
