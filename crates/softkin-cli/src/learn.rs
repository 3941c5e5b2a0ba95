//! `softkin train`, `predict` and `evaluate`.

use crate::args::{
    EvaluateArgs, LearnModel, LossChoice, ModelChoice, NetworksChoice, OptimizerChoice,
    PredictArgs, TrainArgs,
};
use crate::files::{read_dataset, write_atomic};
use crate::output::outln;
use crate::simulate::{parse_pressure, vec3};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use softkin::{Dataset, FitOptions, Model, RejectedSample, Summary, Vector3};
use softkin_learn::{
    evaluate_model, evaluate_robot_model, fit_with, shape_spread, Activation, EvaluationSummary,
    ModelEvaluation, Networks, Prediction, RobotEvaluation, RobotModel, RobotTrainingSet,
    TrainParams, TrainedModel, TrainingSet,
};
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

fn model_of(m: LearnModel) -> Model {
    match m {
        LearnModel::Pcc => Model::Pcc,
        LearnModel::Epcc => Model::Epcc,
        LearnModel::Hermite => Model::Hermite,
    }
}

/// `r` with its index (a position in the usable samples) made the sample's position in the
/// file, `positions` being [`softkin::LoadedDataset::file_indices`] (`None`: the dataset was
/// not read from a file with rejected samples, the positions are the same).
fn at_file_position(r: &RejectedSample, positions: Option<&[usize]>) -> RejectedSample {
    let mut r = r.clone();
    if let Some(&p) = positions.and_then(|p| p.get(r.index)) {
        r.index = p;
    }
    r
}

/// Say on stderr which samples training leaves out — each once, not once per representation
/// (`printed` keeps what was said).
fn say_left_out(
    rejected: &[RejectedSample],
    positions: Option<&[usize]>,
    printed: &mut HashSet<String>,
) {
    for r in rejected {
        let line = at_file_position(r, positions).to_string();
        if printed.insert(line.clone()) {
            eprintln!("left out of training: {line}");
        }
    }
}

/// Refuse a training set too small for a model, and warn when it has fewer than 10 rows per
/// network input: a network fitted to a handful of shapes answers far outside them without a
/// word.
fn check_training_size(set: &TrainingSet) -> Result<()> {
    const MIN_SAMPLES: usize = 10;
    if set.len() < MIN_SAMPLES {
        bail!(
            "{} usable training sample(s); a model needs at least {MIN_SAMPLES} (more than 10 per \
             network input is better)",
            set.len()
        );
    }
    if set.len() < 10 * set.input_len() {
        eprintln!(
            "warning: {} training samples for {} network inputs ({}): fewer than 10 per input, \
             expect a poor fit away from the samples",
            set.len(),
            set.input_len(),
            set.input_spec().names.join(", ")
        );
    }
    Ok(())
}

/// Refuse an `--output` that is one of the command's inputs ([`crate::files::check_output`]):
/// the model folder (any file in it) and the dataset when given.
fn check_not_an_input(output: &Path, model: &Path, dataset: Option<&Path>) -> Result<()> {
    check_not_an_input_of(output, model, dataset, &[])
}

/// [`check_not_an_input`] with the command's `other` inputs (a second model folder, a robot
/// file).
fn check_not_an_input_of(
    output: &Path,
    model: &Path,
    dataset: Option<&Path>,
    other: &[(&str, &Path)],
) -> Result<()> {
    let mut inputs: Vec<(&str, &Path)> = vec![("model folder", model)];
    if let Some(d) = dataset {
        inputs.push(("dataset", d));
    }
    inputs.extend_from_slice(other);
    crate::files::check_output("--output", output, &inputs)
}

/// The inputs of `evaluate` beside its model and dataset: `--compare`'s model, `--robot`.
fn evaluate_inputs(a: &EvaluateArgs) -> Vec<(&'static str, &Path)> {
    let mut other: Vec<(&'static str, &Path)> = Vec::new();
    if let Some(c) = &a.compare {
        other.push(("--compare model folder", c));
    }
    if let Some(r) = &a.robot {
        other.push(("robot file", r));
    }
    other
}

/// Fit `dataset`, train, save to `dir`; the progress bar shows the losses. Samples left out
/// are named by their position in the file (`positions`, see [`at_file_position`]).
pub fn train_model(
    dataset: &Dataset,
    positions: Option<&[usize]>,
    model: Model,
    params: &TrainParams,
    dir: &Path,
    printed: &mut HashSet<String>,
) -> Result<(TrainedModel, usize)> {
    params.check()?;
    let set = TrainingSet::from_dataset(dataset, model, &FitOptions::default())
        .context("cannot build the training set")?;
    say_left_out(set.rejected(), positions, printed);
    let left_out = set.rejected().len();
    check_training_size(&set)?;
    let bar = ProgressBar::new(params.epochs as u64).with_style(
        ProgressStyle::with_template("train {bar:30} epoch {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let trained = fit_with(&set, params, |e| {
        bar.set_position(e.epoch as u64);
        bar.set_message(match e.validation_loss {
            Some(v) => format!("loss {:.3e}, validation {v:.3e}", e.train_loss),
            None => format!("loss {:.3e}", e.train_loss),
        });
    });
    bar.finish_and_clear();
    let trained = trained.context("training failed")?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    trained
        .save(dir)
        .with_context(|| format!("cannot save the model to {}", dir.display()))?;
    let meta = trained.metadata();
    say_unconverged(&meta.training.unconverged_ids, model);
    if !meta.dropped_inputs.is_empty() {
        let names = &meta.inputs.names;
        let held: Vec<String> = meta
            .dropped_inputs
            .iter()
            .filter_map(|d| {
                let i = names.iter().position(|n| n == d)?;
                Some(format!("{d} = {}", meta.normalisation.input_min[i]))
            })
            .collect();
        eprintln!(
            "note: trained without {} (the same value in every sample): the model holds at {} only",
            meta.dropped_inputs.join(", "),
            held.join(", ")
        );
    }
    Ok((trained, left_out))
}

/// Say on stderr how many samples training left out because their fit did not converge.
fn say_unconverged(ids: &[String], model: Model) {
    if let Some(first) = ids.first() {
        eprintln!(
            "note: {} sample(s) left out of training because their {model} fit did not converge \
             (first: {first:?}; all in model.json, training.unconverged_ids; --keep-unconverged \
             trains on them)",
            ids.len()
        );
    }
}

/// The trained model judged on the samples it was validated on (on its training samples
/// without a validation split) as `evaluate` judges it, beside their fit floor; `None` when
/// none of them can be evaluated.
pub fn validation_summary(trained: &TrainedModel, dataset: &Dataset) -> Option<EvaluationSummary> {
    let t = &trained.metadata().training;
    let ids: HashSet<&str> = if t.validation_ids.is_empty() {
        t.train_ids.iter().map(String::as_str).collect()
    } else {
        t.validation_ids.iter().map(String::as_str).collect()
    };
    let held = Dataset {
        source: dataset.source.clone(),
        samples: dataset
            .samples
            .iter()
            .filter(|s| ids.contains(s.id.as_str()))
            .cloned()
            .collect(),
        failed: Vec::new(),
    };
    evaluate_model(trained, &held, &FitOptions::default())
        .ok()
        .map(|e| e.summary)
}

/// Print what was trained: the robot, its networks, the best losses and the mountings' spread.
fn say_robot_trained(
    model: Model,
    trained: &RobotModel,
    params: &TrainParams,
    (networks, count): (Networks, usize),
    dir: &Path,
) {
    let meta = trained.metadata();
    let losses: Vec<String> = trained
        .networks()
        .iter()
        .map(|n| {
            let t = &n.metadata().training;
            match n.metadata().train_params.loss {
                softkin_learn::Loss::Shape => {
                    format!(
                        "shape error {:.4} mm at epoch {}",
                        t.best_loss * 1e3,
                        t.best_epoch
                    )
                }
                softkin_learn::Loss::Parameters => {
                    format!("{:.3e} at epoch {}", t.best_loss, t.best_epoch)
                }
            }
        })
        .collect();
    outln!(
        "{model} robot model: {} segments, {} inputs ({}) → {} outputs per segment, {} ({}), \
         hidden {:?}; {} samples; best validation loss {}; mountings measured within {:.3}° \
         and {:.3} mm → {}",
        meta.segments,
        meta.inputs.len(),
        meta.inputs.names.join(", "),
        softkin_learn::encoding::encoded_len(model),
        match networks {
            Networks::One => "one network".to_string(),
            Networks::PerSegment => format!("{count} networks, one per segment"),
        },
        networks.name(),
        params.hidden,
        meta.samples,
        losses.join(", "),
        meta.mounting_spread.max_angle_deg,
        meta.mounting_spread.max_offset * 1e3,
        dir.display()
    );
}

/// Fit every segment of a robot dataset, train its networks, save the robot model to `dir`,
/// and say what was trained (as [`train_model`] for one actuator).
pub fn train_robot_model(
    dataset: &Dataset,
    positions: Option<&[usize]>,
    model: Model,
    params: &TrainParams,
    networks: Networks,
    dir: &Path,
    printed: &mut HashSet<String>,
) -> Result<RobotModel> {
    params.check()?;
    if let Some(s) = dataset.samples.iter().find(|s| !s.is_robot()) {
        bail!(
            "sample {:?} is one actuator's but the dataset also holds robot samples: a robot model \
             learns one robot's samples only",
            s.id
        );
    }
    let set = RobotTrainingSet::from_dataset(dataset, model, &FitOptions::default())
        .context("cannot build the training set")?;
    say_left_out(set.rejected(), positions, printed);
    check_training_size(set.training_set())?;
    let count = match networks {
        Networks::One => 1,
        Networks::PerSegment => set.segments(),
    };
    let bar = ProgressBar::new((params.epochs * count) as u64).with_style(
        ProgressStyle::with_template("train {bar:30} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let trained = RobotModel::train(&set, params, networks, |net, e| {
        bar.set_position((net * params.epochs + e.epoch) as u64);
        bar.set_message(format!(
            "network {}/{count} epoch {}/{}, loss {:.3e}",
            net + 1,
            e.epoch,
            params.epochs,
            e.train_loss
        ));
    });
    bar.finish_and_clear();
    let trained = trained.context("training failed")?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    trained
        .save(dir)
        .with_context(|| format!("cannot save the model to {}", dir.display()))?;
    say_robot_trained(model, &trained, params, (networks, count), dir);
    Ok(trained)
}

/// Read a dataset; with `robot`, the robot file's mountings stand in for base frames the data
/// cannot give (backbone-only segments), as `fit --robot` does.
fn read_with_robot(dataset: &Path, robot: Option<&Path>) -> Result<softkin::LoadedDataset> {
    let mut loaded = read_dataset(dataset)?;
    if let Some(path) = robot {
        let r = crate::simulate::robot_of(path)?;
        crate::fit::take_mountings(&mut loaded, &r, path);
    }
    Ok(loaded)
}

/// The training parameters of `train`'s flags.
fn train_params(a: &TrainArgs) -> Result<TrainParams> {
    let activation: Activation = a
        .activation
        .parse()
        .map_err(|e| anyhow::anyhow!("--activation: {e}"))?;
    Ok(TrainParams {
        hidden: a.hidden.clone(),
        activation,
        loss: match a.loss {
            LossChoice::Shape => softkin_learn::Loss::Shape,
            LossChoice::Parameters => softkin_learn::Loss::Parameters,
        },
        optimizer: match a.optimizer {
            OptimizerChoice::Lbfgs => softkin_learn::Optimizer::Lbfgs,
            OptimizerChoice::Adam => softkin_learn::Optimizer::Adam,
        },
        keep_unconverged: a.keep_unconverged,
        tip_weight: a.tip_weight,
        epochs: a.epochs,
        batch_size: a.batch_size,
        learning_rate: a.learning_rate,
        validation_fraction: a.validation_fraction,
        patience: a.patience,
        seed: a.seed,
        drop_constant_inputs: a.drop_constant_inputs,
        ..TrainParams::default()
    })
}

/// Print what was trained: the network, the samples, the epochs and the best loss.
fn say_trained(model: Model, trained: &TrainedModel, params: &TrainParams, dir: &Path) {
    let t = &trained.metadata().training;
    let used = &trained.metadata().train_params;
    let best = match used.loss {
        softkin_learn::Loss::Shape => format!("shape error {:.4} mm", t.best_loss * 1e3),
        softkin_learn::Loss::Parameters => format!("loss {:.3e}", t.best_loss),
    };
    outln!(
        "{model} model: {} inputs ({}) → {} outputs, hidden {:?}; {} training and {} validation samples; \
         {} epochs ({} loss, {}), best {} {best} at epoch {}{} → {}",
        trained.input_spec().len(),
        trained.input_spec().names.join(", "),
        trained.metadata().output_names.len(),
        params.hidden,
        t.train_rows,
        t.validation_rows,
        t.epochs_run,
        used.loss.name(),
        used.optimizer.name(),
        if t.validation_rows > 0 { "validation" } else { "training" },
        t.best_epoch,
        if t.stopped_early { " (stopped early)" } else { "" },
        dir.display()
    );
}

/// The representations `--representation` asks for and each one's model folder (`OUT-<repr>`
/// for `all`).
fn models_and_dirs(a: &TrainArgs) -> (Vec<Model>, Vec<PathBuf>) {
    let models: Vec<Model> = match a.model {
        ModelChoice::Pcc => vec![Model::Pcc],
        ModelChoice::Epcc => vec![Model::Epcc],
        ModelChoice::Hermite => vec![Model::Hermite],
        ModelChoice::All => Model::ALL.to_vec(),
    };
    let dirs: Vec<PathBuf> = models
        .iter()
        .map(|model| {
            if a.model == ModelChoice::All {
                let mut name = a.output.as_os_str().to_owned();
                name.push(format!("-{}", model.name()));
                PathBuf::from(name)
            } else {
                a.output.clone()
            }
        })
        .collect();
    (models, dirs)
}

pub fn train(a: &TrainArgs) -> Result<ExitCode> {
    let (models, dirs) = models_and_dirs(a);
    // Every output checked and locked before any work: a second `train` into the same folder
    // is refused while this one runs.
    let mut inputs: Vec<(&str, &Path)> = vec![("dataset", &a.dataset)];
    if let Some(r) = &a.robot {
        inputs.push(("robot file", r));
    }
    let mut locks = Vec::new();
    for dir in &dirs {
        crate::files::check_folder_output("--output", dir, &inputs)?;
        locks.push(crate::files::lock_output(dir)?);
    }
    let loaded = read_with_robot(&a.dataset, a.robot.as_deref())?;
    let robot = loaded.dataset.samples.iter().any(|s| s.is_robot());
    if a.robot.is_some() && !robot {
        bail!(
            "--robot is for robot datasets; {} holds one actuator's samples",
            a.dataset.display()
        );
    }
    for r in &loaded.rejected {
        eprintln!("rejected: {r}");
    }
    let params = train_params(a)?;
    let positions = loaded.file_indices();
    let mut printed = HashSet::new();
    let mut judged: Vec<(Model, EvaluationSummary)> = Vec::new();
    for (model, dir) in models.into_iter().zip(dirs) {
        if robot {
            let networks = match a.networks {
                NetworksChoice::One => Networks::One,
                NetworksChoice::PerSegment => Networks::PerSegment,
            };
            train_robot_model(
                &loaded.dataset,
                Some(&positions),
                model,
                &params,
                networks,
                &dir,
                &mut printed,
            )?;
            continue;
        }
        let (trained, _) = train_model(
            &loaded.dataset,
            Some(&positions),
            model,
            &params,
            &dir,
            &mut printed,
        )?;
        say_trained(model, &trained, &params, &dir);
        if let Some(v) = validation_summary(&trained, &loaded.dataset) {
            outln!(
                "{}",
                validation_line(model, &v, trained.metadata().training.validation_rows == 0)
            );
            judged.push((model, v));
        }
    }
    if let Some(line) = tip_against_pcc(&judged) {
        outln!("{line}");
    }
    drop(locks);
    // Each sample left out counted once, whichever representations left it out.
    Ok(rejected_status(
        loaded.rejected.len() + printed.len(),
        a.allow_rejected,
    ))
}

/// One line on a model's shape error on its validation samples beside their fit floor.
fn validation_line(model: Model, v: &EvaluationSummary, on_training: bool) -> String {
    let floor = match (&v.fit_mean_deviation, v.floor_ratio()) {
        (Some(f), Some(r)) => format!(
            " against a fit floor of {:.4} mm ({r:.3}×; max {:.4} mm against {:.4} mm)",
            f.mean * 1e3,
            v.mean_deviation.max * 1e3,
            f.max * 1e3
        ),
        _ => String::new(),
    };
    format!(
        "  {model} on its {} samples: mean deviation {:.4} mm{floor}; tip position error {:.4} mm \
         mean, {:.4} mm max",
        if on_training {
            "training"
        } else {
            "validation"
        },
        v.mean_deviation.mean * 1e3,
        v.tip_position_error.mean * 1e3,
        v.tip_position_error.max * 1e3
    )
}

/// The learned spline's (and extended PCC's) tip error beside the learned PCC's, when both
/// were trained.
fn tip_against_pcc(judged: &[(Model, EvaluationSummary)]) -> Option<String> {
    let pcc = judged.iter().find(|(m, _)| *m == Model::Pcc)?;
    let others: Vec<String> = judged
        .iter()
        .filter(|(m, _)| *m != Model::Pcc)
        .map(|(m, v)| {
            format!(
                "{m} {:.4} mm ({:.2}× pcc's)",
                v.tip_position_error.mean * 1e3,
                v.tip_position_error.mean / pcc.1.tip_position_error.mean
            )
        })
        .collect();
    (!others.is_empty()).then(|| {
        format!(
            "tip position error on the validation samples: pcc {:.4} mm, {}",
            pcc.1.tip_position_error.mean * 1e3,
            others.join(", ")
        )
    })
}

/// Warns (stderr) when a model and a dataset both record a design hash and the two differ: the
/// model is then judged on another actuator's shapes.
fn warn_other_design(
    model: &Path,
    trained_on: &serde_json::Value,
    dataset: &Path,
    source: &serde_json::Value,
) {
    let hash = |s: &serde_json::Value| {
        s.get("design_hash")
            .and_then(|h| h.as_str())
            .map(str::to_owned)
    };
    if let (Some(m), Some(d)) = (hash(trained_on), hash(source)) {
        if m != d {
            eprintln!(
                "warning: {} was trained on a design with hash {m}, {} is of another design \
                 (hash {d}): the errors below measure the model against another actuator",
                model.display(),
                dataset.display()
            );
        }
    }
}

/// Exit status 2 when samples were rejected (reported on stderr above), unless allowed — the
/// rule `fit` follows.
fn rejected_status(rejected: usize, allowed: bool) -> ExitCode {
    if rejected > 0 && !allowed {
        eprintln!(
            "{rejected} sample(s) rejected (listed above): exit status 2 (--allow-rejected makes it 0)"
        );
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    }
}

/// Load a model folder, checking its representation when one is required.
pub fn load(dir: &Path, representation: Option<LearnModel>) -> Result<TrainedModel> {
    if RobotModel::is_robot_model(dir) {
        bail!(
            "{} is a robot model (robot.json): this command takes one actuator's model; \
             predict, evaluate, fk and ik read robot models",
            dir.display()
        );
    }
    // softkin-learn's load errors name the folder or its file, so it is not said again here;
    // the representation check does not, so it is.
    let model = TrainedModel::load(dir).context("cannot load the model")?;
    if let Some(r) = representation {
        model
            .require_representation(model_of(r))
            .with_context(|| format!("cannot load the model {}", dir.display()))?;
    }
    Ok(model)
}

/// The network inputs `predict` was given (`--pressure` or `--inputs`, `--gravity`) for
/// `model` (for a robot model one of its networks: they share inputs and training ranges),
/// with warnings for inputs outside the training range and for another gravity than the
/// training's.
fn prediction_inputs(a: &PredictArgs, model: &TrainedModel) -> Result<Vec<f64>> {
    let spec = model.input_spec();
    let pressure_model = spec.kind == softkin_learn::InputKind::Pressure;
    let actuation: Vec<f64> = match (&a.pressure, &a.inputs) {
        (Some(_), _) if !pressure_model => bail!(
            "this model was trained on inputs ({}), not pressures: give --inputs",
            spec.names[..spec.actuation].join(", ")
        ),
        (Some(p), _) => p.iter().map(|s| parse_pressure(s)).collect::<Result<_>>()?,
        (None, Some(_)) if pressure_model => bail!(
            "this model was trained on chamber pressures ({}): give --pressure, not --inputs",
            spec.names[..spec.actuation].join(", ")
        ),
        (None, Some(u)) => u.clone(),
        (None, None) => bail!("give --pressure (or --inputs for a model trained on other inputs)"),
    };
    let gravity = a
        .gravity
        .as_ref()
        .map(|_| vec3(&a.gravity, "--gravity"))
        .transpose()?;
    if spec.gravity_input && gravity.is_none() {
        bail!("this model takes gravity as an input: give --gravity GX,GY,GZ");
    }
    if let (Some(trained), Some(g)) = (spec.gravity, gravity) {
        if trained != g {
            eprintln!(
                "warning: the model was trained under gravity {trained:?} m/s² only; --gravity {g:?} is ignored"
            );
        }
    }
    let inputs = spec
        .assemble(&actuation, gravity.unwrap_or_default())
        .context("the input does not fit the model")?;
    for (i, v, lo, hi) in model.metadata().normalisation.out_of_range(&inputs) {
        eprintln!(
            "warning: {} = {v} lies outside the training range [{lo}, {hi}]{}; the prediction \
             extrapolates and may be far off",
            spec.names[i],
            if pressure_model && i < spec.actuation {
                " Pa"
            } else {
                ""
            }
        );
    }
    Ok(inputs)
}

pub fn predict(a: &PredictArgs) -> Result<ExitCode> {
    if RobotModel::is_robot_model(&a.model) {
        return predict_robot(a);
    }
    check_not_an_input(&a.output, &a.model, None)?;
    let model = load(&a.model, a.representation)?;
    let inputs = prediction_inputs(a, &model)?;
    if a.points < 2 {
        bail!("--points must be at least 2");
    }
    let name = a.model.display().to_string();
    let (prediction, config) = Prediction::of_model(&model, &name, &inputs, a.points)?;
    let params = config.params();
    write_atomic(&a.output, &prediction.to_json_string())?;
    let p = Vector3::new(
        prediction.tip_frame[12],
        prediction.tip_frame[13],
        prediction.tip_frame[14],
    ) * 1e3;
    outln!(
        "{} configuration: {}",
        config.model(),
        serde_json::to_string(&params)?
    );
    outln!(
        "tip at ({:.3}, {:.3}, {:.3}) mm; backbone ({} points) and tip frame → {}",
        p.x,
        p.y,
        p.z,
        a.points,
        a.output.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Load a robot model folder, checking its representation when one is required.
pub fn load_robot_model(dir: &Path, representation: Option<LearnModel>) -> Result<RobotModel> {
    let model = RobotModel::load(dir).context("cannot load the model")?;
    if let Some(r) = representation {
        let found = model.metadata().representation;
        if found != model_of(r) {
            bail!(
                "cannot load the model {}: it is a {found} robot model, not {}",
                dir.display(),
                model_of(r)
            );
        }
    }
    Ok(model)
}

/// `predict` with a robot model: every segment's configuration, the robot chained on the
/// model's mountings (base at the identity), its backbone and frames.
fn predict_robot(a: &PredictArgs) -> Result<ExitCode> {
    check_not_an_input(&a.output, &a.model, None)?;
    let model = load_robot_model(&a.model, a.representation)?;
    if a.points < 2 {
        bail!("--points must be at least 2");
    }
    let inputs = prediction_inputs(a, &model.networks()[0])?;
    let meta = model.metadata();
    let prediction =
        Prediction::of_robot(&model, &a.model.display().to_string(), &inputs, a.points)?;
    let end = softkin::frame_from_column_major(&prediction.tip_frame)
        .context("internal: the predicted end frame is not a rigid transform")?;
    write_atomic(&a.output, &prediction.to_json_string())?;
    let p = end.translation.vector * 1e3;
    let t = end.rotation * softkin::Vector3::z();
    outln!(
        "{} robot of {} segments: end at ({:.3}, {:.3}, {:.3}) mm, tangent ({:.4}, {:.4}, {:.4}); \
         backbone ({} points per segment), frames and every segment's configuration → {}",
        meta.representation,
        meta.segments,
        p.x,
        p.y,
        p.z,
        t.x,
        t.y,
        t.z,
        a.points,
        a.output.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// `evaluate` with a robot model on a robot dataset: per segment and chained.
fn evaluate_robot(a: &EvaluateArgs) -> Result<ExitCode> {
    if let Some(out) = &a.output {
        check_not_an_input_of(out, &a.model, Some(&a.dataset), &evaluate_inputs(a))?;
    }
    let model = load_robot_model(&a.model, a.representation)?;
    let loaded = read_with_robot(&a.dataset, a.robot.as_deref())?;
    for r in &loaded.rejected {
        eprintln!("rejected: {r}");
    }
    warn_outside_training(&model.networks()[0], &loaded.dataset);
    let positions = loaded.file_indices();
    let mut e: RobotEvaluation =
        evaluate_robot_model(&model, &loaded.dataset, &FitOptions::default())
            .context("cannot evaluate the model")?;
    for r in e.rejected.iter_mut() {
        *r = at_file_position(r, Some(&positions));
        eprintln!("not evaluated: {r}");
    }
    outln!(
        "{}: {} robot model ({} network(s), {}) on {} test samples — the predicted \
         configurations against the true backbones",
        a.model.display(),
        e.model,
        model.networks().len(),
        e.networks.name(),
        e.samples.len()
    );
    outln!(
        "chained (the robot rebuilt from the predicted tip frames on each sample's measured \
         mountings; deviations along the whole robot, errors at its end):\n{}",
        summary_table(&e.chained)
    );
    for (k, s) in e.per_segment.iter().enumerate() {
        outln!(
            "segment {k} (its own shape, on its measured base):\n{}",
            summary_table(s)
        );
    }
    if let Some(out) = &a.output {
        write_atomic(out, &(serde_json::to_string_pretty(&e)? + "\n"))?;
        outln!("per-sample results → {}", out.display());
    }
    Ok(rejected_status(
        loaded.rejected.len() + e.rejected.len(),
        a.allow_rejected,
    ))
}

/// The evaluation table: mean, median, p95 and max of each error.
pub fn evaluation_table(e: &ModelEvaluation) -> String {
    summary_table(&e.summary)
}

/// The table of one summary: mean, median, p95 and max of each error.
fn summary_table(s: &EvaluationSummary) -> String {
    let mut out = format!(
        "{:<26} {:>10} {:>10} {:>10} {:>10}\n",
        "", "mean", "median", "p95", "max"
    );
    let rows: [(&str, Option<&Summary>, f64); 6] = [
        ("mean deviation [mm]", Some(&s.mean_deviation), 1e3),
        ("max deviation [mm]", Some(&s.max_deviation), 1e3),
        ("tip position error [mm]", Some(&s.tip_position_error), 1e3),
        ("tip tangent error [°]", Some(&s.tip_tangent_deg), 1.0),
        ("tip normal error [°]", s.tip_normal_deg.as_ref(), 1.0),
        ("tip binormal error [°]", s.tip_binormal_deg.as_ref(), 1.0),
    ];
    for (label, v, k) in rows {
        match v {
            Some(v) => out.push_str(&format!(
                "{label:<26} {:>10.4} {:>10.4} {:>10.4} {:>10.4}\n",
                v.mean * k,
                v.median * k,
                v.p95 * k,
                v.max * k
            )),
            None => out.push_str(&format!("{label:<26} {:>10}\n", "— (no reference)")),
        }
    }
    if let (Some(f), Some(ratio)) = (&s.fit_mean_deviation, s.floor_ratio()) {
        out.push_str(&format!(
            "{:<26} {:>10.4} {:>10.4} {:>10.4} {:>10.4}\n",
            "fit floor [mm]",
            f.mean * 1e3,
            f.median * 1e3,
            f.p95 * 1e3,
            f.max * 1e3
        ));
        out.push_str(&format!(
            "(fit floor: the mean deviation of the representation fitted to each sample itself; \
             the learned model's mean deviation is {ratio:.3}× it, its max {:.2}× the floor's max)\n",
            s.mean_deviation.max / f.max
        ));
    }
    out
}

/// Evaluate `model` on `dataset`; prints the table with the data's spread for scale. Samples
/// not evaluated are named by their position in the file (`positions`, see
/// [`at_file_position`]), on stderr and in the result.
pub fn evaluate_on(
    model: &TrainedModel,
    dataset: &Dataset,
    positions: Option<&[usize]>,
    label: &str,
) -> Result<ModelEvaluation> {
    let mut e = evaluate_model(model, dataset, &FitOptions::default())
        .context("cannot evaluate the model")?;
    for r in e.rejected.iter_mut() {
        *r = at_file_position(r, positions);
        eprintln!("not evaluated: {r}");
    }
    let spread = shape_spread(dataset).map_or_else(String::new, |s| {
        format!("; the test shapes' spread is {:.3} mm", s * 1e3)
    });
    outln!(
        "{label}: {} model on {} test samples (shape error of the predicted configuration against the true backbone{spread})",
        e.model,
        e.samples.len()
    );
    outln!("{}", evaluation_table(&e));
    Ok(e)
}

/// Say when test samples lie outside what the model was trained on: inputs beyond the training
/// range, or another gravity than the one it was trained under.
fn warn_outside_training(model: &TrainedModel, dataset: &softkin::Dataset) {
    let spec = model.input_spec();
    let norm = &model.metadata().normalisation;
    let mut outside = Vec::new();
    let mut other_gravity = Vec::new();
    for s in &dataset.samples {
        if let Ok(x) = spec.sample_inputs(s) {
            if let Some((i, v, lo, hi)) = norm.out_of_range(&x).first().copied() {
                outside.push(format!(
                    "{}: {} = {v}, trained on [{lo}, {hi}]",
                    s.id, spec.names[i]
                ));
            }
        }
        if let Some(g) = spec.gravity {
            let sg: [f64; 3] = s.gravity.into();
            if sg
                .iter()
                .zip(&g)
                .any(|(a, b)| (a - b).abs() > 1e-9 * (1.0 + b.abs()))
            {
                other_gravity.push(format!("{}: {sg:?}", s.id));
            }
        }
    }
    let n = dataset.samples.len();
    warn_overlap(model, dataset);
    if let Some(first) = outside.first() {
        eprintln!(
            "warning: {} of {n} test samples lie outside the training range (first: {first}); \
             the predictions there extrapolate",
            outside.len()
        );
    }
    if let (Some(first), Some(g)) = (other_gravity.first(), spec.gravity) {
        eprintln!(
            "warning: {} of {n} test samples have another gravity than the model was trained \
             under ({g:?} m/s², not an input of the model; first: {first}): it predicts them as \
             if under the training gravity",
            other_gravity.len()
        );
    }
}

/// Say when the test samples are the training samples: the same dataset provenance, or ids
/// the model was trained or validated on (a held-out sweep needs its own `--id-prefix`, else
/// nothing tells its samples from the training ones).
fn warn_overlap(model: &TrainedModel, dataset: &softkin::Dataset) {
    let meta = model.metadata();
    if !meta.source.is_null() && meta.source == dataset.source.to_value() {
        eprintln!(
            "warning: the test dataset has the training dataset's provenance (source): it is, or \
             repeats, the training data, and the evaluation does not judge unseen cases"
        );
    }
    let trained: std::collections::HashSet<&str> = meta
        .training
        .train_ids
        .iter()
        .chain(&meta.training.validation_ids)
        .map(String::as_str)
        .collect();
    let shared: Vec<&str> = dataset
        .samples
        .iter()
        .map(|s| s.id.as_str())
        .filter(|id| trained.contains(id))
        .collect();
    if let Some(first) = shared.first() {
        eprintln!(
            "warning: {} of {} test samples share ids with the samples the model was trained on \
             (first: {first}); held-out cases need ids of their own (simulate --id-prefix)",
            shared.len(),
            dataset.samples.len()
        );
    }
}

pub fn evaluate(a: &EvaluateArgs) -> Result<ExitCode> {
    if RobotModel::is_robot_model(&a.model) {
        if a.compare.is_some() {
            bail!(
                "--compare is for one actuator's models; {} is a robot model",
                a.model.display()
            );
        }
        return evaluate_robot(a);
    }
    if let Some(out) = &a.output {
        check_not_an_input_of(out, &a.model, Some(&a.dataset), &evaluate_inputs(a))?;
    }
    if a.robot.is_some() {
        bail!(
            "--robot is for robot models; {} is one actuator's model",
            a.model.display()
        );
    }
    let model = load(&a.model, a.representation)?;
    let loaded = read_dataset(&a.dataset)?;
    crate::files::refuse_robots(&a.dataset, &loaded.dataset, "evaluate")?;
    for r in &loaded.rejected {
        eprintln!("rejected: {r}");
    }
    warn_outside_training(&model, &loaded.dataset);
    warn_other_design(
        &a.model,
        &model.metadata().source,
        &a.dataset,
        &loaded.dataset.source.to_value(),
    );
    let positions = loaded.file_indices();
    let e = evaluate_on(
        &model,
        &loaded.dataset,
        Some(&positions),
        &a.model.display().to_string(),
    )?;
    if let Some(other) = &a.compare {
        let baseline = load(other, None)?;
        let b = evaluate_model(&baseline, &loaded.dataset, &FitOptions::default())
            .with_context(|| format!("cannot evaluate the model {}", other.display()))?;
        let (mine, theirs) = (&e.summary, &b.summary);
        outln!(
            "beside {} ({} model, the same {} samples): mean deviation {:.4} mm against {:.4} \
             mm, tip position error {:.4} mm against {:.4} mm ({:.2}×)",
            other.display(),
            b.model,
            b.samples.len(),
            mine.mean_deviation.mean * 1e3,
            theirs.mean_deviation.mean * 1e3,
            mine.tip_position_error.mean * 1e3,
            theirs.tip_position_error.mean * 1e3,
            mine.tip_position_error.mean / theirs.tip_position_error.mean
        );
    }
    if let Some(out) = &a.output {
        write_atomic(out, &(serde_json::to_string_pretty(&e)? + "\n"))?;
        outln!("per-sample results → {}", out.display());
    }
    Ok(rejected_status(
        loaded.rejected.len() + e.rejected.len(),
        a.allow_rejected,
    ))
}
