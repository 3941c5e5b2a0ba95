//! Learning a robot: a chain of three arcs whose curvatures and bending planes are smooth
//! functions of three inputs, mounted 60° apart on 10 mm connectors — the targets (PCC fits of
//! exact arcs) and the mountings are known exactly.

use softkin::{
    surface_paths, CcArc, Chain, Configuration, Dataset, FitOptions, Frame, Model, Mounting,
    Sample, Segment,
};
use softkin_learn::{
    evaluate_robot_model, Networks, RobotModel, RobotTrainingSet, TrainParams, ROBOT_FILE,
};
use softkin_sim::latin_hypercube;

fn mounting() -> Frame {
    Mounting {
        twist: 60f64.to_radians(),
        offset: 0.01,
    }
    .frame()
}

/// The arcs of the inputs `p` (each in [0, 1]).
fn arcs(p: &[f64]) -> Vec<CcArc> {
    (0..3)
        .map(|k| CcArc {
            kappa: 2.0 + 4.0 * p[k],
            phi: 0.4 + 0.3 * p[(k + 1) % 3],
            length: 0.1,
        })
        .collect()
}

fn robot_sample(id: String, p: &[f64]) -> Sample {
    let arcs = arcs(p);
    let chain = Chain::new(
        arcs.iter().map(|a| Configuration::Pcc(*a)).collect(),
        vec![mounting(); 2],
    )
    .unwrap();
    let mut s = Sample::from_paths(id, Vec::new());
    s.pressure = p.iter().map(|x| x * 20_000.0).collect();
    s.segments = arcs
        .iter()
        .zip(chain.base_frames())
        .map(|(a, base)| Segment {
            paths: surface_paths(a, 0.0175, 3, 16, 64)
                .into_iter()
                .map(|path| path.into_iter().map(|x| Some(base * x)).collect())
                .collect(),
            ..Default::default()
        })
        .collect();
    s
}

fn dataset(n: usize, seed: u64) -> Dataset {
    Dataset {
        source: serde_json::json!({ "kind": "test", "seed": seed }).into(),
        samples: latin_hypercube(n, &[(0.0, 1.0); 3], seed)
            .iter()
            .enumerate()
            .map(|(i, p)| robot_sample(format!("r{seed}-{i:03}"), p))
            .collect(),
        failed: vec![],
    }
}

fn params() -> TrainParams {
    TrainParams {
        hidden: vec![32, 32],
        epochs: 1500,
        patience: 300,
        seed: 5,
        ..TrainParams::default()
    }
}

#[test]
fn a_robot_is_learned_with_one_network_or_one_per_segment_and_chained_on_its_mountings() {
    let train = dataset(150, 1);
    let test = dataset(40, 2);
    let options = FitOptions::default();
    let set = RobotTrainingSet::from_dataset(&train, Model::Pcc, &options).unwrap();
    assert_eq!((set.len(), set.segments()), (150, 3));
    assert!(set.rejected().is_empty());
    assert_eq!(set.training_set().output_len(), 9);
    let names = set.training_set().output_names();
    assert!(
        names[0].starts_with("s0.") && names[3].starts_with("s1.") && names[8].starts_with("s2.")
    );
    // How far the held-out robots' ends lie from their mean: what predicting one shape errs.
    let ends: Vec<softkin::Vector3> = test
        .samples
        .iter()
        .map(|s| {
            let c = arcs(&s.pressure.iter().map(|p| p / 20_000.0).collect::<Vec<_>>());
            Chain::new(
                c.iter().map(|a| Configuration::Pcc(*a)).collect(),
                vec![mounting(); 2],
            )
            .unwrap()
            .end_pose()
            .translation
            .vector
        })
        .collect();
    let mean = ends.iter().sum::<softkin::Vector3>() / ends.len() as f64;
    let spread = ends.iter().map(|e| (e - mean).norm()).sum::<f64>() / ends.len() as f64;
    assert!(spread > 0.02, "{spread}");
    let dir = tempfile::tempdir().unwrap();
    for networks in [Networks::One, Networks::PerSegment] {
        let mut epochs = [0usize; 3];
        let model =
            RobotModel::train(&set, &params(), networks, |net, _| epochs[net] += 1).unwrap();
        let meta = model.metadata();
        assert_eq!(
            model.networks().len(),
            if networks == Networks::One { 1 } else { 3 }
        );
        assert!(epochs[0] > 0 && (networks == Networks::One) == (epochs[2] == 0));
        // The mean measured mounting is the exact one, and the samples agree on it.
        for m in model.mountings() {
            assert!((m.translation.vector - mounting().translation.vector).norm() < 1e-12);
            assert!(m.rotation.angle_to(&mounting().rotation) < 1e-10);
        }
        assert!(
            meta.mounting_spread.max_angle_deg < 1e-8 && meta.mounting_spread.max_offset < 1e-10
        );
        // The predicted robot is the predicted configurations chained on those mountings.
        let p = &test.samples[7].pressure;
        let configs = model.predict(p).unwrap();
        let end = Chain::new(configs, model.mountings().to_vec())
            .unwrap()
            .end_pose();
        let chained = model.chain(p).unwrap().end_pose();
        assert!((end.translation.vector - chained.translation.vector).norm() < 1e-15);
        // Held out: several times below the spread of the ends (36 mm; the networks reach 3–4
        // mm here, small and quickly trained).
        let e = evaluate_robot_model(&model, &test, &options).unwrap();
        assert_eq!((e.samples.len(), e.per_segment.len()), (40, 3));
        assert!(e.rejected.is_empty());
        let end_error = e.chained.tip_position_error.mean;
        assert!(
            end_error < 0.15 * spread,
            "{networks:?}: {end_error:e} against {spread:e}"
        );
        assert!(
            e.chained.mean_deviation.mean < end_error,
            "{:e}",
            e.chained.mean_deviation.mean
        );
        // The chain propagates the lower segments' errors: its end errs more than any segment's
        // own tip.
        let own = e
            .per_segment
            .iter()
            .map(|s| s.tip_position_error.mean)
            .fold(0.0, f64::max);
        assert!(end_error > own, "{end_error:e} vs {own:e}");
        // Saved and loaded back, the same model.
        let folder = dir.path().join(networks.name());
        model.save(&folder).unwrap();
        assert!(RobotModel::is_robot_model(&folder));
        let back = RobotModel::load(&folder).unwrap();
        assert_eq!(back, model);
        assert_eq!(
            back.predict_params(p).unwrap(),
            model.predict_params(p).unwrap()
        );
    }
}

#[test]
fn robot_datasets_and_model_folders_that_do_not_fit_are_refused_by_name() {
    let options = FitOptions::default();
    let mut mixed = dataset(12, 3);
    mixed.samples[4].segments.pop();
    let e = RobotTrainingSet::from_dataset(&mixed, Model::Pcc, &options).unwrap_err();
    assert!(
        e.to_string()
            .contains("sample \"r3-004\" has 2 segments but sample \"r3-000\" has 3"),
        "{e}"
    );
    let mut one = dataset(12, 3);
    one.samples[0].segments.clear();
    let e = RobotTrainingSet::from_dataset(&one, Model::Pcc, &options).unwrap_err();
    assert!(
        e.to_string().contains("sample \"r3-000\" has no segments"),
        "{e}"
    );

    let set = RobotTrainingSet::from_dataset(&dataset(30, 4), Model::Pcc, &options).unwrap();
    let quick = TrainParams {
        epochs: 5,
        ..params()
    };
    let model = RobotModel::train(&set, &quick, Networks::PerSegment, |_, _| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("m");
    model.save(&folder).unwrap();
    let robot_json = folder.join(ROBOT_FILE);
    let good = std::fs::read_to_string(&robot_json).unwrap();
    let refused = |text: &str| -> String {
        std::fs::write(&robot_json, text).unwrap();
        RobotModel::load(&folder).unwrap_err().to_string()
    };
    let e = refused(&good.replace("\"version\": 1", "\"version\": 9"));
    assert!(
        e.contains("robot model format version 9; this softkin reads version 1"),
        "{e}"
    );
    let e = refused(&good.replace("softkin-robot-model", "softkin-model"));
    assert!(e.contains("is not a softkin robot model"), "{e}");
    let e = refused(&good.replace("\"segment-1\"", "\"../elsewhere\""));
    assert!(
        e.contains("\"../elsewhere\" is not a folder name inside the model folder"),
        "{e}"
    );
    let e = refused(&good.replace("\"segments\": 3", "\"segments\": 100000000"));
    assert!(e.contains("100000000 segments; a robot has 1 to 64"), "{e}");
    let e = refused(&good.replacen("fnv1a64:", "fnv1a64:0", 1));
    assert!(e.contains("is not the one it was saved with"), "{e}");
    let e = refused(&good.replace("\"segments\": 3", "\"segments\": 2"));
    assert!(
        e.contains("3 networks (3 folders) for a robot model of 2 segments"),
        "{e}"
    );
    std::fs::write(&robot_json, &good).unwrap();
    std::fs::remove_file(folder.join("segment-2").join(softkin_learn::WEIGHTS_FILE)).unwrap();
    let e = RobotModel::load(&folder).unwrap_err().to_string();
    assert!(
        e.contains("segment-2") && e.contains("model.safetensors"),
        "{e}"
    );
    let e = RobotModel::load(dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("has no robot.json: it is not a robot model"),
        "{e}"
    );
    // A folder is one model or the other: saving either kind over the other removes its files.
    std::fs::write(&robot_json, &good).unwrap();
    let net = model.networks()[0].clone();
    net.save(&folder).unwrap();
    assert!(!RobotModel::is_robot_model(&folder));
    assert_eq!(softkin_learn::TrainedModel::load(&folder).unwrap(), net);
    let whole = RobotModel::train(&set, &quick, Networks::One, |_, _| {}).unwrap();
    whole.save(&folder).unwrap();
    assert!(!folder.join(softkin_learn::METADATA_FILE).exists());
    assert!(!folder.join(softkin_learn::WEIGHTS_FILE).exists());
    assert_eq!(RobotModel::load(&folder).unwrap(), whole);
}
