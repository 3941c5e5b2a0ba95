//! `softkin ik` on a model trained from the built-in simulator: a predicted tip is reached at
//! the pressures that made it, a trajectory with a bad row, an unreachable target, bad input;
//! and `evaluate`'s warning when the test samples are the training samples.

use serde_json::Value;
use std::path::Path;

mod common;
use common::{softkin, text};

/// A hermite model of 120 simulated cases up to 200 mbar under gravity −y.
fn trained(dir: &Path) {
    for args in [
        &[
            "simulate",
            "--cases",
            "120",
            "--seed",
            "3",
            "--pressure",
            "200mbar,200mbar,200mbar",
            "--gravity",
            "0,-9.81,0",
            "--points",
            "20",
            "-o",
            "train.json",
        ][..],
        &[
            "train",
            "--dataset",
            "train.json",
            "--representation",
            "hermite",
            "--epochs",
            "200",
            "--output",
            "model",
        ],
    ] {
        let o = softkin(args, dir);
        assert!(o.status.success(), "{args:?}: {:?}", text(&o));
    }
}

#[test]
fn ik_reaches_a_predicted_tip_and_reports_trajectories_and_unreachable_targets() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    trained(d);
    let pressure = [12_000.0, 8_000.0, 10_000.0];
    let o = softkin(
        &[
            "predict",
            "--model",
            "model",
            "--pressure",
            "120mbar,80mbar,100mbar",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let prediction: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("prediction.json")).unwrap()).unwrap();
    let frame = &prediction["tip_frame"];
    let tip: Vec<f64> = (12..15).map(|i| frame[i].as_f64().unwrap()).collect();
    let target = format!("{},{},{}", tip[0], tip[1], tip[2]);

    // One target, JSON on stdout: reached at the pressures that made it.
    let o = softkin(&["ik", "--model", "model", "--target", &target], d);
    assert!(o.status.success(), "{:?}", text(&o));
    let out: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(out["format"], "softkin-ik");
    assert_eq!(out["representation"], "hermite");
    let r = &out["results"][0];
    assert_eq!(r["reached"], true, "{r}");
    assert!(r["error"].as_f64().unwrap() <= 1e-6);
    for (k, p) in pressure.iter().enumerate() {
        let found = r["pressure"][k].as_f64().unwrap();
        // ik stops within 1 µm of the target, and the tip moves ~0.3 µm per Pa here: a few Pa
        // (found: within 0.01 Pa).
        assert!((found - p).abs() < 10.0, "p{k}: {found} Pa against {p} Pa");
    }

    // Re-simulated, as CSV: the true error is the learned model's, well under a millimetre.
    let o = softkin(
        &[
            "ik", "--model", "model", "--target", &target, "--verify", "-o", "one.csv",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(
        text(&o).0.contains("re-simulated with the rod model"),
        "{:?}",
        text(&o)
    );
    let csv = std::fs::read_to_string(d.join("one.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 2, "{csv}");
    let head: Vec<&str> = lines[0].split(',').collect();
    let row: Vec<&str> = lines[1].split(',').collect();
    let col = |name: &str| row[head.iter().position(|h| *h == name).unwrap()];
    assert_eq!(col("reached"), "true");
    let true_error: f64 = col("true_position_error").parse().unwrap();
    // 0.03 mm here; 0.2 mm leaves room for another platform's training arithmetic.
    assert!(true_error > 0.0 && true_error < 2e-4, "{true_error}");

    // A trajectory with a malformed row: the good rows solved and written, exit 2.
    let rows: Vec<String> = (0..4)
        .map(|i| format!("{},{},{}", tip[0] + 2e-4 * i as f64, tip[1], tip[2]))
        .collect();
    let file = format!(
        "x,y,z\n{}\n{}\n0.1,oops,0.1\n{}\n{}\n",
        rows[0], rows[1], rows[2], rows[3]
    );
    std::fs::write(d.join("targets.csv"), file).unwrap();
    let o = softkin(
        &[
            "ik",
            "--model",
            "model",
            "--targets",
            "targets.csv",
            "-o",
            "path.json",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    assert!(
        text(&o).1.contains("targets.csv:4: y = \"oops\""),
        "{:?}",
        text(&o)
    );
    let out: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("path.json")).unwrap()).unwrap();
    let results = out["results"].as_array().unwrap();
    assert_eq!(results.len(), 5);
    assert_eq!(out["summary"]["reached"], 4);
    assert_eq!(out["summary"]["bad_rows"], 1);
    assert_eq!(results[2]["line"], 4);
    assert!(results[2]["failure"].as_str().unwrap().contains("oops"));
    assert!(results[3]["starts"] == 1, "warm-started: {}", results[3]);

    // A spreadsheet's file: byte-order mark, CRLF, a quoted id with a comma, tangent columns,
    // a trailing comma, a comment; CSV out: every row has the header's columns, a failed row too.
    let t = format!(
        "\u{feff}id,x,y,z,tx,ty,tz\r\n# a comment\r\n\"a, first\",{},{},{},0,0,1,\r\nb,{},{},{},0,0,0\r\n",
        tip[0], tip[1], tip[2], tip[0], tip[1], tip[2]
    );
    std::fs::write(d.join("sheet.csv"), t).unwrap();
    let o = softkin(
        &[
            "ik",
            "--model",
            "model",
            "--targets",
            "sheet.csv",
            "--verify",
            "-o",
            "sheet-out.csv",
        ],
        d,
    );
    // Row b's tangent has no direction: a bad row, exit 2; row "a, first" still solved.
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    assert!(text(&o).1.contains("sheet.csv:4"), "{:?}", text(&o));
    let out = std::fs::read_to_string(d.join("sheet-out.csv")).unwrap();
    let mut reader = csv::ReaderBuilder::new().from_reader(out.as_bytes());
    let head = reader.headers().unwrap().clone();
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 2, "{out}");
    let col = |r: &csv::StringRecord, name: &str| {
        r[head.iter().position(|h| h == name).unwrap()].to_string()
    };
    assert_eq!(col(&rows[0], "id"), "a, first");
    assert_eq!(col(&rows[0], "line"), "3");
    assert!(!col(&rows[0], "true_position_error").is_empty());
    assert!(col(&rows[0], "tangent_error_deg").parse::<f64>().unwrap() >= 0.0);
    assert_eq!(col(&rows[1], "reached"), "false");
    assert!(col(&rows[1], "failure").contains("no direction"), "{out}");
    assert!(rows.iter().all(|r| r.len() == head.len()));
    assert!(col(&rows[0], "starts").parse::<usize>().unwrap() >= 1);
    assert_eq!(col(&rows[0], "target_tz"), "1");
    assert_eq!(
        (col(&rows[1], "starts"), col(&rows[1], "tip_x")),
        (String::new(), String::new())
    );
    std::fs::write(d.join("twice.csv"), "x,y,z,x\n0,0,0.1,0\n").unwrap();
    let o = softkin(&["ik", "--model", "model", "--targets", "twice.csv"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("appears twice"), "{:?}", text(&o));

    // The trajectory's figure (the bad row left out); a file of another kind is refused.
    let o = softkin(
        &["plot", "ik", "--results", "path.json", "-o", "path.svg"],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let svg = std::fs::read_to_string(d.join("path.svg")).unwrap();
    assert!(svg.contains("inverse kinematics: model") && svg.contains("pressure found"));
    let o = softkin(&["plot", "ik", "--results", "train.json", "-o", "x.svg"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).1.contains("not a softkin-ik file"),
        "{:?}",
        text(&o)
    );

    // 5 cm beside the actuator: not reached, the closest pose written, exit 3.
    let o = softkin(
        &[
            "ik",
            "--model",
            "model",
            "--target",
            "5cm,0,9cm",
            "-o",
            "far.json",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(3), "{:?}", text(&o));
    let out: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("far.json")).unwrap()).unwrap();
    assert_eq!(out["results"][0]["reached"], false);
    assert!(!out["results"][0]["at_bound"].as_array().unwrap().is_empty());

    // Bad input: exit 2 with the reason, nothing written.
    for (args, needle) in [
        (&["--target", "1,2"][..], "three finite numbers"),
        (
            &["--target", "0,0,0.1", "--tangent", "0,0,0"],
            "no direction",
        ),
        (
            &["--target", "0,0,0.1", "--max-pressure", "3bar"],
            "outside the training range",
        ),
        (
            &["--target", "0,0,0.1", "--min-pressure", "0,0"],
            "one per chamber",
        ),
        (
            &["--target", "0,0,0.1", "--tolerance", "0"],
            "positive length",
        ),
    ] {
        let mut all = vec!["ik", "--model", "model"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["-o", "bad.json"]);
        let o = softkin(&all, d);
        assert_eq!(o.status.code(), Some(2), "{all:?}: {:?}", text(&o));
        assert!(text(&o).1.contains(needle), "{all:?}: {:?}", text(&o));
        // A bad target is a row error (the file is written with its failure); the others
        // stop before anything is written.
        assert_eq!(
            d.join("bad.json").exists(),
            needle == "no direction",
            "{all:?}"
        );
        let _ = std::fs::remove_file(d.join("bad.json"));
    }
    let o = softkin(
        &[
            "ik",
            "--model",
            "model",
            "--targets",
            "targets.csv",
            "-o",
            "targets.csv",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o)
            .1
            .contains("--output targets.csv would overwrite the --targets file targets.csv"),
        "{:?}",
        text(&o)
    );
    let o = softkin(&["ik", "--model", "model", "--targets", "nope.csv"], d);
    assert_eq!(o.status.code(), Some(2));
    std::fs::write(d.join("header.csv"), "x,y,q\n0,0,0.1\n").unwrap();
    let o = softkin(&["ik", "--model", "model", "--targets", "header.csv"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).1.contains("header.csv:1: unknown column \"q\""),
        "{:?}",
        text(&o)
    );

    // Evaluating on the training data says so; a held-out sweep with its own ids does not.
    let o = softkin(
        &["evaluate", "--model", "model", "--dataset", "train.json"],
        d,
    );
    let err = text(&o).1;
    assert!(err.contains("the training dataset's provenance"), "{err}");
    assert!(err.contains("120 of 120 test samples share ids"), "{err}");
    let o = softkin(
        &[
            "simulate",
            "--cases",
            "10",
            "--seed",
            "4",
            "--pressure",
            "200mbar,200mbar,200mbar",
            "--gravity",
            "0,-9.81,0",
            "--points",
            "20",
            "--id-prefix",
            "test",
            "-o",
            "held.json",
        ],
        d,
    );
    assert!(o.status.success());
    let o = softkin(
        &["evaluate", "--model", "model", "--dataset", "held.json"],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(!text(&o).1.contains("warning"), "{:?}", text(&o));
}
