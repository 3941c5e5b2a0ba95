//! The fault suite: every command that reads a file is given each kind of broken file, and the
//! commands' numeric flags hostile values. A fault is handled cleanly when the command exits
//! with status 2, says `error:` with a reason on stderr, does not panic, and leaves the output
//! file it was asked to write exactly as it was. The table of faults tried and handled per
//! command is printed (`cargo test -p softkin-cli --test faults -- --nocapture`).

use std::collections::BTreeMap;
use std::path::Path;

mod common;
use common::softkin;

fn ok(args: &[&str], dir: &Path) {
    let o = softkin(args, dir);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Good inputs to break: a small dataset, its fits, a model, an IK result, a targets file, a
/// design.
fn setup(d: &Path) {
    ok(
        &[
            "simulate",
            "--cases",
            "12",
            "--seed",
            "3",
            "--pressure",
            "200mbar,200mbar,200mbar",
            "--points",
            "12",
            "-o",
            "data.json",
        ],
        d,
    );
    ok(
        &[
            "fit",
            "data.json",
            "--representation",
            "all",
            "-o",
            "fits.json",
        ],
        d,
    );
    ok(
        &[
            "train",
            "--dataset",
            "data.json",
            "--representation",
            "hermite",
            "--epochs",
            "5",
            "--output",
            "model",
        ],
        d,
    );
    // Reached or not (exit 0 or 3), the results file is written.
    softkin(
        &[
            "ik", "--model", "model", "--target", "0,0,0.1", "-o", "ik.json",
        ],
        d,
    );
    assert!(d.join("ik.json").exists());
    std::fs::write(d.join("targets.csv"), "x,y,z\n0,0,0.1\n").unwrap();
    std::fs::copy(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../designs/bending-actuator.toml"
        ),
        d.join("design.toml"),
    )
    .unwrap();
    std::fs::copy(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../designs/thick-walls.toml"
        ),
        d.join("thick.toml"),
    )
    .unwrap();
    // Designs in wrong units, datasets in millimetres or with absurd pressures, files with
    // values no axis holds.
    let design = std::fs::read_to_string(d.join("design.toml")).unwrap();
    for (name, from, to) in [
        ("units-density.toml", "density = 1070.0", "density = 1.07"),
        (
            "units-range.toml",
            "max_pressure = 22000.0",
            "max_pressure = 0.22",
        ),
        ("units-length.toml", "length = 0.097 ", "length = 0.0001"),
        (
            "units-hoop.toml",
            "hoop_modulus = 2.0e7",
            "hoop_modulus = 1e30",
        ),
        (
            "units-calibration.toml",
            "bending_stiffness = 1.3658843316361389",
            "bending_stiffness = 1e6",
        ),
    ] {
        assert!(design.contains(from), "{from}");
        std::fs::write(d.join(name), design.replacen(from, to, 1)).unwrap();
    }
    let data: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("data.json")).unwrap()).unwrap();
    let variant = |name: &str, edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v = data.clone();
        edit(&mut v);
        std::fs::write(d.join(name), v.to_string()).unwrap();
    };
    variant("units-mm.json", &|v| {
        for s in v["samples"].as_array_mut().unwrap() {
            for path in s["paths"].as_array_mut().unwrap() {
                for p in path.as_array_mut().unwrap() {
                    for c in p.as_array_mut().unwrap() {
                        *c = serde_json::json!(c.as_f64().unwrap() * 1e3);
                    }
                }
            }
        }
    });
    variant("units-vacuum.json", &|v| {
        v["samples"][0]["pressure"][0] = serde_json::json!(-5e5);
    });
    variant("units-huge.json", &|v| {
        v["samples"][0]["pressure"][0] = serde_json::json!(1e300);
    });
    let mut ik: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("ik.json")).unwrap()).unwrap();
    ik["results"][0]["position"] = serde_json::json!([1e308, 0.0, 0.0]);
    std::fs::write(d.join("units-ik.json"), ik.to_string()).unwrap();
    std::fs::create_dir(d.join("units-model")).unwrap();
    for f in ["model.json", "model.safetensors"] {
        std::fs::copy(d.join("model").join(f), d.join("units-model").join(f)).unwrap();
    }
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("model/model.json")).unwrap())
            .unwrap();
    for h in m["training"]["history"].as_array_mut().unwrap() {
        h["train_loss"] = serde_json::json!(1e308);
    }
    std::fs::write(d.join("units-model/model.json"), m.to_string()).unwrap();
    std::fs::write(
        d.join("arm.toml"),
        "[[segments]]\ndesign = \"design.toml\"\n\n[[segments]]\ndesign = \"design.toml\"\n",
    )
    .unwrap();
    // A CSV pair in a folder of its own, a campaign folder's record, and a FIFO.
    std::fs::create_dir(d.join("pair")).unwrap();
    ok(&["convert", "data.json", "pair/samples.csv"], d);
    std::fs::create_dir(d.join("camp")).unwrap();
    std::fs::write(d.join("camp/campaign.json"), "{}").unwrap();
    std::fs::create_dir(d.join("m2")).unwrap();
    std::fs::copy(d.join("data.json"), d.join("m2/model.json")).unwrap();
    let made = std::process::Command::new("mkfifo")
        .arg(d.join("fifo"))
        .status()
        .unwrap();
    assert!(made.success());
}

/// The broken stand-ins for an input file: (name, how it is made).
fn broken_files(d: &Path) -> Vec<(&'static str, String)> {
    let make = |name: &str, bytes: &[u8]| {
        std::fs::write(d.join(name), bytes).unwrap();
        name.to_string()
    };
    std::fs::create_dir_all(d.join("a-folder")).unwrap();
    let json = std::fs::read_to_string(d.join("data.json")).unwrap();
    vec![
        ("missing file", "no-such-file.json".to_string()),
        ("a folder", "a-folder".to_string()),
        ("empty file", make("empty.json", b"")),
        (
            "not UTF-8",
            make("latin1.json", b"{\"format\": \"caf\xe9\"}"),
        ),
        (
            "truncated JSON",
            make("truncated.json", &json.as_bytes()[..json.len() / 2]),
        ),
        ("a NaN token", make("nan.json", with_nan(&json).as_bytes())),
        (
            "JSON of another kind",
            make(
                "other.json",
                b"{\"format\": \"softkin-ik\", \"results\": []}",
            ),
        ),
        ("a JSON array", make("array.json", b"[1, 2, 3]")),
        (
            "binary noise",
            make("noise.json", &[0u8, 159, 146, 150, 255, 1, 2]),
        ),
    ]
}

/// `json` with the first sample's first pressure written `NaN` (which JSON does not have).
fn with_nan(json: &str) -> String {
    let samples = json.find("\"samples\"").expect("a samples list");
    let key = samples
        + json[samples..]
            .find("\"pressure\"")
            .expect("a pressure key");
    let open = key + json[key..].find('[').expect("a pressure list");
    format!("{}NaN, {}", &json[..=open], &json[open + 1..])
}

/// Broken model folders.
fn broken_models(d: &Path) -> Vec<(&'static str, String)> {
    let copy = |name: &str| {
        let dir = d.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["model.json", "model.safetensors"] {
            std::fs::copy(d.join("model").join(f), dir.join(f)).unwrap();
        }
        dir
    };
    std::fs::create_dir_all(d.join("empty-model")).unwrap();
    let no_weights = copy("no-weights");
    std::fs::remove_file(no_weights.join("model.safetensors")).unwrap();
    let bad_json = copy("bad-json");
    std::fs::write(bad_json.join("model.json"), "{ not json").unwrap();
    let flipped = copy("flipped-weights");
    let mut w = std::fs::read(flipped.join("model.safetensors")).unwrap();
    let last = w.len() - 1;
    w[last] ^= 0x55;
    std::fs::write(flipped.join("model.safetensors"), w).unwrap();
    let truncated = copy("truncated-weights");
    let w = std::fs::read(truncated.join("model.safetensors")).unwrap();
    std::fs::write(truncated.join("model.safetensors"), &w[..w.len() / 3]).unwrap();
    vec![
        ("missing folder", "no-such-model".to_string()),
        ("empty folder", "empty-model".to_string()),
        ("no weights file", "no-weights".to_string()),
        ("model.json not JSON", "bad-json".to_string()),
        ("weights changed", "flipped-weights".to_string()),
        ("weights truncated", "truncated-weights".to_string()),
        ("a file, not a folder", "data.json".to_string()),
    ]
}

/// One fault: the command's name, what is broken, the arguments; `out` is the output file the
/// command is asked to write (pre-filled; it must be unchanged).
struct Fault {
    command: &'static str,
    what: String,
    args: Vec<String>,
    out: &'static str,
    /// The broken file or folder, which the message must name.
    names: Option<String>,
}

fn faults(d: &Path) -> Vec<Fault> {
    let mut all = Vec::new();
    let mut add = |command: &'static str, what: String, args: &[&str], out: &'static str| {
        // A broken input file or folder (its name has no `=` or `,` and is not a flag value
        // like a number): the message must name it.
        let names = args
            .iter()
            .find(|a| {
                [
                    "no-such",
                    "a-folder",
                    "empty",
                    "latin1",
                    "truncated",
                    "nan.",
                    "other.",
                    "array.",
                    "noise.",
                    "bad-json",
                    "flipped",
                    "no-weights",
                    "units-",
                ]
                .iter()
                .any(|k| a.starts_with(k))
            })
            .map(|a| a.to_string());
        all.push(Fault {
            command,
            what,
            args: args.iter().map(|s| s.to_string()).collect(),
            out,
            names,
        })
    };
    for (what, f) in broken_files(d) {
        let f = f.as_str();
        add(
            "fit",
            format!("dataset: {what}"),
            &["fit", f, "--representation", "pcc", "-o", "out.json"],
            "out.json",
        );
        add(
            "convert",
            format!("dataset: {what}"),
            &["convert", f, "out.npz"],
            "out.npz",
        );
        add(
            "train",
            format!("dataset: {what}"),
            &[
                "train",
                "--dataset",
                f,
                "--representation",
                "pcc",
                "--epochs",
                "2",
                "-o",
                "out-model",
            ],
            "out-model",
        );
        add(
            "evaluate",
            format!("dataset: {what}"),
            &[
                "evaluate",
                "--model",
                "model",
                "--dataset",
                f,
                "-o",
                "out.json",
            ],
            "out.json",
        );
        add(
            "plot shape",
            format!("dataset: {what}"),
            &[
                "plot",
                "shape",
                "--dataset",
                f,
                "--fits",
                "fits.pcc.json",
                "-o",
                "out.png",
            ],
            "out.png",
        );
        add(
            "plot shape",
            format!("fits: {what}"),
            &[
                "plot",
                "shape",
                "--dataset",
                "data.json",
                "--fits",
                f,
                "-o",
                "out.png",
            ],
            "out.png",
        );
        add(
            "plot errors",
            format!("fits: {what}"),
            &["plot", "errors", "--fits", f, "-o", "out.png"],
            "out.png",
        );
        add(
            "plot ik",
            format!("results: {what}"),
            &["plot", "ik", "--results", f, "-o", "out.png"],
            "out.png",
        );
        add(
            "ik",
            format!("targets: {what}"),
            &["ik", "--model", "model", "--targets", f, "-o", "out.json"],
            "out.json",
        );
        add(
            "simulate",
            format!("design: {what}"),
            &[
                "simulate",
                "--design",
                f,
                "--pressure",
                "1kPa,0,0",
                "-o",
                "out.json",
            ],
            "out.json",
        );
        add(
            "calibrate",
            format!("FEA dataset: {what}"),
            &["calibrate", "--fea", f, "-o", "out.toml"],
            "out.toml",
        );
        // fea reads its design and cases before it looks for gmsh or makes the campaign.
        add(
            "fea",
            format!("design: {what}"),
            &[
                "fea",
                "--design",
                f,
                "--pressure",
                "1kPa,0,0",
                "--campaign",
                "out-campaign",
            ],
            "out-campaign",
        );
        add(
            "fea",
            format!("cases file: {what}"),
            &["fea", "--cases-file", f, "--campaign", "out-campaign"],
            "out-campaign",
        );
        add(
            "fk",
            format!("fits: {what}"),
            &["fk", "--fits", f, "-o", "out.json"],
            "out.json",
        );
    }
    for (what, m) in broken_models(d) {
        let m = m.as_str();
        add(
            "predict",
            format!("model: {what}"),
            &[
                "predict",
                "--model",
                m,
                "--pressure",
                "1kPa,0,0",
                "-o",
                "out.json",
            ],
            "out.json",
        );
        add(
            "evaluate",
            format!("model: {what}"),
            &[
                "evaluate",
                "--model",
                m,
                "--dataset",
                "data.json",
                "-o",
                "out.json",
            ],
            "out.json",
        );
        add(
            "ik",
            format!("model: {what}"),
            &["ik", "--model", m, "--target", "0,0,0.1", "-o", "out.json"],
            "out.json",
        );
        // The training figure reads model.json alone: weights faults do not concern it.
        if !what.starts_with("weights") && what != "no weights file" {
            add(
                "plot training",
                format!("model: {what}"),
                &["plot", "training", "--model", m, "-o", "out.png"],
                "out.png",
            );
        }
    }
    // Hostile numbers and values in flags.
    for (what, args) in [
        (
            "pressure NaN",
            vec!["simulate", "--pressure", "NaN,0,0", "-o", "out.json"],
        ),
        (
            "pressure inf",
            vec!["simulate", "--pressure", "inf,0,0", "-o", "out.json"],
        ),
        (
            "pressure below vacuum",
            vec!["simulate", "--pressure", "-2bar,0,0", "-o", "out.json"],
        ),
        (
            "two pressures for three chambers",
            vec!["simulate", "--pressure", "1kPa,0", "-o", "out.json"],
        ),
        (
            "gravity of two numbers",
            vec![
                "simulate",
                "--pressure",
                "1kPa,0,0",
                "--gravity",
                "0,1",
                "-o",
                "out.json",
            ],
        ),
        (
            "zero points",
            vec![
                "simulate",
                "--pressure",
                "1kPa,0,0",
                "--points",
                "0",
                "-o",
                "out.json",
            ],
        ),
        (
            "one RK4 step",
            vec![
                "simulate",
                "--pressure",
                "1kPa,0,0",
                "--steps",
                "0",
                "-o",
                "out.json",
            ],
        ),
        (
            "zero cases",
            vec!["simulate", "--cases", "0", "-o", "out.json"],
        ),
        (
            "unknown output form",
            vec![
                "simulate",
                "--pressure",
                "1kPa,0,0",
                "-o",
                "out.xyz/none/x.json",
            ],
        ),
    ] {
        add("simulate", what.to_string(), &args, "out.json");
    }
    for (what, args) in [
        (
            "zero epochs",
            vec![
                "train",
                "--dataset",
                "data.json",
                "--representation",
                "pcc",
                "--epochs",
                "0",
                "-o",
                "out-model",
            ],
        ),
        (
            "learning rate NaN",
            vec![
                "train",
                "--dataset",
                "data.json",
                "--representation",
                "pcc",
                "--learning-rate",
                "NaN",
                "-o",
                "out-model",
            ],
        ),
        (
            "validation fraction 1",
            vec![
                "train",
                "--dataset",
                "data.json",
                "--representation",
                "pcc",
                "--validation-fraction",
                "1",
                "-o",
                "out-model",
            ],
        ),
        (
            "hidden width 0",
            vec![
                "train",
                "--dataset",
                "data.json",
                "--representation",
                "pcc",
                "--hidden",
                "0",
                "-o",
                "out-model",
            ],
        ),
        (
            "unknown activation",
            vec![
                "train",
                "--dataset",
                "data.json",
                "--representation",
                "pcc",
                "--activation",
                "sigmoidal",
                "-o",
                "out-model",
            ],
        ),
        (
            "batch size 0",
            vec![
                "train",
                "--dataset",
                "data.json",
                "--representation",
                "pcc",
                "--batch-size",
                "0",
                "-o",
                "out-model",
            ],
        ),
    ] {
        add("train", what.to_string(), &args, "out-model");
    }
    for (what, args) in [
        (
            "pressure NaN",
            vec![
                "predict",
                "--model",
                "model",
                "--pressure",
                "NaN,0,0",
                "-o",
                "out.json",
            ],
        ),
        (
            "two pressures",
            vec![
                "predict",
                "--model",
                "model",
                "--pressure",
                "1kPa,0",
                "-o",
                "out.json",
            ],
        ),
        (
            "inputs for a pressure model",
            vec![
                "predict", "--model", "model", "--inputs", "1,2,3", "-o", "out.json",
            ],
        ),
        (
            "one backbone point",
            vec![
                "predict",
                "--model",
                "model",
                "--pressure",
                "1kPa,0,0",
                "--points",
                "1",
                "-o",
                "out.json",
            ],
        ),
    ] {
        add("predict", what.to_string(), &args, "out.json");
    }
    for (what, args) in [
        (
            "target of two numbers",
            vec![
                "ik", "--model", "model", "--target", "0,0.1", "-o", "out.json",
            ],
        ),
        (
            "target inf",
            vec![
                "ik",
                "--model",
                "model",
                "--target",
                "inf,0,0.1",
                "-o",
                "out.json",
            ],
        ),
        (
            "zero tolerance",
            vec![
                "ik",
                "--model",
                "model",
                "--target",
                "0,0,0.1",
                "--tolerance",
                "0",
                "-o",
                "out.json",
            ],
        ),
        (
            "zero starts",
            vec![
                "ik", "--model", "model", "--target", "0,0,0.1", "--starts", "0", "-o", "out.json",
            ],
        ),
        (
            "box beyond the training range",
            vec![
                "ik",
                "--model",
                "model",
                "--target",
                "0,0,0.1",
                "--max-pressure",
                "5bar",
                "-o",
                "out.json",
            ],
        ),
        (
            "box min above max",
            vec![
                "ik",
                "--model",
                "model",
                "--target",
                "0,0,0.1",
                "--min-pressure",
                "0.5bar",
                "--max-pressure",
                "0.2bar",
                "-o",
                "out.json",
            ],
        ),
        (
            "tangent with a targets file",
            vec![
                "ik",
                "--model",
                "model",
                "--targets",
                "targets.csv",
                "--tangent",
                "0,0,1",
                "-o",
                "out.json",
            ],
        ),
        (
            "output is the targets file",
            vec![
                "ik",
                "--model",
                "model",
                "--targets",
                "targets.csv",
                "-o",
                "targets.csv",
            ],
        ),
    ] {
        add("ik", what.to_string(), &args, "out.json");
    }
    for (what, args) in [
        (
            "plot size 0x0",
            vec![
                "plot",
                "errors",
                "--fits",
                "fits.pcc.json",
                "--size",
                "0x0",
                "-o",
                "out.png",
            ],
        ),
        (
            "figure format .jpg",
            vec!["plot", "errors", "--fits", "fits.pcc.json", "-o", "out.jpg"],
        ),
        (
            "sample not in the dataset",
            vec![
                "plot",
                "shape",
                "--dataset",
                "data.json",
                "--fits",
                "fits.pcc.json",
                "--sample",
                "nope",
                "-o",
                "out.png",
            ],
        ),
        (
            "fits of another dataset",
            vec![
                "plot",
                "shape",
                "--dataset",
                "data.json",
                "--fits",
                "ik.json",
                "-o",
                "out.png",
            ],
        ),
    ] {
        add("plot", what.to_string(), &args, "out.png");
    }
    // Outputs that would destroy another file the user has: each refused before any work,
    // the file as it was.
    for (command, what, args, out) in [
        (
            "simulate",
            "CSV pair into another pair's folder",
            vec!["simulate", "--cases", "2", "-o", "pair/other.csv"],
            "pair/points.csv",
        ),
        (
            "convert",
            "CSV pair over its own input",
            vec!["convert", "pair/samples.csv", "pair"],
            "pair/samples.csv",
        ),
        (
            "convert",
            "JSON over the input's points.csv",
            vec!["convert", "pair/samples.csv", "pair/points.csv"],
            "pair/points.csv",
        ),
        (
            "fea collect",
            "dataset into the campaign's own record",
            vec![
                "fea",
                "collect",
                "--campaign",
                "camp",
                "-o",
                "camp/campaign.json",
            ],
            "camp/campaign.json",
        ),
        (
            "ik",
            "results into the model folder",
            vec![
                "ik",
                "--model",
                "model",
                "--target",
                "0,0,0.1",
                "-o",
                "model/model.json",
            ],
            "model/model.json",
        ),
        (
            "simulate",
            "dataset over its design file",
            vec![
                "simulate",
                "--design",
                "design.toml",
                "--cases",
                "2",
                "-o",
                "design.toml",
            ],
            "design.toml",
        ),
        (
            "simulate",
            "dataset over a robot segment's design file",
            vec![
                "simulate",
                "--robot",
                "arm.toml",
                "--cases",
                "2",
                "-o",
                "design.toml",
            ],
            "design.toml",
        ),
        (
            "train",
            "model folder over its dataset (m2/model.json)",
            vec![
                "train",
                "--dataset",
                "m2/model.json",
                "--representation",
                "pcc",
                "--epochs",
                "2",
                "-o",
                "m2",
            ],
            "m2/model.json",
        ),
        (
            "train",
            "model onto a file",
            vec![
                "train",
                "--dataset",
                "data.json",
                "--representation",
                "pcc",
                "--epochs",
                "2",
                "-o",
                "fits.pcc.json",
            ],
            "fits.pcc.json",
        ),
        (
            "fit",
            "fits onto a folder",
            vec![
                "fit",
                "data.json",
                "--representation",
                "pcc",
                "-o",
                "out-model",
            ],
            "out-model",
        ),
        (
            "fit",
            "fits into a FIFO",
            vec!["fit", "data.json", "--representation", "pcc", "-o", "fifo"],
            "fifo",
        ),
        (
            "plot",
            "figure into the model folder",
            vec![
                "plot",
                "training",
                "--model",
                "model",
                "-o",
                "model/weights.safetensors",
            ],
            "model/weights.safetensors",
        ),
        (
            "ik",
            "--verify on another design than the model's",
            vec![
                "ik",
                "--model",
                "model",
                "--target",
                "0,0,0.1",
                "--verify",
                "--design",
                "thick.toml",
                "-o",
                "out.json",
            ],
            "out.json",
        ),
        (
            "calibrate",
            "a rod dataset as FEA",
            vec!["calibrate", "--fea", "data.json", "-o", "out.toml"],
            "out.toml",
        ),
        (
            "calibrate",
            "calibration over its FEA dataset",
            vec!["calibrate", "--fea", "data.json", "-o", "data.json"],
            "data.json",
        ),
    ] {
        add(command, what.to_string(), &args, out);
    }
    // Absurd input: wrong units, unbounded counts and loads, values no axis holds.
    for (command, what, args, out) in [
        (
            "simulate",
            "density in g/cm^3",
            vec![
                "simulate",
                "--design",
                "units-density.toml",
                "--cases",
                "2",
                "-o",
                "out.json",
            ],
            "out.json",
        ),
        (
            "simulate",
            "max_pressure in bar",
            vec![
                "simulate",
                "--design",
                "units-range.toml",
                "--cases",
                "2",
                "-o",
                "out.json",
            ],
            "out.json",
        ),
        (
            "simulate",
            "a 0.1 mm body",
            vec![
                "simulate",
                "--design",
                "units-length.toml",
                "--cases",
                "2",
                "-o",
                "out.json",
            ],
            "out.json",
        ),
        (
            "simulate",
            "hoop modulus 1e30",
            vec![
                "simulate",
                "--design",
                "units-hoop.toml",
                "--cases",
                "2",
                "-o",
                "out.json",
            ],
            "out.json",
        ),
        (
            "simulate",
            "calibration factor 1e6",
            vec![
                "simulate",
                "--design",
                "units-calibration.toml",
                "--cases",
                "2",
                "-o",
                "out.json",
            ],
            "out.json",
        ),
        (
            "simulate",
            "tip force 1e6 N",
            vec![
                "simulate",
                "--pressure",
                "1kPa,0,0",
                "--tip-force",
                "1e6,0,0",
                "-o",
                "out.json",
            ],
            "out.json",
        ),
        (
            "simulate",
            "tip moment 1e9 N m",
            vec![
                "simulate",
                "--pressure",
                "1kPa,0,0",
                "--tip-moment",
                "0,1e9,0",
                "-o",
                "out.json",
            ],
            "out.json",
        ),
        (
            "fit",
            "a dataset in millimetres",
            vec![
                "fit",
                "units-mm.json",
                "--representation",
                "pcc",
                "-o",
                "new-fits.json",
            ],
            "new-fits.json",
        ),
        (
            "train",
            "a dataset in millimetres",
            vec![
                "train",
                "--dataset",
                "units-mm.json",
                "--representation",
                "pcc",
                "--epochs",
                "2",
                "-o",
                "new-model",
            ],
            "new-model",
        ),
        (
            "evaluate",
            "a dataset in millimetres",
            vec![
                "evaluate",
                "--model",
                "model",
                "--dataset",
                "units-mm.json",
                "-o",
                "new-e.json",
            ],
            "new-e.json",
        ),
        (
            "ik",
            "1e8 starts",
            vec![
                "ik",
                "--model",
                "model",
                "--target",
                "0,0,0.1",
                "--starts",
                "100000000",
            ],
            "new-ik.json",
        ),
        (
            "plot ik",
            "a position of 1e308 m",
            vec!["plot", "ik", "--results", "units-ik.json", "-o", "out.png"],
            "out.png",
        ),
        (
            "plot training",
            "losses of 1e308",
            vec![
                "plot",
                "training",
                "--model",
                "units-model",
                "-o",
                "out.png",
            ],
            "out.png",
        ),
    ] {
        add(command, what.to_string(), &args, out);
    }
    let fea = |extra: &[&'static str]| {
        let mut v = vec!["fea", "--campaign", "out-campaign"];
        v.extend_from_slice(extra);
        v
    };
    for (what, args) in [
        ("pressure NaN", fea(&["--pressure", "NaN,0,0"])),
        ("pressure below vacuum", fea(&["--pressure", "-2bar,0,0"])),
        ("pressure 1e12 Pa", fea(&["--pressure", "1e12,0,0"])),
        (
            "gravity 1e300",
            fea(&["--pressure", "1kPa,0,0", "--gravity", "0,1e300,0"]),
        ),
        ("zero cases", fea(&["--cases", "0"])),
        ("zero jobs", fea(&["--pressure", "1kPa,0,0", "--jobs", "0"])),
        (
            "timeout 0",
            fea(&["--pressure", "1kPa,0,0", "--timeout", "0"]),
        ),
        (
            "timeout negative",
            fea(&["--pressure", "1kPa,0,0", "--timeout=-5"]),
        ),
        (
            "timeout NaN",
            fea(&["--pressure", "1kPa,0,0", "--timeout", "NaN"]),
        ),
        (
            "timeout 1e300",
            fea(&["--pressure", "1kPa,0,0", "--timeout", "1e300"]),
        ),
        (
            "timeout beyond a year",
            fea(&["--pressure", "1kPa,0,0", "--timeout", "4e7"]),
        ),
        (
            "stall timeout 0",
            fea(&["--pressure", "1kPa,0,0", "--stall-timeout", "0"]),
        ),
        (
            "stall timeout inf",
            fea(&["--pressure", "1kPa,0,0", "--stall-timeout", "inf"]),
        ),
        (
            "100000 jobs",
            fea(&["--pressure", "1kPa,0,0", "--jobs", "100000"]),
        ),
        (
            "1e8 points",
            fea(&["--pressure", "1kPa,0,0", "--points", "100000000"]),
        ),
        ("1e8 cases", fea(&["--cases", "100000000"])),
        (
            "find-limit toward zero pressure",
            fea(&["--find-limit", "--pressure", "0,0,0"]),
        ),
        (
            "mesh size 0",
            fea(&["--pressure", "1kPa,0,0", "--mesh-size", "0"]),
        ),
        (
            "mesh size 1e-5",
            fea(&["--pressure", "1kPa,0,0", "--mesh-size", "1e-5"]),
        ),
        (
            "shard 3/2",
            fea(&["--pressure", "1kPa,0,0", "--shard", "3/2"]),
        ),
        ("find-limit without a direction", fea(&["--find-limit"])),
        (
            "max increment 0",
            fea(&["--pressure", "1kPa,0,0", "--max-increment", "0"]),
        ),
        (
            "max increment 2",
            fea(&["--pressure", "1kPa,0,0", "--max-increment", "2"]),
        ),
        (
            "min increment above the max",
            fea(&[
                "--pressure",
                "1kPa,0,0",
                "--max-increment",
                "0.02",
                "--min-increment",
                "0.05",
            ]),
        ),
        ("no campaign folder", vec!["fea", "--pressure", "1kPa,0,0"]),
    ] {
        add("fea", what.to_string(), &args, "out-campaign");
    }
    add(
        "fea collect",
        "no such campaign".into(),
        &[
            "fea",
            "collect",
            "--campaign",
            "no-such-campaign",
            "-o",
            "out.json",
        ],
        "out.json",
    );
    add(
        "fea collect",
        "output is a campaign file".into(),
        &["fea", "collect", "--campaign", "a-folder", "-o", "out.json"],
        "out.json",
    );
    add(
        "fk",
        "fits of one-actuator samples".into(),
        &["fk", "--fits", "fits.pcc.json", "-o", "out.json"],
        "out.json",
    );
    add(
        "fk",
        "one point per segment".into(),
        &[
            "fk",
            "--fits",
            "fits.pcc.json",
            "--points",
            "1",
            "-o",
            "out.json",
        ],
        "out.json",
    );
    // demo: bad options are refused before its folder is made.
    add(
        "demo",
        "FEA mesh size 0".into(),
        &["demo", "--fea", "--fea-mesh-size", "0", "-o", "new-demo"],
        "new-demo",
    );
    add(
        "demo",
        "output is a file".into(),
        &["demo", "-o", "out.json"],
        "out.json",
    );
    for (what, args) in [
        (
            "output is the dataset",
            vec![
                "fit",
                "data.json",
                "--representation",
                "pcc",
                "-o",
                "data.json",
            ],
        ),
        (
            "unknown objective",
            vec![
                "fit",
                "data.json",
                "--representation",
                "pcc",
                "--objective",
                "median",
                "-o",
                "out.json",
            ],
        ),
    ] {
        add("fit", what.to_string(), &args, "out.json");
    }
    all
}

/// The state of `path` to compare before and after: its bytes, a folder's listing, or that it
/// is still a FIFO.
fn snapshot(path: &Path) -> Option<Vec<u8>> {
    use std::os::unix::fs::FileTypeExt;
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_fifo()) {
        return Some(b"a FIFO".to_vec());
    }
    if path.is_dir() {
        let mut names: Vec<String> = std::fs::read_dir(path)
            .ok()?
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        Some(names.join("\n").into_bytes())
    } else {
        std::fs::read(path).ok()
    }
}

/// The binary whose handling of the faults is judged: this build's, or — to measure an older
/// version against the same faults — the one `SOFTKIN_FAULTS_BIN` names (the good inputs are
/// still made by this build; the table is then printed without failing the test, and a fault
/// whose flag or command that version does not have is counted apart, as not applicable).
fn judged(args: &[&str], dir: &Path) -> std::process::Output {
    let Some(bin) = std::env::var_os("SOFTKIN_FAULTS_BIN") else {
        return softkin(args, dir);
    };
    // The flag names of the first versions of the CLI: `fit --model M --input D`,
    // `train --model M`, no `-o`.
    let mut old: Vec<String> = Vec::new();
    for (i, a) in args.iter().enumerate() {
        let a = *a;
        match (args[0], a) {
            (_, "-o") => old.push("--output".into()),
            ("fit" | "train", "--representation") => old.push("--model".into()),
            ("fit", "--dataset") => old.push("--input".into()),
            ("fit", x) if i == 1 && !x.starts_with('-') => {
                old.push("--input".into());
                old.push(x.into());
            }
            _ => old.push(a.into()),
        }
    }
    // A version that solves instead of refusing is stopped after a minute (not handled).
    let mut child = std::process::Command::new(bin)
        .args(&old)
        .current_dir(dir)
        .env("RUST_BACKTRACE", "0")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run the binary SOFTKIN_FAULTS_BIN names");
    let start = std::time::Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > std::time::Duration::from_secs(60) {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().expect("the binary's output")
}

#[test]
fn every_fault_is_refused_cleanly_and_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    setup(d);
    let faults = faults(d);
    let other = std::env::var_os("SOFTKIN_FAULTS_BIN").is_some();
    let mut table: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    let mut not_applicable: BTreeMap<&str, usize> = BTreeMap::new();
    let mut failures = Vec::new();
    for f in &faults {
        // The output already exists with old content: a refusal must leave it as it was.
        // (A `new-…` output does not exist: a refusal must not make it.)
        let out = d.join(f.out);
        if f.out.starts_with("new-") {
            assert!(!out.exists(), "{}", f.out);
        } else if f.out.ends_with("model") || f.out.ends_with("campaign") {
            std::fs::create_dir_all(&out).unwrap();
            std::fs::write(out.join("keep.txt"), "old").unwrap();
        } else if ![
            "targets.csv",
            "fifo",
            "model/model.json",
            "model/weights.safetensors",
        ]
        .contains(&f.out)
            && !f.out.starts_with("pair/")
            && !f.out.starts_with("m2/")
            && !["data.json", "fits.pcc.json", "design.toml"].contains(&f.out)
        {
            // (Inputs of other faults keep their contents.)
            std::fs::write(&out, "old output").unwrap();
        }
        let before = snapshot(&out);
        let args: Vec<&str> = f.args.iter().map(String::as_str).collect();
        let o = judged(&args, d);
        let err = String::from_utf8_lossy(&o.stderr);
        if other && (err.contains("unexpected argument") || err.contains("unrecognized subcommand"))
        {
            *not_applicable.entry(f.command).or_default() += 1;
            continue;
        }
        let problems: Vec<&str> = [
            (o.status.code() != Some(2), "exit status not 2"),
            (!err.contains("error"), "no error message"),
            (err.contains("panicked"), "a panic"),
            (snapshot(&out) != before, "the old output changed"),
            (
                f.names.as_ref().is_some_and(|n| !err.contains(n.as_str())),
                "the broken file not named",
            ),
        ]
        .into_iter()
        .filter_map(|(bad, why)| bad.then_some(why))
        .collect();
        let entry = table.entry(f.command).or_default();
        entry.0 += 1;
        if problems.is_empty() {
            entry.1 += 1;
        } else {
            failures.push(format!(
                "{} — {}: {} (status {:?}; stderr: {})",
                f.command,
                f.what,
                problems.join(", "),
                o.status.code(),
                err.lines().next().unwrap_or("")
            ));
        }
    }
    eprintln!(
        "{:<16} {:>6} {:>8} {:>5}",
        "command", "faults", "handled", "n/a"
    );
    for (command, (tried, handled)) in &table {
        let na = not_applicable.get(command).copied().unwrap_or(0);
        eprintln!("{command:<16} {tried:>6} {handled:>8} {na:>5}");
    }
    let handled: usize = table.values().map(|v| v.1).sum();
    let tried: usize = table.values().map(|v| v.0).sum();
    let na: usize = not_applicable.values().sum();
    eprintln!("{:<16} {tried:>6} {handled:>8} {na:>5}", "all");
    if other {
        eprintln!("not handled:\n{}", failures.join("\n"));
        return;
    }
    assert_eq!(tried, faults.len());
    assert!(
        failures.is_empty(),
        "faults not handled cleanly:\n{}",
        failures.join("\n")
    );
}

/// `softkin` run in `dir` under an address-space limit of `kib` KiB (`ulimit -v`), killed
/// after a minute.
fn softkin_limited(args: &[&str], dir: &Path, kib: u64) -> std::process::Output {
    let mut script = format!(
        "ulimit -v {kib}; exec timeout -s KILL 60 '{}'",
        env!("CARGO_BIN_EXE_softkin")
    );
    for a in args {
        script.push_str(&format!(" '{a}'"));
    }
    std::process::Command::new("sh")
        .args(["-c", &script])
        .current_dir(dir)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("run softkin under a memory limit")
}

#[test]
fn memory_is_checked_before_it_is_taken() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A compressed NPZ of 200 000 zero samples: under a megabyte on disk, 720 MB inflated.
    let made = std::process::Command::new("python3")
        .arg("-c")
        .arg(
            r#"
import struct, zipfile
n = 200_000
def head(descr, shape):
    d = "{'descr': '%s', 'fortran_order': False, 'shape': %s, }" % (descr, repr(shape))
    h = d + ' ' * (64 - (10 + len(d) + 1) % 64) + '\n'
    return b'\x93NUMPY\x01\x00' + struct.pack('<H', len(h)) + h.encode()
with zipfile.ZipFile('bomb.npz', 'w', zipfile.ZIP_DEFLATED) as z:
    for name, descr, shape, row in [('ids', '<U8', (n,), 32), ('pressure', '<f8', (n, 3), 24),
                                    ('paths', '<f8', (n, 3, 50, 3), 3600)]:
        with z.open(name + '.npy', 'w', force_zip64=True) as f:
            f.write(head(descr, shape))
            for _ in range(n // 10_000):
                f.write(bytes(row * 10_000))
"#,
        )
        .current_dir(d)
        .status()
        .expect("python3 writes the NPZ");
    assert!(made.success());
    assert!(std::fs::metadata(d.join("bomb.npz")).unwrap().len() < 5_000_000);
    // Under 2 GB of address space: refused by its inflated size, before it is read.
    for args in [
        &["fit", "bomb.npz", "--representation", "pcc", "-o", "f.json"][..],
        &["convert", "bomb.npz", "b.json"],
    ] {
        let o = softkin_limited(args, d, 2_000_000);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("bomb.npz") && err.contains("inflate to 0.73 GB"),
            "{args:?}: {err}"
        );
        assert!(!d.join("f.json").exists() && !d.join("b.json").exists());
    }
}

#[test]
fn a_partial_sweep_exits_3_and_keeps_its_solved_cases() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // An axial tip load that the straight actuator carries and the bent ones do not.
    let o = softkin(
        &[
            "simulate",
            "--pressure",
            "220mbar,220mbar,220mbar",
            "--grid",
            "3",
            "--tip-force",
            "0,0,-0.3",
            "-o",
            "s.json",
        ],
        d,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("tip force [0.0, 0.0, -0.3] N"), "{err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
    let (solved, failed) = (
        v["samples"].as_array().unwrap().len(),
        v["failed"].as_array().unwrap().len(),
    );
    assert!(
        solved > 0 && failed > 0 && solved + failed == 27,
        "{solved} {failed}"
    );
    assert!(
        err.contains(&format!("{failed} of 27 case(s) failed")),
        "{err}"
    );
}

#[test]
fn a_second_writer_of_a_model_folder_is_refused_while_the_first_runs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate", "--cases", "40", "--points", "12", "-o", "s.json",
        ],
        d,
    );
    let train = |epochs: &str| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_softkin"));
        c.args([
            "train",
            "--dataset",
            "s.json",
            "--representation",
            "hermite",
            "--epochs",
            epochs,
            "--patience",
            "100000",
            "-o",
            "m",
        ])
        .current_dir(d)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped());
        c
    };
    let mut first = train("100000").spawn().unwrap();
    // The first holds the lock once it has started.
    let start = std::time::Instant::now();
    while !d.join(".m.lock").exists() {
        assert!(
            start.elapsed().as_secs() < 30,
            "the first run never took its lock"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let second = train("2").output().unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("m is being written by process {}", first.id())),
        "{err}"
    );
    first.kill().unwrap();
    first.wait().unwrap();
    // Killed outright, it leaves its lock; the next run takes it over and writes a whole model.
    let third = train("3").output().unwrap();
    assert!(
        third.status.success(),
        "{}",
        String::from_utf8_lossy(&third.stderr)
    );
    let o = softkin(
        &[
            "predict",
            "--model",
            "m",
            "--pressure",
            "0,0,0",
            "-o",
            "p.json",
        ],
        d,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!d.join(".m.lock").exists());
}

#[test]
fn plain_outputs_beside_a_csv_pair_are_not_taken_for_datasets() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate",
            "--cases",
            "30",
            "--points",
            "12",
            "-o",
            "samples.csv",
        ],
        d,
    );
    ok(
        &[
            "train",
            "--dataset",
            "samples.csv",
            "--representation",
            "pcc",
            "--epochs",
            "3",
            "-o",
            "m",
        ],
        d,
    );
    std::fs::write(d.join("targets.csv"), "id,x,y,z\nt,0,0,0.1\n").unwrap();
    // IK results as CSV beside the pair, and a second CSV dataset that would share its
    // points.csv (refused), and a new pair in a folder of its own (fine).
    let o = softkin(
        &[
            "ik",
            "--model",
            "m",
            "--targets",
            "targets.csv",
            "-o",
            "ik.csv",
        ],
        d,
    );
    assert!(
        matches!(o.status.code(), Some(0 | 3)),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(d.join("ik.csv").exists());
    let o = softkin(&["simulate", "--cases", "2", "-o", "other.csv"], d);
    assert_eq!(o.status.code(), Some(2));
    std::fs::create_dir(d.join("sub")).unwrap();
    ok(&["simulate", "--cases", "2", "-o", "sub/other.csv"], d);
    // A temporary file left by a killed write is not another dataset.
    std::fs::copy(
        d.join("samples.csv"),
        d.join("sub/.samples.csv.tmp4242.csv"),
    )
    .unwrap();
    ok(&["simulate", "--cases", "2", "-o", "sub/other.csv"], d);
}

#[test]
fn outputs_in_system_folders_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &["simulate", "--cases", "2", "--points", "12", "-o", "s.json"],
        d,
    );
    // (/proc takes no new files, so a regression here could not replace anything.)
    let o = softkin(
        &[
            "fit",
            "s.json",
            "--representation",
            "pcc",
            "-o",
            "/proc/fits.json",
        ],
        d,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("/proc/fits.json is in a system folder"),
        "{err}"
    );
}
