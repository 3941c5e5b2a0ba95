//! Learning the built-in simulator's pressure → shape map, judged by the shape error of the
//! predicted configurations on held-out load cases; and the bad-input errors.

use softkin::{fit_sample, Dataset, FitOptions, Model, Point3, Sample, Vector3};
use softkin_learn::{
    evaluate_model, shape_spread, InputKind, LearnError, TrainParams, TrainedModel, TrainingSet,
};
use softkin_sim::{default_design, latin_hypercube, LoadCase, Simulator, SolveOptions};

const GRAVITY: [f64; 3] = [0.0, -9.81, 0.0];
/// The built-in actuator's working range: each chamber in [0, 220 mbar] (a single chamber bends it
/// ~97° at 220 mbar without gravity; under gravity −y it hangs ~80° from the vertical).
const P_MAX: f64 = 22_000.0;

fn sample(id: String, pressure: Vec<f64>, gravity: [f64; 3], sim: &Simulator) -> Sample {
    let case = LoadCase::pressures(pressure.clone()).with_gravity(gravity);
    let sol = sim.solve(&case).expect("the simulator solves the case");
    Sample {
        id,
        pressure,
        inputs: vec![],
        gravity: Vector3::from(gravity),
        paths: sol
            .paths
            .iter()
            .map(|p| p.iter().map(|&q| Some(Point3::from(q))).collect())
            .collect(),
        backbone: None,
        tip_frame: None,
        segments: Vec::new(),
    }
}

/// A Latin-hypercube sweep over the three chamber pressures in [0, 220 mbar] with gravity −y.
fn sweep(n: usize, seed: u64) -> Dataset {
    let sim = Simulator::new(&default_design(), &SolveOptions::default()).unwrap();
    let samples = latin_hypercube(n, &[(0.0, P_MAX); 3], seed)
        .into_iter()
        .enumerate()
        .map(|(i, p)| sample(format!("case-{seed}-{i:04}"), p, GRAVITY, &sim))
        .collect();
    Dataset {
        source: serde_json::json!({ "kind": "simulate", "design": "default", "seed": seed }).into(),
        samples,
        failed: vec![],
    }
}

fn train_params() -> TrainParams {
    TrainParams {
        hidden: vec![32, 32],
        epochs: 800,
        patience: 100,
        seed: 11,
        ..TrainParams::default()
    }
}

#[test]
fn predicts_held_out_simulator_cases_well_below_the_spread() {
    let train = sweep(300, 1);
    let test = sweep(60, 2);
    let options = FitOptions::default();
    let spread = shape_spread(&test).unwrap();
    let tip_spread = {
        let tips: Vec<Vector3> = test
            .samples
            .iter()
            .map(|s| s.condense().unwrap().0.tip().unwrap().coords)
            .collect();
        let mean = tips.iter().sum::<Vector3>() / tips.len() as f64;
        tips.iter().map(|t| (t - mean).norm()).sum::<f64>() / tips.len() as f64
    };
    eprintln!(
        "test set: spread {:.2} mm (mean distance of a backbone from the mean backbone), \
         tip spread {:.2} mm",
        spread * 1e3,
        tip_spread * 1e3
    );
    for model in [Model::Pcc, Model::Hermite] {
        let set = TrainingSet::from_dataset(&train, model, &options).unwrap();
        assert!(set.rejected().is_empty(), "{:?}", set.rejected());
        assert_eq!(set.input_spec().kind, InputKind::Pressure);
        assert!(
            !set.input_spec().gravity_input,
            "constant gravity is no input"
        );
        assert_eq!(set.input_spec().gravity, Some(GRAVITY));
        let trained = softkin_learn::fit(&set, &train_params()).unwrap();
        trained.require_representation(model).unwrap();
        let eval = evaluate_model(&trained, &test, &options).unwrap();
        assert_eq!(eval.samples.len(), 60);
        // The floor: the fitted configurations' own error on the test set.
        let floor = test
            .samples
            .iter()
            .map(|s| fit_sample(s, model, &options).unwrap().mean_deviation)
            .sum::<f64>()
            / 60.0;
        let s = &eval.summary;
        eprintln!(
            "{model}: {} epochs (best {}); held-out mean deviation mean {:.3} mm, median {:.3}, \
             p95 {:.3}, max {:.3} (fit floor {:.3} mm); tip position error mean {:.3} mm, \
             p95 {:.3}; tip tangent error mean {:.2}°",
            trained.metadata().training.epochs_run,
            trained.metadata().training.best_epoch,
            s.mean_deviation.mean * 1e3,
            s.mean_deviation.median * 1e3,
            s.mean_deviation.p95 * 1e3,
            s.mean_deviation.max * 1e3,
            floor * 1e3,
            s.tip_position_error.mean * 1e3,
            s.tip_position_error.p95 * 1e3,
            s.tip_tangent_deg.mean,
        );
        // What learning adds to the representation's own error is small against the spread
        // (on the soft default under gravity: 0.26 mm for the spline against a spread of 3.1 mm,
        // BENCHMARKS.md)…
        assert!(
            s.mean_deviation.mean < floor + 0.1 * spread,
            "{model}: mean deviation {:.3e} m, fit floor {floor:.3e} m, spread {spread:.3e} m",
            s.mean_deviation.mean
        );
        // …and the spline's shape error is a fraction of the spread, and of the arc's. A
        // single arc cannot follow the sag under gravity: pcc's error is its fit floor (11.9 mm
        // here, four times the spread), which says nothing about the learning.
        if model == Model::Hermite {
            assert!(
                s.mean_deviation.mean < 0.25 * spread,
                "{model}: mean deviation {:.3e} m against a spread of {spread:.3e} m",
                s.mean_deviation.mean
            );
            // Trained on the shape error, the spline comes close to what the representation
            // allows even from 300 samples and a small network (1.21× the floor; the parameter
            // loss gives 1.8× on twice the data: BENCHMARKS.md, "The training regime").
            assert!(
                s.mean_deviation.mean < 1.3 * floor,
                "{model}: mean deviation {:.3e} m, fit floor {floor:.3e} m",
                s.mean_deviation.mean
            );
        }
        // A tip to control with: a tenth of a millimetre on a 97 mm actuator (measured 0.023 mm
        // for pcc, 0.053 mm for the spline).
        assert!(
            s.tip_position_error.mean < 1e-4,
            "{model}: tip error {:.3e} m",
            s.tip_position_error.mean
        );
        let reported = s.fit_mean_deviation.as_ref().map_or(f64::NAN, |f| f.mean);
        assert!(
            (reported - floor).abs() <= 1e-12 * floor,
            "{model}: the evaluation's floor {reported:e} m is not the fits' own {floor:e} m"
        );
        assert!(
            s.tip_position_error.mean < 0.05 * tip_spread,
            "{model}: tip error {:.3e} m against a tip spread of {tip_spread:.3e} m",
            s.tip_position_error.mean
        );
        // JSON output of the evaluation.
        let json = serde_json::to_value(&eval).unwrap();
        assert_eq!(json["model"], model.name());
        assert!(json["summary"]["mean_deviation"]["p95"].is_number());
        assert_eq!(trained.metadata().source["kind"], "simulate");
    }
}

#[test]
fn varying_gravity_becomes_an_input() {
    let sim = Simulator::new(&default_design(), &SolveOptions::default()).unwrap();
    let samples: Vec<Sample> = (0..6)
        .map(|i| {
            let a = i as f64;
            let g = [9.81 * a.cos() * 0.3, -9.81, 9.81 * a.sin() * 0.3];
            sample(format!("g{i}"), vec![2e4 * a, 0.0, 1e4], g, &sim)
        })
        .collect();
    let ds = Dataset {
        source: softkin::Source::Other(serde_json::Value::Null),
        samples,
        failed: vec![],
    };
    let set = TrainingSet::from_dataset(&ds, Model::Pcc, &FitOptions::default()).unwrap();
    let spec = set.input_spec();
    assert!(spec.gravity_input);
    assert_eq!(spec.gravity, None);
    assert_eq!(spec.names, ["p0", "p1", "p2", "gx", "gy", "gz"]);
    assert_eq!(set.input(2)[3..], ds.samples[2].gravity.as_slice()[..]);
    // (p1, p2 and gy are held in these samples: dropped.)
    let model = softkin_learn::fit(
        &set,
        &TrainParams {
            epochs: 3,
            drop_constant_inputs: true,
            ..train_params()
        },
    )
    .unwrap();
    assert_eq!(model.metadata().dropped_inputs, ["p1", "p2", "gy"]);
    let x = spec.assemble(&[1e4, 0.0, 0.0], GRAVITY).unwrap();
    assert_eq!(x.len(), 6);
    assert!(model.predict(&x).is_ok());
}

fn tiny_pcc_model() -> (Dataset, TrainedModel) {
    let ds = sweep(12, 5);
    let set = TrainingSet::from_dataset(&ds, Model::Pcc, &FitOptions::default()).unwrap();
    let p = TrainParams {
        epochs: 3,
        hidden: vec![8],
        ..TrainParams::default()
    };
    (ds, softkin_learn::fit(&set, &p).unwrap())
}

#[test]
fn bad_input_gives_clear_errors() {
    let (ds, model) = tiny_pcc_model();

    // A dataset without pressures or inputs.
    let mut bare = ds.clone();
    bare.samples.iter_mut().for_each(|s| s.pressure.clear());
    let err = TrainingSet::from_dataset(&bare, Model::Pcc, &FitOptions::default()).unwrap_err();
    assert!(matches!(err, LearnError::Dataset(_)));
    let msg = err.to_string();
    assert!(msg.contains("no pressures and no inputs"), "{msg}");
    // Some samples without pressure.
    let mut partial = ds.clone();
    partial.samples[3].pressure.clear();
    let msg = TrainingSet::from_dataset(&partial, Model::Pcc, &FitOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("only 11 of 12 samples give `pressure`"),
        "{msg}"
    );
    assert!(msg.contains(&ds.samples[3].id), "{msg}");
    // Samples that disagree on the chamber count.
    let mut uneven = ds.clone();
    uneven.samples[4].pressure.push(0.0);
    let msg = TrainingSet::from_dataset(&uneven, Model::Pcc, &FitOptions::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("has 4 pressures but sample"), "{msg}");
    // Evaluating on a test set without pressures names the sample.
    let msg = evaluate_model(&model, &bare, &FitOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("has 0 pressures; the model takes 3 (p0, p1, p2)"),
        "{msg}"
    );

    // A pressure vector of the wrong length.
    let mut p = model.predictor();
    let err = p.predict(&[1e4, 0.0]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "the model takes 3 inputs (p0, p1, p2), got 2"
    );
    let err = model
        .input_spec()
        .assemble(&[1e4; 4], GRAVITY)
        .unwrap_err()
        .to_string();
    assert!(err.contains("takes 3 inputs"), "{err}");
    let err = p.predict(&[f64::NAN, 0.0, 0.0]).unwrap_err().to_string();
    assert!(err.contains("input 0 (p0) is not a finite number"), "{err}");
    let mut f = model.predictor().into_fn();
    assert!(f(&[1.0]).is_err());
    assert!(f(&[1e4, 0.0, 0.0]).is_ok());

    // A model folder from another representation, and a missing one.
    let dir = tempfile::tempdir().unwrap();
    model.save(dir.path().join("pcc")).unwrap();
    let loaded = TrainedModel::load(dir.path().join("pcc")).unwrap();
    assert_eq!(loaded.representation(), Some(Model::Pcc));
    let err = TrainedModel::load_for(dir.path().join("pcc"), Model::Hermite).unwrap_err();
    assert!(matches!(err, LearnError::WrongRepresentation { .. }));
    assert_eq!(
        err.to_string(),
        "the model was trained for the pcc representation, not hermite"
    );
    assert!(TrainedModel::load_for(dir.path().join("pcc"), Model::Pcc).is_ok());
    let err = TrainedModel::load(dir.path().join("missing"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("does not exist"), "{err}");
}

#[test]
fn samples_that_cannot_be_fitted_are_reported() {
    let (mut ds, _) = tiny_pcc_model();
    // A sample whose tip lies at the base: no arc reaches it.
    ds.samples[2].paths = vec![vec![Some(Point3::origin()); 5]; 3];
    let set = TrainingSet::from_dataset(&ds, Model::Pcc, &FitOptions::default()).unwrap();
    assert_eq!(set.len(), 11);
    assert_eq!(set.rejected().len(), 1);
    assert_eq!(set.rejected()[0].index, 2);
    assert!(
        set.rejected()[0].reason.contains("pcc fit failed"),
        "{:?}",
        set.rejected()
    );
    let model = softkin_learn::fit(
        &set,
        &TrainParams {
            epochs: 1,
            ..train_params()
        },
    )
    .unwrap();
    assert_eq!(model.metadata().rejected.len(), 1);
}

#[test]
fn datasets_with_inputs_instead_of_pressures() {
    let (mut ds, _) = tiny_pcc_model();
    for s in &mut ds.samples {
        s.inputs = std::mem::take(&mut s.pressure);
    }
    ds.source = serde_json::json!({ "input_names": ["tendon_a", "tendon_b", "tendon_c"] }).into();
    let set = TrainingSet::from_dataset(&ds, Model::Hermite, &FitOptions::default()).unwrap();
    let spec = set.input_spec();
    assert_eq!(spec.kind, InputKind::Inputs);
    assert_eq!(spec.names, ["tendon_a", "tendon_b", "tendon_c"]);
    let model = softkin_learn::fit(
        &set,
        &TrainParams {
            epochs: 2,
            ..train_params()
        },
    )
    .unwrap();
    let eval = evaluate_model(&model, &ds, &FitOptions::default()).unwrap();
    assert_eq!(eval.samples.len(), 12);
}
