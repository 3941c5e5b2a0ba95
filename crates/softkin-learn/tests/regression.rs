//! The network as a plain regressor: accuracy on a known smooth function, reproducibility,
//! save → load, hyper-parameter checks and model-folder errors.

use softkin_learn::{
    fit, fit_with, Activation, LearnError, TrainParams, TrainedModel, TrainingSet,
};

/// A deterministic quasi-random point in [-1.5, 1.5]³ (Halton bases 2, 3, 5).
fn halton(i: usize) -> Vec<f64> {
    let radical = |mut n: usize, b: usize| {
        let (mut f, mut r) = (1.0, 0.0);
        while n > 0 {
            f /= b as f64;
            r += f * (n % b) as f64;
            n /= b;
        }
        r
    };
    [2, 3, 5]
        .iter()
        .map(|&b| 3.0 * radical(i + 1, b) - 1.5)
        .collect()
}

fn target(x: &[f64]) -> f64 {
    x[0].sin() * x[1].cos() + x[2] * x[2]
}

fn smooth_set(range: std::ops::Range<usize>) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let x: Vec<Vec<f64>> = range.map(halton).collect();
    let y = x.iter().map(|x| vec![target(x)]).collect();
    (x, y)
}

fn params(seed: u64) -> TrainParams {
    TrainParams {
        hidden: vec![32, 32],
        epochs: 600,
        batch_size: 32,
        patience: 100,
        seed,
        ..TrainParams::default()
    }
}

/// RMS error on `m` held-out points (Halton indices past the training ones).
fn held_out_rms(model: &TrainedModel, from: usize, m: usize) -> f64 {
    let mut p = model.predictor();
    let sq: f64 = (from..from + m)
        .map(|i| {
            let x = halton(i);
            (p.predict_raw(&x).unwrap()[0] - target(&x)).powi(2)
        })
        .sum();
    (sq / m as f64).sqrt()
}

#[test]
fn fits_a_known_smooth_function_on_held_out_points() {
    // y = sin(x0)·cos(x1) + x2² on [-1.5, 1.5]³: range 0 … 3.25, std ≈ 0.75.
    let (x, y) = smooth_set(0..400);
    let set = TrainingSet::new(&x, &y).unwrap();
    let mut epochs = 0;
    let model = fit_with(&set, &params(1), |r| epochs = r.epoch).unwrap();
    let rms = held_out_rms(&model, 1000, 500);
    let summary = &model.metadata().training;
    eprintln!(
        "smooth function: held-out RMS {rms:.4e} after {epochs} epochs (best {}, loss {:.3e})",
        summary.best_epoch, summary.best_loss
    );
    assert_eq!(epochs, summary.epochs_run);
    assert_eq!(model.history().len(), epochs);
    assert!(
        rms < 0.02,
        "held-out RMS error: wanted < 0.02, got {rms:.4e}"
    );

    // The f64 predictor agrees with candle's f32 forward pass: the validation loss it
    // recomputes (standardised MSE on the validation rows) is the recorded best loss.
    let norm = &model.metadata().normalisation;
    let mut p = model.predictor();
    let ids = &summary.validation_ids;
    assert_eq!(ids.len(), 60);
    let loss = ids
        .iter()
        .map(|id| {
            let r: usize = id.parse().unwrap();
            let e =
                (p.predict_raw(set.input(r)).unwrap()[0] - set.target(r)[0]) / norm.output_std[0];
            e * e
        })
        .sum::<f64>()
        / ids.len() as f64;
    assert!(
        (loss - summary.best_loss).abs() < 1e-3 * summary.best_loss,
        "validation loss: recorded {:.6e}, recomputed in f64 {loss:.6e}",
        summary.best_loss
    );
}

#[test]
fn every_activation_learns() {
    let (x, y) = smooth_set(0..200);
    let set = TrainingSet::new(&x, &y).unwrap();
    for activation in Activation::ALL {
        let p = TrainParams {
            activation,
            epochs: 150,
            ..params(2)
        };
        let model = fit(&set, &p).unwrap();
        let rms = held_out_rms(&model, 1000, 200);
        eprintln!("{activation}: held-out RMS {rms:.3e}");
        assert!(rms < 0.15, "{activation}: held-out RMS {rms:.3e}");
        assert_eq!(model.metadata().architecture.activation, activation);
    }
}

#[test]
fn same_seed_same_bits_other_seed_other_model() {
    let (x, y) = smooth_set(0..150);
    let set = TrainingSet::new(&x, &y).unwrap();
    let p = TrainParams {
        epochs: 30,
        ..params(7)
    };
    let a = fit(&set, &p).unwrap();
    let b = fit(&set, &p).unwrap();
    for (la, lb) in a.layers().iter().zip(b.layers()) {
        let bits = |v: &[f32]| v.iter().map(|w| w.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&la.weight), bits(&lb.weight));
        assert_eq!(bits(&la.bias), bits(&lb.bias));
    }
    assert_eq!(a, b);
    let c = fit(&set, &TrainParams { seed: 8, ..p }).unwrap();
    assert_ne!(a.layers()[0].weight, c.layers()[0].weight);
}

#[test]
fn save_then_load_gives_identical_predictions() {
    let (x, y) = smooth_set(0..100);
    let set = TrainingSet::new(&x, &y).unwrap();
    let model = fit(
        &set,
        &TrainParams {
            epochs: 20,
            ..params(3)
        },
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model");
    model.save(&path).unwrap();
    let loaded = TrainedModel::load(&path).unwrap();
    assert_eq!(loaded, model);
    let (mut p, mut q) = (model.predictor(), loaded.predictor());
    for i in 0..50 {
        let x = halton(500 + i);
        let (a, b) = (p.predict_raw(&x).unwrap()[0], q.predict_raw(&x).unwrap()[0]);
        assert_eq!(a.to_bits(), b.to_bits(), "input {x:?}: {a} vs {b}");
    }
    // The metadata is readable JSON with the format tag.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path.join("model.json")).unwrap()).unwrap();
    assert_eq!(json["format"], "softkin-model");
    assert_eq!(json["train_params"]["seed"], 3);
    assert!(json["representation"].is_null());
}

#[test]
fn hyper_parameters_are_checked_with_what_is_valid() {
    let cases: Vec<(TrainParams, &str)> = vec![
        (
            TrainParams {
                learning_rate: 0.0,
                ..Default::default()
            },
            "learning_rate must be in (0, 1]: got 0",
        ),
        (
            TrainParams {
                learning_rate: f64::NAN,
                ..Default::default()
            },
            "learning_rate must be in (0, 1]: got NaN",
        ),
        (
            TrainParams {
                epochs: 0,
                ..Default::default()
            },
            "epochs must be at least 1: got 0",
        ),
        (
            TrainParams {
                batch_size: 0,
                ..Default::default()
            },
            "batch_size must be at least 1",
        ),
        (
            TrainParams {
                hidden: vec![64, 0],
                ..Default::default()
            },
            "each hidden layer must have 1 to 4096 units: got 0",
        ),
        (
            TrainParams {
                validation_fraction: 0.7,
                ..Default::default()
            },
            "validation_fraction must be in [0, 0.5]: got 0.7",
        ),
        (
            TrainParams {
                beta2: 1.0,
                ..Default::default()
            },
            "beta2 must be in [0, 1)",
        ),
        (
            TrainParams {
                patience: 0,
                ..Default::default()
            },
            "patience must be at least 1",
        ),
        (
            TrainParams {
                lr_decay: 1.5,
                ..Default::default()
            },
            "lr_decay must be in (0, 1]: got 1.5",
        ),
        (
            TrainParams {
                weight_decay: -0.1,
                ..Default::default()
            },
            "weight_decay must be in [0, 1)",
        ),
    ];
    assert!(TrainParams::default().check().is_ok());
    let (x, y) = smooth_set(0..10);
    let set = TrainingSet::new(&x, &y).unwrap();
    for (p, want) in cases {
        let err = p.check().unwrap_err().to_string();
        assert!(err.contains(want), "wanted {want:?} in {err:?}");
        let err = fit(&set, &p).unwrap_err();
        assert!(matches!(err, LearnError::InvalidParams(_)), "{err}");
    }
}

#[test]
fn bad_training_sets_are_errors() {
    let err = TrainingSet::new(&[], &[]).unwrap_err().to_string();
    assert!(err.contains("at least one"), "{err}");
    let err = TrainingSet::new(&[vec![1.0], vec![1.0, 2.0]], &[vec![0.0], vec![0.0]])
        .unwrap_err()
        .to_string();
    assert!(err.contains("row 1 has 2 inputs"), "{err}");
    let err = TrainingSet::new(&[vec![f64::NAN]], &[vec![0.0]])
        .unwrap_err()
        .to_string();
    assert!(err.contains("not finite"), "{err}");
    // One row: every input is constant, refused; dropped, no validation split is possible
    // and the training loss is monitored.
    let set = TrainingSet::new(&[vec![1.0]], &[vec![2.0]]).unwrap();
    let err = fit(
        &set,
        &TrainParams {
            epochs: 5,
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("x0 = 1") && err.contains("--drop-constant-inputs"),
        "{err}"
    );
    let model = fit(
        &set,
        &TrainParams {
            epochs: 5,
            drop_constant_inputs: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(model.metadata().training.validation_rows, 0);
    assert!(model.history().iter().all(|r| r.validation_loss.is_none()));
}

#[test]
fn model_folder_errors_are_clear() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope");
    let err = TrainedModel::load(&missing).unwrap_err().to_string();
    assert!(err.contains("does not exist"), "{err}");

    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let err = TrainedModel::load(&empty).unwrap_err().to_string();
    assert!(err.contains("has no model.json"), "{err}");

    let (x, y) = smooth_set(0..20);
    let model = fit(
        &TrainingSet::new(&x, &y).unwrap(),
        &TrainParams {
            epochs: 2,
            hidden: vec![4],
            ..Default::default()
        },
    )
    .unwrap();
    let good = dir.path().join("good");
    model.save(&good).unwrap();

    // Corrupt weights.
    let bad = dir.path().join("corrupt");
    model.save(&bad).unwrap();
    std::fs::write(bad.join("model.safetensors"), b"not a safetensors file").unwrap();
    let err = TrainedModel::load(&bad).unwrap_err().to_string();
    assert!(err.contains("model.safetensors is corrupt"), "{err}");

    // Weights that still parse but were changed (one byte of a value flipped), or weights of
    // another training beside this metadata: the checksum in model.json refuses them.
    let flipped = dir.path().join("flipped");
    model.save(&flipped).unwrap();
    let mut bytes = std::fs::read(flipped.join("model.safetensors")).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x01;
    std::fs::write(flipped.join("model.safetensors"), &bytes).unwrap();
    let err = TrainedModel::load(&flipped).unwrap_err().to_string();
    assert!(
        err.contains("does not match its metadata: checksum"),
        "{err}"
    );
    // An edit of model.json is refused by its metadata checksum: a normalisation, the
    // activation, an input range, a deleted weights checksum; a layout change is not an edit.
    let edit = |name: &str, change: &dyn Fn(&mut serde_json::Value)| {
        let d = dir.path().join(name);
        model.save(&d).unwrap();
        let mut json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("model.json")).unwrap()).unwrap();
        change(&mut json);
        std::fs::write(d.join("model.json"), serde_json::to_string(&json).unwrap()).unwrap();
        TrainedModel::load(&d).map(drop).map_err(|e| e.to_string())
    };
    assert_eq!(edit("compact", &|_| {}), Ok(()));
    for (name, change) in [
        (
            "mean",
            &(|j: &mut serde_json::Value| {
                let m = &mut j["normalisation"]["output_mean"][0];
                *m = serde_json::json!(m.as_f64().unwrap() + 1e-9);
            }) as &dyn Fn(&mut serde_json::Value),
        ),
        ("activation", &|j: &mut serde_json::Value| {
            j["architecture"]["activation"] = serde_json::json!("relu");
        }),
        ("range", &|j: &mut serde_json::Value| {
            j["normalisation"]["input_max"][0] = serde_json::json!(1e9);
        }),
        ("no-weights-sum", &|j: &mut serde_json::Value| {
            j.as_object_mut().unwrap().remove("weights_checksum");
        }),
    ] {
        let e = edit(name, change).expect_err(name);
        assert!(
            e.contains("do not match its metadata_checksum") && e.contains("edited"),
            "{name}: {e}"
        );
    }
    let e = edit("no-sum", &|j| {
        j.as_object_mut().unwrap().remove("metadata_checksum");
    })
    .unwrap_err();
    assert!(e.contains("records a metadata_checksum"), "{e}");
    // A version 1 model (no checksum, no training range) still loads.
    let v1 = dir.path().join("v1");
    model.save(&v1).unwrap();
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(v1.join("model.json")).unwrap()).unwrap();
    json["version"] = serde_json::json!(1);
    let o = json.as_object_mut().unwrap();
    o.remove("weights_checksum").unwrap();
    o.remove("metadata_checksum").unwrap();
    let n = o["normalisation"].as_object_mut().unwrap();
    n.remove("input_min").unwrap();
    n.remove("input_max").unwrap();
    std::fs::write(v1.join("model.json"), json.to_string()).unwrap();
    let old = TrainedModel::load(&v1).unwrap();
    assert!(old
        .metadata()
        .normalisation
        .out_of_range(&[1e9, 1e9, 1e9])
        .is_empty());
    // A version 2 model (its metadata records no training regime) loads, predicts as it did and
    // says which regime made it: the parameter loss and Adam.
    let v2 = dir.path().join("v2");
    model.save(&v2).unwrap();
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(v2.join("model.json")).unwrap()).unwrap();
    json["version"] = serde_json::json!(2);
    json.as_object_mut()
        .unwrap()
        .remove("metadata_checksum")
        .unwrap();
    let p = json["train_params"].as_object_mut().unwrap();
    for key in ["loss", "optimizer", "keep_unconverged", "tip_weight"] {
        p.remove(key).unwrap();
    }
    json["training"]
        .as_object_mut()
        .unwrap()
        .remove("unconverged_ids")
        .unwrap();
    std::fs::write(v2.join("model.json"), json.to_string()).unwrap();
    let old = TrainedModel::load(&v2).unwrap();
    let used = &old.metadata().train_params;
    assert_eq!(
        (used.loss, used.optimizer, used.keep_unconverged),
        (
            softkin_learn::Loss::Parameters,
            softkin_learn::Optimizer::Adam,
            true
        )
    );
    assert_eq!(
        old.predict_raw(&x[3]).unwrap(),
        model.predict_raw(&x[3]).unwrap()
    );
    // The recorded range: the training inputs' extremes.
    let norm = &model.metadata().normalisation;
    let (lo, hi) = (norm.input_min.clone(), norm.input_max.clone());
    assert_eq!(lo[0], x.iter().map(|r| r[0]).fold(f64::INFINITY, f64::min));
    assert_eq!(
        hi[1],
        x.iter().map(|r| r[1]).fold(f64::NEG_INFINITY, f64::max)
    );
    assert!(norm.out_of_range(&[lo[0], hi[1], lo[2]]).is_empty());
    let outside = norm.out_of_range(&[hi[0] + 0.1, hi[1], lo[2]]);
    assert_eq!(outside, vec![(0, hi[0] + 0.1, lo[0], hi[0])]);

    // Corrupt metadata.
    std::fs::write(bad.join("model.json"), "{ not json").unwrap();
    let err = TrainedModel::load(&bad).unwrap_err().to_string();
    assert!(err.contains("is not valid JSON"), "{err}");
    std::fs::write(
        bad.join("model.json"),
        r#"{"format": "softkin-fits", "version": 1}"#,
    )
    .unwrap();
    let err = TrainedModel::load(&bad).unwrap_err().to_string();
    assert!(err.contains("is not a softkin model"), "{err}");

    // Metadata that does not match the weights: another architecture.
    let mismatched = dir.path().join("mismatched");
    model.save(&mismatched).unwrap();
    let text = std::fs::read_to_string(mismatched.join("model.json")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
    json["architecture"]["hidden"] = serde_json::json!([5]);
    // Sealed again, as a file written by another training would be.
    json.as_object_mut().unwrap().remove("metadata_checksum");
    let sum = softkin_sim::design::fnv1a64(json.to_string().as_bytes());
    json["metadata_checksum"] = serde_json::json!(sum);
    std::fs::write(mismatched.join("model.json"), json.to_string()).unwrap();
    let err = TrainedModel::load(&mismatched).unwrap_err().to_string();
    assert!(
        err.contains("the metadata's architecture needs F32 [5, 3]"),
        "{err}"
    );

    assert_eq!(TrainedModel::load(&good).unwrap(), model);
}

#[test]
fn a_constant_input_is_refused_by_name_or_dropped_and_then_ignored() {
    // x2 held at 0.25 in every row: the target's x2² term is a constant there.
    let (mut x, _) = smooth_set(0..200);
    x.iter_mut().for_each(|r| r[2] = 0.25);
    let y: Vec<Vec<f64>> = x.iter().map(|r| vec![target(r)]).collect();
    let set = TrainingSet::new(&x, &y).unwrap();
    let err = fit(&set, &params(3)).unwrap_err().to_string();
    assert!(
        err.contains("1 of the 3 inputs has the same value")
            && err.contains("x2 = 0.25")
            && err.contains("--drop-constant-inputs"),
        "{err}"
    );
    let model = fit(
        &set,
        &TrainParams {
            drop_constant_inputs: true,
            ..params(3)
        },
    )
    .unwrap();
    assert_eq!(model.metadata().dropped_inputs, ["x2"]);
    // The network ignores x2 (the model is only valid at 0.25, which predict's range check
    // says); it still learns the other two inputs.
    let mut p = model.predictor();
    let at =
        |p: &mut softkin_learn::Predictor, x2: f64| p.predict_raw(&[0.3, -0.4, x2]).unwrap()[0];
    let here = at(&mut p, 0.25);
    assert_eq!(here, at(&mut p, 7.0));
    // Off by 1e-4 here; a model that ignored x0 and x1 too would be off by tenths.
    assert!((here - target(&[0.3, -0.4, 0.25])).abs() < 0.01, "{here}");
    assert!(model
        .metadata()
        .normalisation
        .out_of_range(&[0.3, -0.4, 0.25])
        .is_empty());
    assert_eq!(
        model
            .metadata()
            .normalisation
            .out_of_range(&[0.3, -0.4, 0.3])
            .len(),
        1
    );
    // Saved and loaded, the record stays.
    let dir = std::env::temp_dir().join(format!("softkin-dropped-{}", std::process::id()));
    model.save(&dir).unwrap();
    let loaded = TrainedModel::load(&dir).unwrap();
    assert_eq!(loaded.metadata().dropped_inputs, ["x2"]);
    std::fs::remove_dir_all(&dir).unwrap();
}
