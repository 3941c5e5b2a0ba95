//! Dataset files and condensing samples: round trips, missing markers, backbone-only data,
//! measured tip frames, more than three paths.

use softkin::nalgebra::UnitQuaternion;
use softkin::{
    fit_sample, frame_to_column_major, surface_paths, CcArc, Curve, Dataset, FailedCase,
    FitOptions, Frame, Model, Point3, ReferenceFrame, Sample, Segment, TangentSource, Vector3,
};

fn arc() -> CcArc {
    CcArc {
        kappa: 9.0,
        phi: 2.0,
        length: 0.1,
    }
}

#[test]
fn json_round_trip_keeps_every_field() {
    let mut s = Sample::from_paths("c1", surface_paths(&arc(), 0.0175, 3, 8, 256));
    s.paths[1][3] = None;
    s.pressure = vec![23_000.0, 0.0, 0.0];
    s.gravity = Vector3::new(0.0, -9.81, 0.0);
    let mut b = Sample::from_backbone("c2", (0..5).map(|i| arc().eval(i as f64 / 4.0)).collect());
    b.tip_frame = Some(arc().tip_frame());
    b.inputs = vec![1.5, -0.25];
    let d = Dataset {
        source: serde_json::json!({ "kind": "measured", "input_names": ["tendon", "motor"] })
            .into(),
        samples: vec![s, b],
        failed: vec![FailedCase {
            id: "c3".into(),
            pressure: vec![1.0, 2.0, 3.0],
            gravity: [0.0; 3],
            reason: "limit point".into(),
        }],
    };
    let text = d.to_json_string();
    let back = Dataset::from_json_str(&text).unwrap();
    assert!(back.rejected.is_empty(), "{:?}", back.rejected);
    let (a, b) = (&d.samples, &back.dataset.samples);
    assert_eq!(a[0], b[0]);
    assert_eq!(a[1].id, b[1].id);
    assert_eq!(a[1].backbone, b[1].backbone);
    assert_eq!(a[1].inputs, b[1].inputs);
    let (fa, fb) = (a[1].tip_frame.unwrap(), b[1].tip_frame.unwrap());
    assert!(fa.rotation.angle_to(&fb.rotation) < 1e-12);
    assert_eq!(back.dataset.failed, d.failed);
    assert_eq!(back.dataset.source, d.source);
}

#[test]
fn per_sample_problems_are_rejected_with_the_field() {
    let text = r#"{"format": "softkin-dataset", "version": 1, "samples": [
        {"id": "ok", "backbone": [[0,0,0],[0,0,0.05],[0,0,0.1]]},
        {"id": "short", "backbone": [[0,0,0]]},
        {"id": "none"},
        {"id": "frame", "backbone": [[0,0,0],[0,0,0.1]], "tip_frame": [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0.1,1]},
        {"id": "grav", "backbone": [[0,0,0],[0,0,0.1]], "gravity": [0, -9.81]},
        {"id": "ok", "backbone": [[0,0,0],[0,0,0.1]]},
        42,
        {"id": "far", "backbone": [[0,0,0],[0,0,0.1]], "tip_frame": [1,0,0,0, 0,1,0,0, 0,0,1,0, 8.6,0,0.1,1]},
        {"id": "near", "backbone": [[0,0,0],[0,0,0.1]], "tip_frame": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0.05,0,0.1,1]},
        {"id": "mm", "backbone": [[0,0,0],[0,0,100]]},
        {"id": "vacuum", "pressure": [-2e5, 0, 0], "backbone": [[0,0,0],[0,0,0.1]]},
        {"id": "huge", "pressure": [1e300, 0, 0], "backbone": [[0,0,0],[0,0,0.1]]}
    ]}"#;
    let d = Dataset::from_json_str(text).unwrap();
    assert_eq!(d.dataset.samples.len(), 2);
    assert_eq!(d.dataset.samples[1].id, "near");
    let reasons: Vec<String> = d.rejected.iter().map(|r| r.to_string()).collect();
    let want = [
        "sample 1 (\"short\"): backbone has 1 point(s)",
        "sample 2 (\"none\"): the sample has neither `paths`",
        "sample 3 (\"frame\"): tip_frame is not a rigid transform",
        "sample 4 (\"grav\"): gravity must have 3 coordinates",
        "sample 6: a sample must be an object, found the number 42",
        "sample 5 (\"ok\"): id is used by an earlier sample",
        "sample 7 (\"far\"): tip_frame's origin (8.6000, 0.0000, 0.1000) m lies 8.6000 m from \
         the tip of the sample's geometry, more than 0.1000 m",
        "sample 9 (\"mm\"): backbone[1][2] is 1e2 m; coordinates are in metres and at most 10 m \
         in magnitude (is the dataset in millimetres? divide by 1000)",
        "sample 10 (\"vacuum\"): pressure[0] is -200000 Pa, below vacuum",
        "sample 11 (\"huge\"): pressure[0] is 1e300 Pa, beyond a plausible 1e8 Pa",
    ];
    for w in want {
        assert!(
            reasons.iter().any(|r| r.starts_with(w)),
            "no rejection {w:?} in {reasons:#?}"
        );
    }
}

#[test]
fn whole_file_errors() {
    let e =
        Dataset::from_json_str("{\"format\": \"softkin-dataset\", \"samples\": [}").unwrap_err();
    assert!(e.to_string().contains("line 1, column"), "{e}");
    let e = Dataset::from_json_str(
        "{\"format\": \"softkin-dataset\", \"version\": 2, \"samples\": []}",
    )
    .unwrap_err();
    assert!(e.to_string().contains("version"), "{e}");
    let e = Dataset::from_json_str("{\"samples\": []}").unwrap_err();
    assert!(e.to_string().contains("format is missing"), "{e}");
    let e =
        Dataset::from_json_str("{\"format\": \"softkin-dataset\", \"samples\": []}").unwrap_err();
    assert!(e.to_string().contains("no samples"), "{e}");
    let e = Dataset::from_csv_str("id,p0,flow\n", "id,path,point,x,y,z\n").unwrap_err();
    assert!(e.to_string().contains("unknown column \"flow\""), "{e}");
}

#[test]
fn missing_markers_do_not_pull_the_backbone() {
    // One marker of three missing at index 7 of a bent actuator: the plain mean of the two others
    // lies r/2 = 8.75 mm off the centre line; the offset-corrected mean must stay on it.
    let a = arc();
    let n = 15;
    let full = surface_paths(&a, 0.0175, 3, n, 1024);
    let mut paths: Vec<Vec<Option<Point3>>> = full
        .iter()
        .map(|p| p.iter().copied().map(Some).collect())
        .collect();
    paths[0][7] = None;
    paths[2][9] = None;
    paths[1][2] = None;
    let bb = softkin::Backbone::from_paths(&paths);
    assert_eq!(bb.points.len(), n);
    let mut worst: f64 = 0.0;
    for (i, p) in bb.points.iter().enumerate() {
        worst = worst.max((p - a.eval(i as f64 / (n - 1) as f64)).norm());
    }
    let naive = Point3::from((full[1][7].coords + full[2][7].coords) / 2.0);
    let naive_err = (naive - a.eval(7.0 / 14.0)).norm();
    eprintln!("backbone error with 3 missing markers: {worst:.2e} m (a plain mean of the remaining markers: {naive_err:.2e} m)");
    assert!(naive_err > 8e-3);
    assert!(worst < 1e-4, "offset-corrected backbone off by {worst} m");
    // Every marker missing at one index drops that index.
    paths[0][4] = None;
    paths[1][4] = None;
    paths[2][4] = None;
    assert_eq!(softkin::Backbone::from_paths(&paths).points.len(), n - 1);
}

#[test]
fn backbone_only_samples_estimate_the_tangent_and_leave_normals_unavailable() {
    // The chord-length quadratic through the last three points: its end derivative is O(h²) in
    // general; on an arc (equal chords) it is O(h³), and the observed order must show it.
    let a = arc();
    let true_t = a.deriv(1.0).normalize();
    let mut errors = Vec::new();
    let counts = [10usize, 20, 40];
    for &n in &counts {
        let points: Vec<Point3> = (0..n).map(|i| a.eval(i as f64 / (n - 1) as f64)).collect();
        let r = ReferenceFrame::from_backbone(&points).unwrap();
        assert_eq!(r.source, TangentSource::Backbone);
        assert!(r.n.is_none() && r.b.is_none());
        errors.push(softkin::angle_between(&r.t, &true_t));
    }
    // h = 1/(n − 1): the order between two counts is ln(e₁/e₂) / ln(h₁/h₂).
    let orders: Vec<f64> = (0..2)
        .map(|j| {
            let h = |n: usize| 1.0 / (n - 1) as f64;
            (errors[j] / errors[j + 1]).ln() / (h(counts[j]) / h(counts[j + 1])).ln()
        })
        .collect();
    eprintln!("backbone tangent estimate errors {errors:?} rad, orders {orders:?}");
    for o in &orders {
        assert!(
            (2.8..3.3).contains(o),
            "observed order {o}, expected 3 on an arc"
        );
    }
    assert!(errors[2] < errors[0] / 10.0 && errors[2] < 1e-3);
    let points: Vec<Point3> = (0..20).map(|i| a.eval(i as f64 / 19.0)).collect();
    let fit = fit_sample(
        &Sample::from_backbone("m", points),
        Model::Hermite,
        &FitOptions::default(),
    )
    .unwrap();
    assert!(fit.tip_error_deg.normal.is_none() && fit.tip_error_deg.binormal.is_none());
    let json = serde_json::to_value(&fit).unwrap();
    assert!(
        json["tip_error_deg"]["normal"].is_null(),
        "unavailable errors are null, not invented"
    );
}

#[test]
fn a_measured_tip_frame_is_the_reference() {
    let a = arc();
    let points: Vec<Point3> = (0..20).map(|i| a.eval(i as f64 / 19.0)).collect();
    let mut s = Sample::from_backbone("m", points);
    // A sensor frame turned 3° about the tip tangent: the normal error must read 3°.
    let tip = a.tip_frame();
    let twist =
        UnitQuaternion::from_axis_angle(&(tip.rotation * Vector3::z_axis()), 3f64.to_radians());
    s.tip_frame = Some(Frame::from_parts(tip.translation, twist * tip.rotation));
    let fit = fit_sample(&s, Model::Pcc, &FitOptions::default()).unwrap();
    assert!(fit.tip_error_deg.tangent < 1e-9);
    assert!(
        (fit.tip_error_deg.normal.unwrap() - 3.0).abs() < 1e-9,
        "{:?}",
        fit.tip_error_deg
    );
    let _ = frame_to_column_major(&tip);
}

#[test]
fn more_than_three_paths_give_the_same_reference() {
    let a = arc();
    for k in [3usize, 4, 6, 8] {
        let s = Sample::from_paths("k", surface_paths(&a, 0.0175, k, 20, 1024));
        let fit = fit_sample(&s, Model::Pcc, &FitOptions::default()).unwrap();
        let e = fit.tip_error_deg;
        assert!(
            e.tangent < 1e-6 && e.normal.unwrap() < 1e-6 && e.binormal.unwrap() < 1e-6,
            "{k} paths: {e:?}"
        );
        assert!(fit.mean_deviation < 1e-12, "{k} paths");
    }
}

#[test]
fn csv_backbone_rows() {
    let samples = "id,p0\nb1,100\n";
    let mut points = String::from("id,path,point,x,y,z\n");
    for i in 0..10 {
        let p = arc().eval(i as f64 / 9.0);
        points.push_str(&format!("b1,backbone,{i},{},{},{}\n", p.x, p.y, p.z));
    }
    let d = Dataset::from_csv_str(samples, &points).unwrap();
    assert!(d.rejected.is_empty(), "{:?}", d.rejected);
    let s = &d.dataset.samples[0];
    assert_eq!(s.pressure, vec![100.0]);
    assert_eq!(s.backbone.as_ref().unwrap().len(), 10);
    let fit = fit_sample(s, Model::Pcc, &FitOptions::default()).unwrap();
    assert!(fit.mean_deviation < 1e-12);
}

#[test]
fn nan_tokens_bom_and_their_messages() {
    let good = r#"{"format": "softkin-dataset", "version": 1, "source": {}, "samples": [
        {"id": "a", "paths": [[[0,0,0],[0,0,0.1]],[[0.01,0,0],[0.01,0,0.1]],[[0,0.01,0],[0,0.01,0.1]]]}]}"#;
    assert!(softkin::Dataset::from_json_str(good).is_ok());
    // What Python's json.dumps writes for float('nan') and float('inf').
    for (token, bad) in [
        ("NaN", good.replacen("0.1]", "NaN]", 1)),
        ("-Infinity", good.replacen("0.1]", "-Infinity]", 1)),
        ("Infinity", good.replacen("0.1]", "Infinity]", 1)),
    ] {
        let e = softkin::Dataset::from_json_str(&bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("{token} is not a JSON number")), "{e}");
        assert!(e.contains("line 2"), "{e}");
    }
    // Two paths beside a backbone: the message knows the backbone is there.
    let two = r#"{"format": "softkin-dataset", "version": 1, "source": {}, "samples": [
        {"id": "a", "paths": [[[0,0,0],[0,0,0.1]],[[0.01,0,0],[0.01,0,0.1]]],
         "backbone": [[0,0,0],[0,0,0.1]]}]}"#;
    let loaded = softkin::Dataset::from_json_str(two).unwrap();
    let reason = &loaded.rejected[0].reason;
    assert!(
        reason.contains("2 path(s) given beside the backbone")
            && reason.contains("leave `paths` out to use the backbone alone"),
        "{reason}"
    );
    // Fifty copies of one point: no length, said so (not "at least 2 are needed").
    let same = softkin::ReferenceFrame::from_backbone(&[softkin::Point3::new(0.0, 0.0, 0.05); 50])
        .unwrap_err()
        .to_string();
    assert!(
        same.starts_with("all 50 backbone points coincide"),
        "{same}"
    );
    // A UTF-8 byte-order mark is accepted, in JSON and in CSV.
    let bom = format!("\u{feff}{good}");
    assert_eq!(
        softkin::Dataset::from_json_str(&bom)
            .unwrap()
            .dataset
            .samples
            .len(),
        1
    );
    let samples = "\u{feff}id,p0\na,1\n";
    let points = "\u{feff}id,path,point,x,y,z\na,0,0,0,0,0\na,0,1,0,0,0.1\na,1,0,0.01,0,0\n\
                  a,1,1,0.01,0,0.1\na,2,0,0,0.01,0\na,2,1,0,0.01,0.1\n";
    let d = softkin::Dataset::from_csv_str(samples, points).unwrap();
    assert_eq!((d.dataset.samples.len(), d.rejected.len()), (1, 0));
}

fn data(name: &str) -> Vec<u8> {
    std::fs::read(format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

#[test]
fn npz_round_trip_keeps_every_field() {
    // Samples of one shape: paths with a missing marker, backbones, tip frames, pressures.
    let samples: Vec<Sample> = (0..3)
        .map(|i| {
            let a = CcArc {
                kappa: 3.0 * i as f64,
                ..arc()
            };
            let mut s = Sample::from_paths(format!("c{i}"), surface_paths(&a, 0.0175, 3, 8, 256));
            s.backbone = Some((0..8).map(|j| a.eval(j as f64 / 7.0)).collect());
            s.tip_frame = Some(a.tip_frame());
            s.pressure = vec![1000.0 * i as f64, 0.5, 1.0 / 3.0];
            s.gravity = Vector3::new(0.0, -9.81, 0.1 * i as f64);
            s
        })
        .collect();
    let mut samples = samples;
    samples[1].paths[2][5] = None;
    let d = Dataset {
        source: serde_json::json!({ "kind": "simulate", "design": "ünïcode ✓" }).into(),
        samples,
        failed: vec![FailedCase {
            id: "c9".into(),
            pressure: vec![1.0, 2.0, 3.0],
            gravity: [0.0, -9.81, 0.0],
            reason: "limit point".into(),
        }],
    };
    let bytes = d.to_npz_bytes().unwrap();
    let back = Dataset::from_npz_bytes(&bytes).unwrap();
    assert!(back.rejected.is_empty(), "{:?}", back.rejected);
    // Numbers bit for bit; tip frames to rounding (a frame is stored as its matrix, read back
    // as a quaternion), as in JSON.
    let same_frames = |a: &Dataset, b: &Dataset| {
        a.samples.iter().zip(&b.samples).all(|(x, y)| {
            let (p, q) = (x.tip_frame.unwrap(), y.tip_frame.unwrap());
            p.rotation.angle_to(&q.rotation) < 1e-15 && p.translation == q.translation
        })
    };
    let without_frames = |a: &Dataset| {
        let mut a = a.clone();
        a.samples.iter_mut().for_each(|s| s.tip_frame = None);
        a
    };
    assert!(same_frames(&back.dataset, &d));
    assert_eq!(without_frames(&back.dataset), without_frames(&d));
    // And through JSON: the same dataset.
    let json = Dataset::from_json_str(&back.dataset.to_json_string()).unwrap();
    assert!(same_frames(&json.dataset, &d));
    assert_eq!(without_frames(&json.dataset), without_frames(&d));
}

#[test]
fn npz_written_by_numpy_is_read() {
    // np.savez: two samples of three 4-point paths, one marker NaN (missing).
    let d = Dataset::from_npz_bytes(&data("numpy-savez.npz")).unwrap();
    assert!(d.rejected.is_empty());
    let s = &d.dataset.samples;
    assert_eq!((s[0].id.as_str(), s[1].id.as_str()), ("m-1", "m-2"));
    assert_eq!(s[1].paths[2][1], None);
    assert_eq!(s[1].paths[2][2].unwrap().z, 0.1 * 2.0 / 3.0);
    assert_eq!(s[0].paths[0][3].unwrap(), Point3::new(0.0175, 0.0, 0.1));
    assert_eq!(s[1].pressure, vec![0.0, 23000.0, 0.0]);
    assert_eq!(s[0].gravity, Vector3::new(0.0, -9.81, 0.0));
    assert_eq!(d.dataset.source.to_value()["rig"], "mocap");
    // np.savez_compressed: backbones and inputs; the second sample's backbone has a NaN point
    // (a mean over a missing marker), which a backbone cannot have.
    let d = Dataset::from_npz_bytes(&data("numpy-savez-compressed.npz")).unwrap();
    assert_eq!(d.dataset.samples.len(), 1);
    assert_eq!(d.dataset.samples[0].inputs, vec![0.5, 1.0]);
    assert_eq!(
        d.dataset.source.to_value()["input_names"],
        serde_json::json!(["tendon_a", "tendon_b"])
    );
    assert_eq!(d.rejected[0].id.as_deref(), Some("m-2"));
    assert!(
        d.rejected[0]
            .reason
            .contains("backbone[1][1][0] must be a finite number"),
        "{}",
        d.rejected[0].reason
    );
}

#[test]
fn npz_bad_files_are_refused_by_name() {
    let msg = |bytes: &[u8]| Dataset::from_npz_bytes(bytes).unwrap_err().to_string();
    let f32 = msg(&data("numpy-float32.npz"));
    assert!(
        f32.contains("paths.npy has dtype \"<f4\"") && f32.contains("float64"),
        "{f32}"
    );
    let object = msg(&data("numpy-object-ids.npz"));
    assert!(object.contains("ids.npy holds Python objects"), "{object}");
    let full = data("numpy-savez.npz");
    let truncated = msg(&full[..full.len() / 2]);
    assert!(truncated.contains("not an NPZ file"), "{truncated}");
    assert!(msg(b"{}").contains("not an NPZ file"));
    // A well-formed file of the wrong arrays or shapes.
    let mut d = Dataset::from_npz_bytes(&full).unwrap().dataset;
    d.samples[1].backbone = Some(vec![Point3::origin(), Point3::new(0.0, 0.0, 0.1)]);
    let e = d.to_npz_bytes().unwrap_err();
    assert!(
        e.contains("sample 1 (\"m-2\") differs from sample 0 in its backbone"),
        "{e}"
    );
    let e = msg(&Dataset::default().to_npz_bytes().unwrap());
    assert!(e.contains("no samples"), "{e}");
}

#[test]
fn csv_round_trip() {
    let mut s = Sample::from_paths("c,1", surface_paths(&arc(), 0.0175, 3, 8, 256));
    s.paths[1][3] = None;
    s.pressure = vec![23_000.0, 0.0, 1.0 / 3.0];
    s.gravity = Vector3::new(0.0, -9.81, 0.0);
    let mut b = Sample::from_paths("c2", surface_paths(&arc(), 0.0175, 3, 8, 256));
    b.backbone = Some((0..5).map(|i| arc().eval(i as f64 / 4.0)).collect());
    b.pressure = vec![0.0, 1.0, 2.0];
    let d = Dataset {
        source: serde_json::json!({}).into(),
        samples: vec![s, b],
        failed: vec![],
    };
    let (samples, points) = d.to_csv_strings().unwrap();
    let back = Dataset::from_csv_str(&samples, &points).unwrap();
    assert!(back.rejected.is_empty(), "{:?}", back.rejected);
    assert_eq!(back.dataset.samples, d.samples);
    let mut with_inputs = d.clone();
    with_inputs.samples[1].inputs = vec![1.0];
    let e = with_inputs.to_csv_strings().unwrap_err();
    assert!(e.contains("sample 1 (\"c2\") has inputs"), "{e}");
}

/// The CSV pair read as it streams in (`from_csv_readers`, through a checking `Utf8Reader`)
/// gives what the whole-text reader gives — rows in any order, absent rows, a backbone, a
/// byte-order mark —, and a byte that is not UTF-8 is refused at its offset in the file.
#[test]
fn csv_read_as_a_stream_equals_the_text_reader_and_names_a_bad_byte() {
    use softkin::files::Utf8Reader;
    let mut s = Sample::from_paths("é1", surface_paths(&arc(), 0.0175, 3, 8, 256));
    s.paths[2][5] = None;
    s.pressure = vec![1.5, 0.0, 2.0];
    let mut b = Sample::from_paths("b", surface_paths(&arc(), 0.0175, 3, 8, 256));
    b.backbone = Some((0..5).map(|i| arc().eval(i as f64 / 4.0)).collect());
    b.pressure = vec![0.0, 1.0, 2.0];
    let d = Dataset {
        source: serde_json::json!({}).into(),
        samples: vec![s, b],
        failed: vec![],
    };
    let (samples, points) = d.to_csv_strings().unwrap();
    // Rows in reverse order (the header first), one row dropped (an absent point is a missing
    // marker, as the text reader reads it), and a byte-order mark on samples.csv.
    let mut lines: Vec<&str> = points.lines().collect();
    let header = lines.remove(0);
    let dropped = lines.iter().position(|l| l.starts_with("b,1,3,")).unwrap();
    lines.remove(dropped);
    lines.reverse();
    let points = format!("{header}\n{}\n", lines.join("\n"));
    let samples = format!("\u{feff}{samples}");
    let text = Dataset::from_csv_str(&samples, &points).unwrap();
    let stream = Dataset::from_csv_readers(
        Utf8Reader::new(samples.as_bytes()),
        Utf8Reader::new(points.as_bytes()),
    )
    .unwrap();
    assert!(text.rejected.is_empty(), "{:?}", text.rejected);
    assert_eq!(stream.dataset.samples, text.dataset.samples);
    assert_eq!(stream.dataset.samples[1].paths[1][3], None);
    assert_eq!(stream.dataset.samples[0].id, "é1");
    assert_eq!(stream.dataset.samples[1].backbone, d.samples[1].backbone);
    // A Latin-1 byte in points.csv, after the first 64 KiB so that it falls in a later read.
    let mut bytes = points.clone().into_bytes();
    let filler: String = (0..6000).map(|i| format!("b,9,{i},0,0,0\n")).collect();
    let at = bytes.len() + filler.len() + 2;
    bytes.extend_from_slice(filler.as_bytes());
    bytes.extend_from_slice(b"b,\xe9,0,0,0,0\n");
    assert!(at > 64 * 1024);
    let e = Dataset::from_csv_readers(
        Utf8Reader::new(samples.as_bytes()),
        Utf8Reader::new(&bytes[..]),
    )
    .unwrap_err()
    .to_string();
    assert_eq!(
        e,
        format!("points.csv: byte {at} (0xe9) is not UTF-8; softkin reads UTF-8 text (re-save the file as UTF-8)")
    );
}

#[test]
fn fit_dataset_keeps_the_bookkeeping_of_rejections() {
    // Sample 0 good, 1 rejected by the reader (2 paths), 2 not condensable (a missing tip
    // marker), 3 good.
    let good = |id: &str| {
        let mut s = Sample::from_paths(id, surface_paths(&arc(), 0.0175, 3, 8, 256));
        s.pressure = vec![1.0, 2.0, 3.0];
        s
    };
    let mut no_tip = good("c2");
    no_tip.paths[1][7] = None;
    let mut d = Dataset {
        source: serde_json::json!({}).into(),
        samples: vec![good("c0"), good("c1"), no_tip, good("c3")],
        failed: vec![],
    };
    d.samples[1].paths.pop();
    let loaded = Dataset::from_json_str(&d.to_json_string()).unwrap();
    assert_eq!(loaded.rejected.len(), 1);
    let count = std::sync::atomic::AtomicUsize::new(0);
    let tick = || {
        count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    };
    let file = softkin::fit_dataset(
        &loaded,
        Model::Pcc,
        &FitOptions::default(),
        serde_json::json!({"file": "x.json"}),
        &tick,
    );
    assert_eq!(count.into_inner(), 3);
    let ids: Vec<&str> = file.samples.iter().map(|f| f.id.as_str()).collect();
    assert_eq!(ids, ["c0", "c3"]);
    let rejected: Vec<(usize, &str)> = file
        .rejected
        .iter()
        .map(|r| (r.index, r.reason.as_str()))
        .collect();
    assert_eq!(rejected[0].0, 1);
    assert!(rejected[0].1.contains("path(s) given"), "{rejected:?}");
    assert_eq!(rejected[1].0, 2);
    assert!(
        rejected[1].1.contains("tip point (point 7) is missing"),
        "{rejected:?}"
    );
    assert_eq!(file.dataset["file"], "x.json");
}

/// Every fault the CSV pair can have: a header fault or an orphan point refuses the file with
/// its file and line; a fault in a row rejects that row's sample with the line, and the other
/// samples are read.
#[test]
fn csv_faults_name_the_file_and_line() {
    let points_ok = "id,path,point,x,y,z\n";
    let refused = |samples: &str, points: &str| -> String {
        match Dataset::from_csv_str(samples, points) {
            Err(e) => e.to_string(),
            Ok(l) => panic!("accepted: {:?}", l.rejected),
        }
    };
    for (samples, points, expected) in [
        (
            "id,p0,q\n",
            points_ok,
            "samples.csv: line 1: unknown column \"q\"",
        ),
        (
            "p0,p1\n",
            points_ok,
            "samples.csv: line 1: the header has no id column",
        ),
        (
            "id,p0,p2\n",
            points_ok,
            "samples.csv: line 1: pressure columns must be p0, p1, … without gaps",
        ),
        (
            "id,gx,gy\n",
            points_ok,
            "samples.csv: line 1: give all three gravity columns gx, gy, gz or none",
        ),
        (
            "id,p0\na,1\n,2\n",
            points_ok,
            "samples.csv: line 3: the id is empty",
        ),
        ("id,p0\n", points_ok, "the dataset has no samples"),
        (
            "id,p0\na,1\n",
            "id,path,point,x,y\n",
            "points.csv: line 1: the header has no z column (expected id,path,point,x,y,z)",
        ),
        (
            "id,p0\na,1\n",
            "id,path,point,x,y,z\na,0,0,0,0,0\nb,0,0,0,0,0\nb,0,1,0,0,0\n",
            "points.csv: line 3: id \"b\" is not listed in samples.csv",
        ),
    ] {
        let e = refused(samples, points);
        assert!(e.starts_with(expected), "{samples:?}: {e}");
    }
    // Row faults: each rejects its own sample only. Sample `ok` has three straight paths.
    let mut samples = String::from("id,p0,gx,gy,gz\nok,1,0,0,0\n");
    let mut points = String::from("id,path,point,x,y,z\n");
    let straight = |id: &str, points: &mut String| {
        for k in 0..3 {
            let a = softkin::path_angle(k, 3);
            for j in 0..5 {
                let (x, y) = (0.01 * a.cos(), 0.01 * a.sin());
                points.push_str(&format!("{id},{k},{j},{x},{y},{}\n", 0.02 * j as f64));
            }
        }
    };
    straight("ok", &mut points);
    let faults = [
        (
            "nan",
            "nan,x,0,0,0",
            "",
            "samples.csv line 3: p0 is \"x\", not a finite number",
        ),
        (
            "dup",
            "ok,1,0,0,0",
            "",
            "samples.csv line 4: id is used by an earlier row; ids must be unique",
        ),
        (
            "none",
            "none,1,0,0,0",
            "",
            "points.csv has no points for this sample",
        ),
        (
            "farpath",
            "farpath,1,0,0,0",
            "farpath,5000,0,0,0,0",
            "is \"5000\"; it must be a path number 0, 1, 2, … (fewer than 1000)",
        ),
        (
            "path",
            "path,1,0,0,0",
            "path,7x,0,0,0,0",
            "is \"7x\"; it must be a path number",
        ),
        (
            "point",
            "point,1,0,0,0",
            "point,0,-1,0,0,0",
            "point is \"-1\"; it must be a 0-based index",
        ),
        (
            "coord",
            "coord,1,0,0,0",
            "coord,0,0,0,1e9,0",
            "y is \"1e9\", not a finite coordinate in metres",
        ),
        (
            "twice",
            "twice,1,0,0,0",
            "twice,0,0,0,0,0\ntwice,0,0,0,0,0",
            "a second row for path 0, point 0",
        ),
        (
            "tip",
            "tip,1,0,0,0",
            "tip,backbone,0,0,0,0\ntip,backbone,1,,,",
            "the backbone's tip point is a missing marker",
        ),
    ];
    for (_, row, point_rows, _) in &faults {
        samples.push_str(row);
        samples.push('\n');
        if !point_rows.is_empty() {
            points.push_str(point_rows);
            points.push('\n');
        }
    }
    straight("nan", &mut points);
    let loaded = Dataset::from_csv_str(&samples, &points).unwrap();
    assert_eq!(loaded.dataset.samples.len(), 1);
    assert_eq!(loaded.dataset.samples[0].id, "ok");
    assert_eq!(loaded.dataset.samples[0].paths.len(), 3);
    assert_eq!(loaded.rejected.len(), faults.len());
    for (r, (id, _, _, reason)) in loaded.rejected.iter().zip(&faults) {
        let expected_id = if *id == "dup" { "ok" } else { id };
        assert_eq!(r.id.as_deref(), Some(expected_id));
        assert!(r.reason.contains(reason), "{id}: {}", r.reason);
    }
    // Rejections are in file order, with the 0-based row position.
    let indices: Vec<usize> = loaded.rejected.iter().map(|r| r.index).collect();
    assert_eq!(indices, (1..=faults.len()).collect::<Vec<_>>());
    // Points rows for a line number check: the `path` fault is on its own line.
    let path_line = points.lines().position(|l| l.starts_with("path,")).unwrap() + 1;
    let r = loaded
        .rejected
        .iter()
        .find(|r| r.id.as_deref() == Some("path"))
        .unwrap();
    assert!(
        r.reason
            .starts_with(&format!("points.csv line {path_line}: ")),
        "{}",
        r.reason
    );
}

#[test]
fn robot_samples_round_trip_and_refuse_one_actuator_use() {
    let seg = |dz: f64| Segment {
        paths: surface_paths(&arc(), 0.0175, 3, 6, 64)
            .into_iter()
            .map(|p| p.into_iter().map(|q| Some(q + Vector3::z() * dz)).collect())
            .collect(),
        ..Default::default()
    };
    let mut s = Sample::from_segments("r1", vec![seg(0.0), seg(0.1)]);
    s.pressure = vec![1e4, 0.0, 0.0, 0.0, 2e4, 0.0];
    s.gravity = Vector3::new(0.0, 0.0, 9.81);
    s.segments[1].paths[2][1] = None;
    s.segments[1].base_frame = Some(Frame::translation(0.0, 0.0, 0.1));
    s.segments[0].backbone = Some(vec![Point3::origin(), Point3::new(0.0, 0.0, 0.1)]);
    let d = Dataset {
        samples: vec![s.clone()],
        ..Default::default()
    };
    let back = Dataset::from_json_str(&d.to_json_string()).unwrap();
    assert!(back.rejected.is_empty(), "{:?}", back.rejected);
    assert_eq!(back.dataset.samples[0], s);
    assert!(back.dataset.samples[0].is_robot());
    // One-actuator stages say what the sample is instead of fitting nothing.
    let e = fit_sample(&s, Model::Pcc, &FitOptions::default()).unwrap_err();
    assert!(e.to_string().contains("robot of 2 segment(s)"), "{e}");
    // NPZ holds robots of one shape: segment_paths (N, S, k, n, 3) and friends; a segment
    // without a backbone is a row of NaN.
    let mut other = d.clone();
    other.samples[0].segments[1].paths[0].pop();
    let e = other.to_npz_bytes().unwrap_err();
    assert!(
        e.starts_with(
            "sample 0 (\"r1\"), segment 1 differs from sample 0's segment 0 in its points per path"
        ),
        "{e}"
    );
    let back = Dataset::from_npz_bytes(&d.to_npz_bytes().unwrap()).unwrap();
    let segs = &back.dataset.samples[0].segments;
    assert_eq!(segs[0].backbone, d.samples[0].segments[0].backbone);
    assert_eq!(segs[1].backbone, None);
    let mut same = d.clone();
    same.samples[0].segments[0].backbone = None;
    let back = Dataset::from_npz_bytes(&same.to_npz_bytes().unwrap()).unwrap();
    assert!(back.rejected.is_empty(), "{:?}", back.rejected);
    let (a, b) = (&same.samples[0], &back.dataset.samples[0]);
    assert_eq!(a.segments[1].paths, b.segments[1].paths);
    assert_eq!(a.pressure, b.pressure);
    assert!(b.segments[0].base_frame.is_none());
    let (fa, fb) = (
        a.segments[1].base_frame.unwrap(),
        b.segments[1].base_frame.unwrap(),
    );
    assert!((fa.translation.vector - fb.translation.vector).norm() < 1e-15);
    // A sample that is both kinds is refused by every writer (no reader would take it back).
    let mut both = same.clone();
    both.samples[0].backbone = Some(vec![Point3::origin(), Point3::new(0.0, 0.0, 0.1)]);
    for e in [
        both.check_kinds().unwrap_err(),
        both.to_csv_strings().unwrap_err(),
        both.to_npz_bytes().unwrap_err(),
    ] {
        assert!(
            e.starts_with("sample 0 (\"r1\") has both segments (a robot) and top-level"),
            "{e}"
        );
    }
    // A bad value in a segment rejects the sample, naming the array and its place.
    let mut bad = same.clone();
    bad.samples[0].segments[1].paths[0][2] = Some(Point3::new(f64::NAN, 0.0, 0.0));
    let back = Dataset::from_npz_bytes(&bad.to_npz_bytes().unwrap()).unwrap();
    assert!(
        back.rejected[0]
            .reason
            .starts_with("segment_paths[0][1][0][2][0] is NaN while the point's other"),
        "{:?}",
        back.rejected
    );
    // The CSV pair holds robots with a segment column (frames aside).
    let e = d.to_csv_strings().unwrap_err();
    assert!(e.contains("segment 1 has a tip_frame or base_frame"), "{e}");
    let mut plain = d.clone();
    plain.samples[0].segments[1].base_frame = None;
    let (samples_csv, points_csv) = plain.to_csv_strings().unwrap();
    assert!(points_csv.starts_with("id,segment,path,point,x,y,z\nr1,0,0,0,"));
    let back = Dataset::from_csv_str(&samples_csv, &points_csv).unwrap();
    assert!(back.rejected.is_empty(), "{:?}", back.rejected);
    assert_eq!(back.dataset.samples[0], plain.samples[0]);
    // One kind per CSV file.
    let mut mixed = plain.clone();
    mixed.samples.push(Sample::from_backbone(
        "one",
        vec![Point3::origin(), Point3::new(0.0, 0.0, 0.1)],
    ));
    let e = mixed.to_csv_strings().unwrap_err();
    assert!(
        e.contains("sample 1 (\"one\") is one actuator's where others are robots'"),
        "{e}"
    );
    // A gap in the segments, a bad segment number: the sample is rejected by line.
    let samples_csv = "id\nr\ns\n";
    let points_csv = "id,segment,path,point,x,y,z\nr,0,backbone,0,0,0,0\nr,0,backbone,1,0,0,0.1\n\
                      r,2,backbone,0,0,0,0.1\nr,2,backbone,1,0,0,0.2\ns,x,backbone,0,0,0,0\n";
    let back = Dataset::from_csv_str(samples_csv, points_csv).unwrap();
    let reasons: Vec<String> = back.rejected.iter().map(|r| r.to_string()).collect();
    assert_eq!(reasons.len(), 2, "{reasons:?}");
    assert!(
        reasons[0].contains("rows for segment 2 but none for segment 1"),
        "{reasons:?}"
    );
    assert!(
        reasons[1].contains("points.csv line 6: segment is \"x\""),
        "{reasons:?}"
    );
}

#[test]
fn bad_robot_samples_are_rejected_naming_the_segment() {
    let text = r#"{"format": "softkin-dataset", "version": 1, "samples": [
        {"id": "ok", "segments": [{"backbone": [[0,0,0],[0,0,0.1]]}, {"backbone": [[0,0,0.1],[0,0,0.2]], "base_frame": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0.1,1]}]},
        {"id": "empty", "segments": []},
        {"id": "both", "paths": [], "backbone": [[0,0,0],[0,0,0.1]], "segments": [{"backbone": [[0,0,0],[0,0,0.1]]}]},
        {"id": "uneven", "segments": [{"backbone": [[0,0,0],[0,0,0.1]]}, {"paths": [[[0,0,0],[0,0,1]], [[0,0,0]], [[0,0,0],[0,0,1]]]}]},
        {"id": "nan", "segments": [{"backbone": [[0,0,0],[0,0,"x"]]}]},
        {"id": "frame", "segments": [{"backbone": [[0,0,0],[0,0,0.1]], "base_frame": [1,0,0]}]},
        {"id": "key", "segments": [{"backbone": [[0,0,0],[0,0,0.1]], "pressure": [1]}]},
        {"id": "bare", "segments": [{}]}
    ]}"#;
    let d = Dataset::from_json_str(text).unwrap();
    assert_eq!(d.dataset.samples.len(), 1);
    assert_eq!(d.dataset.samples[0].segments.len(), 2);
    let reasons: Vec<String> = d.rejected.iter().map(|r| r.to_string()).collect();
    let want = [
        "sample 1 (\"empty\"): segments is an empty list",
        "sample 2 (\"both\"): the sample has both `segments` (a robot) and a top-level `paths`",
        "sample 3 (\"uneven\"): segments[1].paths[1] has 1 points but paths[0] has 2",
        "sample 4 (\"nan\"): segments[0].backbone[1][2] must be a finite number",
        "sample 5 (\"frame\"): segments[0].base_frame must be a 4×4 matrix as 16 numbers",
        "sample 6 (\"key\"): segments[0] has the key \"pressure\"",
        "sample 7 (\"bare\"): segments[0]: the segment has neither",
    ];
    for w in want {
        assert!(
            reasons.iter().any(|r| r.starts_with(w)),
            "no rejection {w:?} in {reasons:#?}"
        );
    }
}

/// A nearly straight segment of a hanging robot (0.1 mm of bending on 103 mm): the deviation
/// hardly depends on the spline's scales there, and the unbounded fit ran away to a spline that
/// overshoots the tip and folds back onto the line (m0 = 61 m, m1 = 306 m; its frames then turned
/// a chain built on it by 7.7 mm). The fit is redone within the fold-free box m ≤ 3ℓ and says so.
#[test]
fn a_nearly_straight_backbone_is_refitted_without_folding() {
    let loaded =
        Dataset::from_json_str(&String::from_utf8(data("near-straight-segment.json")).unwrap())
            .unwrap();
    let sample = &loaded.dataset.samples[0];
    let fit = fit_sample(sample, Model::Hermite, &FitOptions::default()).unwrap();
    assert!(
        fit.warnings
            .iter()
            .any(|w| w.contains("refitted with m0, m1 ≤ 3×")),
        "{:?}",
        fit.warnings
    );
    let (backbone, _) = sample.condense().unwrap();
    let length = backbone.length();
    let softkin::Params::Hermite { m0, m1, .. } = fit.params else {
        panic!()
    };
    assert!(m0 <= 3.0 * length && m1 <= 3.0 * length, "m0 {m0} m1 {m1}");
    let config = fit.params.configuration().unwrap();
    // A spline about as long as the backbone, close to it, ending on it with its tangent.
    let arclen = softkin::Curve::arclen(&config, 1e-12);
    assert!((arclen / length - 1.0).abs() < 1e-3, "{arclen} vs {length}");
    assert!(fit.mean_deviation < 2e-5, "{:e}", fit.mean_deviation);
    assert!(fit.tip_position_error < 1e-12 && fit.tip_error_deg.tangent < 1e-9);
    // Its tip frame is the reference's to the data's own noise, not turned by a loop.
    assert!(
        fit.tip_error_deg.normal.unwrap() < 0.05,
        "{:?}",
        fit.tip_error_deg
    );
}

/// Gravity has its own bound, 100 g in m/s², not the 10 m of a coordinate: a centrifuge's 15 m/s²
/// reads, a gravity in mm/s² is named.
#[test]
fn gravity_is_bounded_in_metres_per_second_squared() {
    let with = |g: &str| {
        format!(
            r#"{{"format": "softkin-dataset", "version": 1, "source": {{}}, "samples": [
            {{"id": "a", "gravity": {g}, "backbone": [[0, 0, 0], [0, 0, 0.1]]}}]}}"#
        )
    };
    let d = Dataset::from_json_str(&with("[0, -15, 0]")).unwrap();
    assert!(d.rejected.is_empty(), "{:?}", d.rejected);
    assert_eq!(d.dataset.samples[0].gravity.y, -15.0);
    let e = Dataset::from_json_str(&with("[0, -9810, 0]")).unwrap();
    assert_eq!(e.dataset.samples.len(), 0);
    let why = e.rejected[0].to_string();
    assert!(
        why.contains("gravity[1] is -9.81e3 m/s²; gravity is in m/s² and at most 100 g"),
        "{why}"
    );
}

/// Both CSV readers judge a sample alike: an implausible pressure is rejected from text as from
/// a stream.
#[test]
fn both_csv_readers_reject_an_implausible_pressure() {
    let samples = "id,p0\na,1e9\nb,2e4\n";
    let points = "id,path,point,x,y,z\na,backbone,0,0,0,0\na,backbone,1,0,0,0.1\n\
                  b,backbone,0,0,0,0\nb,backbone,1,0,0,0.1\n";
    let text = Dataset::from_csv_str(samples, points).unwrap();
    let stream = Dataset::from_csv_readers(samples.as_bytes(), points.as_bytes()).unwrap();
    assert_eq!(text, stream);
    assert_eq!(text.dataset.samples.len(), 1);
    assert_eq!(text.rejected.len(), 1, "{:?}", text.rejected);
}
