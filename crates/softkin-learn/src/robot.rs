//! Learning a robot: all chambers (and gravity, where it varies) → every segment's configuration.
//!
//! The targets are each segment's fit in its own measured base frame
//! ([`softkin::fit_robot_sample`]), encoded as for one actuator ([`crate::encoding`]) and laid
//! side by side, segment 0 first (outputs `s0.tip_x`, …). Either **one network** learns them
//! all, or **one network per segment** learns its own segment's outputs from all the inputs
//! ([`Networks`]); both are plain regressions underneath. The chain is rebuilt from the
//! predicted configurations' tip frames and the mean of the mountings measured in the training data
//! (M_k = T_tip,ref(k−1)⁻¹ · T_base(k), `docs/robot.md`, "Fitting a robot sample"), recorded with
//! their spread.
//!
//! A robot model folder (`docs/formats.md`): `robot.json` ([`RobotModelMetadata`]) and the
//! networks' own model folders beside it (`network/`, or `segment-0/`, `segment-1/`, …), each an
//! ordinary model folder (`model.json` + `model.safetensors`, checksummed).

use crate::encoding::{decode, encode, encoded_len, output_names};
use crate::{
    fit_with, input_spec, EpochReport, EvaluationSummary, InputSpec, LearnError, Predictor,
    SampleEvaluation, TrainParams, TrainedModel, TrainingSet,
};
use softkin::files::AtomicFile;
use softkin::{
    fit_robot_sample, frame_from_column_major, frame_to_column_major, judge_chain, Chain,
    ChainJudgement, Configuration, Dataset, FitOptions, Frame, Model, Params, RejectedSample,
    Summary,
};
use std::path::Path;

/// The `format` tag of a robot model's `robot.json`.
pub const ROBOT_MODEL_FORMAT: &str = "softkin-robot-model";
/// The robot model format version this crate reads and writes.
pub const ROBOT_MODEL_VERSION: u32 = 1;
/// The file that makes a folder a robot model.
pub const ROBOT_FILE: &str = "robot.json";

/// How the segments' configurations are learned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Networks {
    /// One network: all inputs → every segment's outputs.
    One,
    /// One network per segment: all inputs → that segment's outputs.
    PerSegment,
}

impl Networks {
    /// `one` or `per_segment`, as in `robot.json`.
    pub fn name(self) -> &'static str {
        match self {
            Networks::One => "one",
            Networks::PerSegment => "per_segment",
        }
    }
}

/// One usable sample: its inputs, every segment's encoded fit, its measured mountings, and
/// whether every segment's fit converged.
type Row = (Vec<f64>, Vec<f64>, Vec<Frame>, bool);

/// A robot dataset made ready to learn: the inputs, every segment's encoded fit, and the
/// mountings measured in each sample.
#[derive(Clone, Debug)]
pub struct RobotTrainingSet {
    representation: Model,
    segments: usize,
    set: TrainingSet,
    mountings: Vec<Vec<Frame>>,
}

/// The segment count every sample of a robot `dataset` shares (at least one).
fn robot_segment_count(dataset: &Dataset) -> Result<usize, LearnError> {
    let first = &dataset.samples[0];
    let segments = first.segments.len();
    if let Some(s) = dataset
        .samples
        .iter()
        .find(|s| s.segments.len() != segments || s.segments.is_empty())
    {
        return Err(LearnError::Dataset(
            if segments == 0 || s.segments.is_empty() {
                format!(
                    "sample {:?} has no segments: a robot model learns robot samples (with \
                 `segments`) only",
                    if segments == 0 { &first.id } else { &s.id }
                )
            } else {
                format!(
                    "sample {:?} has {} segments but sample {:?} has {segments}: a robot model \
                 learns one robot",
                    s.id,
                    s.segments.len(),
                    first.id
                )
            },
        ));
    }
    Ok(segments)
}

/// One robot `sample` fitted with `model` segment by segment: its inputs, every segment's
/// encoded fit side by side, the mountings measured in it, and whether every fit converged;
/// or why the sample cannot be a row.
fn fit_row(
    sample: &softkin::Sample,
    spec: &InputSpec,
    model: Model,
    options: &FitOptions,
    segments: usize,
) -> Result<Row, String> {
    let n = encoded_len(model);
    let x = spec.sample_inputs(sample).map_err(|e| e.to_string())?;
    if !x.iter().all(|v| v.is_finite()) {
        return Err("an input (pressure, input or gravity) is not finite".into());
    }
    let fit = fit_robot_sample(sample, model, options)
        .map_err(|e| format!("the {model} fit failed: {e}"))?;
    let mut y = Vec::with_capacity(segments * n);
    let mut mountings = Vec::with_capacity(segments - 1);
    let converged = fit.segments.iter().all(|seg| seg.fit.converged);
    for (k, seg) in fit.segments.iter().enumerate() {
        y.extend(
            encode(&seg.fit.params)
                .map_err(|e| format!("segment {k}: the {model} fit cannot be encoded: {e}"))?,
        );
        if let Some(m) = seg.mounting.as_ref().and_then(frame_from_column_major) {
            mountings.push(m);
        }
    }
    Ok((x, y, mountings, converged))
}

impl RobotTrainingSet {
    /// Fit `model` to every segment of every robot sample of `dataset`
    /// ([`softkin::fit_robot_sample`] with `options`) and lay the encoded fits side by side.
    ///
    /// Errors when a sample has no segments or another segment count than the first, when the
    /// inputs are unusable (as [`TrainingSet::from_dataset`]), or when no sample can be fitted;
    /// samples whose fit fails are listed in [`RobotTrainingSet::rejected`] with the segment.
    pub fn from_dataset(
        dataset: &Dataset,
        model: Model,
        options: &FitOptions,
    ) -> Result<RobotTrainingSet, LearnError> {
        let spec = input_spec(dataset)?;
        let segments = robot_segment_count(dataset)?;
        let names: Vec<String> = (0..segments)
            .flat_map(|k| output_names(model).iter().map(move |o| format!("s{k}.{o}")))
            .collect();
        // Fitting is most of the time: the samples on all cores, in file order.
        use rayon::prelude::*;
        let rows: Vec<Result<Row, String>> = dataset
            .samples
            .par_iter()
            .map(|sample| fit_row(sample, &spec, model, options, segments))
            .collect();
        let (mut ids, mut inputs, mut targets, mut all_mountings, mut rejected) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut converged = Vec::new();
        for (index, (sample, row)) in dataset.samples.iter().zip(rows).enumerate() {
            match row {
                Ok((x, y, m, c)) => {
                    ids.push(sample.id.clone());
                    converged.push(c);
                    inputs.extend(x);
                    targets.extend(y);
                    all_mountings.push(m);
                }
                Err(reason) => rejected.push(RejectedSample {
                    index,
                    id: Some(sample.id.clone()),
                    reason,
                }),
            }
        }
        if ids.is_empty() {
            let first = rejected
                .first()
                .map(|r| format!(" (first: {r})"))
                .unwrap_or_default();
            return Err(LearnError::Dataset(format!(
                "no robot sample of the dataset could be fitted with {model}{first}"
            )));
        }
        Ok(RobotTrainingSet {
            representation: model,
            segments,
            set: TrainingSet::from_parts(
                None,
                Some(model),
                spec,
                names,
                ids,
                inputs,
                targets,
                converged,
                dataset.source.to_value(),
                rejected,
            ),
            mountings: all_mountings,
        })
    }

    /// All rows, every segment's outputs side by side (a plain regression set).
    pub fn training_set(&self) -> &TrainingSet {
        &self.set
    }

    /// The number of segments.
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// The representation every segment is fitted with.
    pub fn representation(&self) -> Model {
        self.representation
    }

    /// The samples that could not be fitted, with the reason.
    pub fn rejected(&self) -> &[RejectedSample] {
        self.set.rejected()
    }

    /// The usable rows.
    pub fn len(&self) -> usize {
        self.set.len()
    }

    /// Whether there are no usable rows.
    pub fn is_empty(&self) -> bool {
        self.set.is_empty()
    }
}

/// How far the measured mountings of the training samples lie from their mean.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MountingSpread {
    /// The largest angle between a sample's mounting rotation and the mean `[deg]`.
    pub max_angle_deg: f64,
    /// The largest distance between a sample's mounting offset and the mean `[m]`.
    pub max_offset: f64,
}

/// A robot model's `robot.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobotModelMetadata {
    /// Always [`ROBOT_MODEL_FORMAT`].
    pub format: String,
    /// [`ROBOT_MODEL_VERSION`].
    pub version: u32,
    /// The representation of every segment.
    pub representation: Model,
    /// The number of segments.
    pub segments: usize,
    /// One network, or one per segment.
    pub networks: Networks,
    /// The networks' model folders (relative to the robot model's folder), in output order:
    /// their outputs side by side are segment 0's encoded configuration, then segment 1's, ….
    pub folders: Vec<String>,
    /// Each network's weights checksum as saved with this `robot.json` (its `model.json`'s
    /// `weights_checksum`), verified on load: networks and metadata of different trainings
    /// (an interrupted save) are refused. Empty in memory (filled by [`RobotModel::save`]).
    #[serde(default)]
    pub network_checksums: Vec<String>,
    /// The inputs every network takes.
    pub inputs: InputSpec,
    /// The mean measured mounting M_k of each joint (k = 1, …), 4×4 column-major: segment k's
    /// base in segment k − 1's tip frame.
    pub mountings: Vec<[f64; 16]>,
    /// How far the training samples' mountings lie from that mean.
    pub mounting_spread: MountingSpread,
    /// The training dataset's `source`.
    pub source: serde_json::Value,
    /// Training rows (all networks share them).
    pub samples: usize,
    /// Samples that could not be fitted, with the reason.
    pub rejected: Vec<RejectedSample>,
}

/// A trained robot model: its networks, the mountings and the metadata.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotModel {
    metadata: RobotModelMetadata,
    networks: Vec<TrainedModel>,
    mountings: Vec<Frame>,
}

/// The mean of frames (translations averaged, rotations by the normalised mean of their
/// quaternions, signs aligned to the first) and the spread about it.
fn mean_frame(frames: &[Frame]) -> (Frame, f64, f64) {
    let q0 = frames[0].rotation.into_inner().coords;
    let mut q = nalgebra::Vector4::zeros();
    let mut t = softkin::Vector3::zeros();
    for f in frames {
        let c = f.rotation.into_inner().coords;
        q += if c.dot(&q0) < 0.0 { -c } else { c };
        t += f.translation.vector;
    }
    let rotation = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::from(q));
    let mean = Frame::from_parts((t / frames.len() as f64).into(), rotation);
    let (mut angle, mut offset) = (0.0f64, 0.0f64);
    for f in frames {
        angle = angle.max(f.rotation.angle_to(&mean.rotation).to_degrees());
        offset = offset.max((f.translation.vector - mean.translation.vector).norm());
    }
    (mean, angle, offset)
}

impl RobotModel {
    /// Train the networks on `set` with `params` (every network with the same parameters and
    /// seed); `on_epoch(network, report)` after each epoch of each network.
    pub fn train(
        set: &RobotTrainingSet,
        params: &TrainParams,
        networks: Networks,
        mut on_epoch: impl FnMut(usize, &EpochReport),
    ) -> Result<RobotModel, LearnError> {
        let n = encoded_len(set.representation);
        let (nets, folders) = match networks {
            Networks::One => (
                vec![fit_with(&set.set, params, |e| on_epoch(0, e))?],
                vec!["network".to_string()],
            ),
            Networks::PerSegment => {
                let mut nets = Vec::with_capacity(set.segments);
                for k in 0..set.segments {
                    let part = set.set.with_columns(k * n..(k + 1) * n);
                    nets.push(fit_with(&part, params, |e| on_epoch(k, e))?);
                }
                (
                    nets,
                    (0..set.segments).map(|k| format!("segment-{k}")).collect(),
                )
            }
        };
        let mut mountings = Vec::with_capacity(set.segments.saturating_sub(1));
        let (mut max_angle_deg, mut max_offset) = (0.0f64, 0.0f64);
        for j in 0..set.segments.saturating_sub(1) {
            let frames: Vec<Frame> = set
                .mountings
                .iter()
                .filter_map(|m| m.get(j))
                .copied()
                .collect();
            if frames.is_empty() {
                return Err(LearnError::Dataset(format!(
                    "no training sample measured the mounting of segment {}",
                    j + 1
                )));
            }
            let (mean, angle, offset) = mean_frame(&frames);
            mountings.push(mean);
            max_angle_deg = max_angle_deg.max(angle);
            max_offset = max_offset.max(offset);
        }
        let metadata = RobotModelMetadata {
            format: ROBOT_MODEL_FORMAT.into(),
            version: ROBOT_MODEL_VERSION,
            representation: set.representation,
            segments: set.segments,
            networks,
            folders,
            network_checksums: Vec::new(),
            inputs: set.set.input_spec().clone(),
            mountings: mountings.iter().map(frame_to_column_major).collect(),
            mounting_spread: MountingSpread {
                max_angle_deg,
                max_offset,
            },
            source: set.set.source().clone(),
            samples: set.len(),
            rejected: set.rejected().to_vec(),
        };
        RobotModel::from_parts(metadata, nets)
    }

    /// A robot model from its metadata and networks; errors when they do not fit together.
    pub fn from_parts(
        metadata: RobotModelMetadata,
        networks: Vec<TrainedModel>,
    ) -> Result<RobotModel, LearnError> {
        let bad = |m: String| Err(LearnError::ModelFile(m));
        let rep = metadata.representation;
        let n = encoded_len(rep);
        let want_nets = match metadata.networks {
            Networks::One => 1,
            Networks::PerSegment => metadata.segments,
        };
        if metadata.segments == 0 {
            return bad("a robot model needs at least one segment".into());
        }
        if networks.len() != want_nets || metadata.folders.len() != want_nets {
            return bad(format!(
                "{} networks ({} folders) for a robot model of {} segments with {} network(s)",
                networks.len(),
                metadata.folders.len(),
                metadata.segments,
                want_nets
            ));
        }
        let names: Vec<String> = networks
            .iter()
            .flat_map(|m| m.metadata().output_names.iter().cloned())
            .collect();
        let expected: Vec<String> = (0..metadata.segments)
            .flat_map(|k| output_names(rep).iter().map(move |o| format!("s{k}.{o}")))
            .collect();
        if names != expected {
            return bad(format!(
                "the networks' outputs ({} in all) are not the {} outputs of {} {rep} segments",
                names.len(),
                metadata.segments * n,
                metadata.segments
            ));
        }
        if let Some((j, _)) = networks
            .iter()
            .enumerate()
            .find(|(_, m)| m.input_spec() != &metadata.inputs)
        {
            return bad(format!(
                "network {} takes other inputs than the robot model records",
                metadata.folders[j]
            ));
        }
        if metadata.mountings.len() != metadata.segments - 1 {
            return bad(format!(
                "{} mountings for {} segments (one per joint is needed)",
                metadata.mountings.len(),
                metadata.segments
            ));
        }
        let mountings = metadata
            .mountings
            .iter()
            .enumerate()
            .map(|(j, m)| {
                frame_from_column_major(m).ok_or_else(|| {
                    LearnError::ModelFile(format!(
                        "mounting {} is not a rigid transform (16 numbers, column-major)",
                        j + 1
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(RobotModel {
            metadata,
            networks,
            mountings,
        })
    }

    /// The metadata (`robot.json`).
    pub fn metadata(&self) -> &RobotModelMetadata {
        &self.metadata
    }

    /// The networks, in output order.
    pub fn networks(&self) -> &[TrainedModel] {
        &self.networks
    }

    /// The mean measured mountings (k = 1, …).
    pub fn mountings(&self) -> &[Frame] {
        &self.mountings
    }

    /// The inputs the model takes.
    pub fn input_spec(&self) -> &InputSpec {
        &self.metadata.inputs
    }

    /// Where each segment's actuation inputs start (segment k's are `first[k] .. first[k + 1]`):
    /// the first chambers the training data record (a robot simulated by softkin), else an even
    /// split when the inputs divide evenly among the segments; `None` otherwise.
    pub fn segment_inputs(&self) -> Option<Vec<usize>> {
        let actuation = self.metadata.inputs.actuation;
        let segments = self.metadata.segments;
        let recorded = match softkin::Source::from(self.metadata.source.clone()) {
            softkin::Source::Simulated(s) => s.segments.and_then(|segs| {
                segs.iter()
                    .map(|g| g.first_chamber.map(|c| c as usize))
                    .collect::<Option<Vec<usize>>>()
            }),
            _ => None,
        };
        recorded
            .filter(|f| {
                f.len() == segments
                    && f.windows(2).all(|w| w[0] < w[1])
                    && f.last().is_some_and(|&l| l < actuation)
            })
            .or_else(|| {
                actuation
                    .is_multiple_of(segments)
                    .then(|| (0..segments).map(|k| k * actuation / segments).collect())
            })
    }

    /// Every segment's predicted parameters for `inputs`.
    pub fn predict_params(&self, inputs: &[f64]) -> Result<Vec<Params>, LearnError> {
        self.predict_params_with(&mut self.predictors(), inputs)
    }

    /// One [`Predictor`] per network, for [`RobotModel::predict_params_with`] over many inputs.
    pub fn predictors(&self) -> Vec<Predictor> {
        self.networks.iter().map(TrainedModel::predictor).collect()
    }

    /// [`RobotModel::predict_params`] with the networks' `predictors` kept across calls.
    pub fn predict_params_with(
        &self,
        predictors: &mut [Predictor],
        inputs: &[f64],
    ) -> Result<Vec<Params>, LearnError> {
        let rep = self.metadata.representation;
        let n = encoded_len(rep);
        let mut y = Vec::with_capacity(self.metadata.segments * n);
        for p in predictors.iter_mut() {
            y.extend_from_slice(p.predict_raw(inputs)?);
        }
        y.chunks(n).map(|c| decode(rep, c)).collect()
    }

    /// Every segment's predicted configuration (in its own base frame) for `inputs`.
    pub fn predict(&self, inputs: &[f64]) -> Result<Vec<Configuration>, LearnError> {
        self.predict_params(inputs)?
            .into_iter()
            .enumerate()
            .map(|(k, p)| {
                p.configuration().ok_or_else(|| LearnError::Decode {
                    model: self.metadata.representation,
                    reason: format!("segment {k}: the parameters make no curve"),
                })
            })
            .collect()
    }

    /// The robot predicted for `inputs`: the configurations chained on the mean mountings,
    /// the base at the identity.
    pub fn chain(&self, inputs: &[f64]) -> Result<Chain, LearnError> {
        let configs = self.predict(inputs)?;
        Chain::new(configs, self.mountings.clone()).map_err(|e| LearnError::Decode {
            model: self.metadata.representation,
            reason: e.to_string(),
        })
    }

    /// Whether `dir` holds a robot model (a `robot.json`).
    pub fn is_robot_model(dir: impl AsRef<Path>) -> bool {
        dir.as_ref().join(ROBOT_FILE).is_file()
    }

    /// Write the model to the folder `dir`: each network's folder, then `robot.json` (replaced
    /// last, by temp + rename), which records every network's weights checksum: a save stopped
    /// before it leaves the old `robot.json`, which then refuses the new networks on load. A one-actuator model's files in `dir` itself
    /// are removed once `robot.json` is in place (and [`TrainedModel::save`] removes a
    /// `robot.json`): a folder is one model or the other.
    pub fn save(&self, dir: impl AsRef<Path>) -> Result<(), LearnError> {
        let dir = dir.as_ref();
        let mut metadata = self.metadata.clone();
        metadata.network_checksums.clear();
        for (net, folder) in self.networks.iter().zip(&self.metadata.folders) {
            net.save(dir.join(folder))?;
            metadata
                .network_checksums
                .push(saved_checksum(&dir.join(folder))?);
        }
        let path = dir.join(ROBOT_FILE);
        let json = serde_json::to_string_pretty(&metadata).map_err(|e| {
            LearnError::ModelFile(format!("cannot serialise the robot model's metadata: {e}"))
        })?;
        let cannot = |e: std::io::Error| {
            LearnError::ModelFile(format!("cannot write {}: {e}", path.display()))
        };
        let file = AtomicFile::new(&path).map_err(cannot)?;
        std::fs::write(file.temp_path(), json + "\n").map_err(cannot)?;
        file.commit().map_err(cannot)?;
        // A one-actuator model saved here before is no part of this one.
        for name in [crate::METADATA_FILE, crate::WEIGHTS_FILE] {
            let stale = dir.join(name);
            if stale.is_file() {
                std::fs::remove_file(&stale).map_err(|e| {
                    LearnError::ModelFile(format!(
                        "cannot remove the older model's {}: {e}",
                        stale.display()
                    ))
                })?;
            }
        }
        Ok(())
    }

    /// Read a robot model folder written by [`RobotModel::save`]; errors name the folder or
    /// file that is missing, unreadable or corrupt.
    pub fn load(dir: impl AsRef<Path>) -> Result<RobotModel, LearnError> {
        let dir = dir.as_ref();
        let path = dir.join(ROBOT_FILE);
        let bad = |m: String| LearnError::ModelFile(m);
        if !path.is_file() {
            return Err(bad(format!(
                "{} has no {ROBOT_FILE}: it is not a robot model (a robot model is made by \
                 `softkin train` on a robot dataset)",
                dir.display()
            )));
        }
        let metadata = read_robot_metadata(&path)?;
        let mut networks = Vec::with_capacity(metadata.folders.len());
        for (f, want) in metadata.folders.iter().zip(&metadata.network_checksums) {
            let folder = dir.join(f);
            networks.push(TrainedModel::load(&folder)?);
            let got = saved_checksum(&folder)?;
            if &got != want {
                return Err(bad(format!(
                    "{}: its network {f} is not the one it was saved with (weights checksum \
                     {got}, {ROBOT_FILE} records {want}): the networks and {ROBOT_FILE} come \
                     from different trainings (an interrupted save); train again",
                    dir.display()
                )));
            }
        }
        let mut metadata = metadata;
        // A property of the files, as for one network: checked, then dropped.
        metadata.network_checksums.clear();
        RobotModel::from_parts(metadata, networks)
            .map_err(|e| bad(format!("{}: {e}", dir.display())))
    }
}

/// The metadata of a robot model's `robot.json` at `path`: UTF-8 JSON of this format and
/// version, network folders inside the model folder, one checksum each, 1 to
/// [`softkin::MAX_SEGMENTS`] segments.
fn read_robot_metadata(path: &Path) -> Result<RobotModelMetadata, LearnError> {
    let bad = |m: String| LearnError::ModelFile(m);
    let bytes =
        std::fs::read(path).map_err(|e| bad(format!("cannot read {}: {e}", path.display())))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        bad(format!(
            "{}: byte {at} (0x{:02x}) is not UTF-8; {ROBOT_FILE} is UTF-8 JSON",
            path.display(),
            e.as_bytes()[at]
        ))
    })?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| bad(format!("{} is not valid JSON: {e}", path.display())))?;
    match value.get("format").and_then(|f| f.as_str()) {
        Some(ROBOT_MODEL_FORMAT) => {}
        other => {
            return Err(bad(format!(
                "{} is not a softkin robot model: its `format` is {}, not \
                 \"{ROBOT_MODEL_FORMAT}\"",
                path.display(),
                other.map_or("missing".into(), |f| format!("{f:?}"))
            )))
        }
    }
    match value.get("version").and_then(|v| v.as_u64()) {
        Some(v) if v == ROBOT_MODEL_VERSION as u64 => {}
        other => {
            return Err(bad(format!(
                "{} has robot model format version {}; this softkin reads version \
                 {ROBOT_MODEL_VERSION}",
                path.display(),
                other.map_or("(missing)".into(), |v| v.to_string())
            )))
        }
    }
    let metadata: RobotModelMetadata = serde_json::from_value(value).map_err(|e| {
        bad(format!(
            "{} is not valid robot model metadata: {e}",
            path.display()
        ))
    })?;
    if let Some(f) = metadata
        .folders
        .iter()
        .find(|f| f.is_empty() || f.contains(['/', '\\']) || f.starts_with('.'))
    {
        return Err(bad(format!(
            "{}: network folder {f:?} is not a folder name inside the model folder",
            path.display()
        )));
    }
    if !(1..=softkin::MAX_SEGMENTS).contains(&metadata.segments) {
        return Err(bad(format!(
            "{}: {} segments; a robot has 1 to {}",
            path.display(),
            metadata.segments,
            softkin::MAX_SEGMENTS
        )));
    }
    if metadata.network_checksums.len() != metadata.folders.len() {
        return Err(bad(format!(
            "{}: {} network checksums for {} network folders",
            path.display(),
            metadata.network_checksums.len(),
            metadata.folders.len()
        )));
    }
    Ok(metadata)
}

/// The `weights_checksum` a saved network folder's `model.json` records.
fn saved_checksum(folder: &Path) -> Result<String, LearnError> {
    let path = folder.join(crate::METADATA_FILE);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| LearnError::ModelFile(format!("cannot read {}: {e}", path.display())))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| LearnError::ModelFile(format!("{} is not valid JSON: {e}", path.display())))?;
    value
        .get("weights_checksum")
        .and_then(|v| v.as_str())
        .map(String::from)
        .ok_or_else(|| {
            LearnError::ModelFile(format!(
                "{} records no weights_checksum (a network of a robot model is saved with one)",
                path.display()
            ))
        })
}

/// One robot sample's predicted configurations judged against its data.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobotSampleEvaluation {
    /// The sample's id.
    pub id: String,
    /// Per segment, base first: the predicted configuration against the segment's own data in
    /// its measured base frame.
    pub segments: Vec<SampleEvaluation>,
    /// The chain rebuilt from the predicted configurations' tip frames on the measured
    /// mountings, against the robot's data (end and along the whole robot).
    pub chain: ChainJudgement,
}

/// A robot model judged on a test dataset.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobotEvaluation {
    /// The representation of every segment.
    pub model: Model,
    /// One network or one per segment.
    pub networks: Networks,
    /// Per evaluated sample, in dataset order.
    pub samples: Vec<RobotSampleEvaluation>,
    /// Per segment, summaries over the samples.
    pub per_segment: Vec<EvaluationSummary>,
    /// The chained judgement's summaries (mean/max deviation along the whole robot, the end's
    /// position and angle errors).
    pub chained: EvaluationSummary,
    /// Samples that could not be evaluated, with the reason.
    pub rejected: Vec<RejectedSample>,
}

/// The summary of per-sample errors; `None` when there are none.
fn summary<'a>(
    items: impl Iterator<Item = (f64, f64, f64, &'a softkin::TipErrors)> + Clone,
) -> Option<EvaluationSummary> {
    Some(EvaluationSummary {
        mean_deviation: Summary::of(items.clone().map(|i| i.0))?,
        max_deviation: Summary::of(items.clone().map(|i| i.1))?,
        tip_position_error: Summary::of(items.clone().map(|i| i.2))?,
        tip_tangent_deg: Summary::of(items.clone().map(|i| i.3.tangent))?,
        tip_normal_deg: Summary::of(items.clone().filter_map(|i| i.3.normal)),
        tip_binormal_deg: Summary::of(items.filter_map(|i| i.3.binormal)),
        fit_mean_deviation: None,
    })
}

/// Evaluate a robot model on a robot dataset: for every sample, predict every segment's
/// configuration from its inputs and judge them with [`softkin::judge_chain`] — each segment
/// against its own data in its measured base frame, and the chain rebuilt from the predicted
/// tip frames on the sample's measured mountings against the whole robot (as `softkin fit`
/// judges fits). Samples whose data cannot be judged are listed as rejected.
pub fn evaluate_robot_model(
    model: &RobotModel,
    dataset: &Dataset,
    options: &FitOptions,
) -> Result<RobotEvaluation, LearnError> {
    let segments = model.metadata.segments;
    let mut predictors = model.predictors();
    let mut samples = Vec::new();
    let mut rejected = Vec::new();
    for (index, sample) in dataset.samples.iter().enumerate() {
        let reject = |reason: String| RejectedSample {
            index,
            id: Some(sample.id.clone()),
            reason,
        };
        if sample.segments.len() != segments {
            rejected.push(reject(format!(
                "{} segments; the model is of a robot of {segments}",
                sample.segments.len()
            )));
            continue;
        }
        match evaluate_robot_sample(model, &mut predictors, sample, options)? {
            Ok(evaluation) => samples.push(evaluation),
            Err(reason) => rejected.push(reject(reason)),
        }
    }
    let none = || {
        let first = rejected
            .first()
            .map(|r| format!(" (first: {r})"))
            .unwrap_or_default();
        LearnError::Dataset(format!(
            "no robot sample of the dataset could be evaluated{first}"
        ))
    };
    let chained = summary(samples.iter().map(|s| {
        (
            s.chain.mean_deviation,
            s.chain.max_deviation,
            s.chain.tip_position_error,
            &s.chain.tip_error_deg,
        )
    }))
    .ok_or_else(none)?;
    let per_segment = (0..segments)
        .map(|k| {
            summary(samples.iter().map(move |s| {
                let e = &s.segments[k];
                (
                    e.mean_deviation,
                    e.max_deviation,
                    e.tip_position_error,
                    &e.tip_error_deg,
                )
            }))
            .ok_or_else(none)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(RobotEvaluation {
        model: model.metadata.representation,
        networks: model.metadata.networks,
        samples,
        per_segment,
        chained,
        rejected,
    })
}

/// One robot `sample` evaluated: every segment's configuration predicted from its inputs and
/// judged with [`softkin::judge_chain`]; `Ok(Err(reason))` when the prediction or the judgement
/// fails (the sample is rejected), `Err` when its inputs cannot be read.
fn evaluate_robot_sample(
    model: &RobotModel,
    predictors: &mut [Predictor],
    sample: &softkin::Sample,
    options: &FitOptions,
) -> Result<Result<RobotSampleEvaluation, String>, LearnError> {
    let spec = model.input_spec();
    let inputs = spec.sample_inputs(sample)?;
    let predicted = model
        .predict_params_with(predictors, &inputs)
        .and_then(|p| {
            let c = p
                .iter()
                .map(|x| {
                    x.configuration().ok_or_else(|| LearnError::Decode {
                        model: model.metadata.representation,
                        reason: "the parameters make no curve".into(),
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok((p, c))
        });
    let (params, configs) = match predicted {
        Ok(x) => x,
        Err(e) => return Ok(Err(format!("prediction failed: {e}"))),
    };
    let judged = match judge_chain(sample, &configs, options) {
        Ok(j) => j,
        Err(e) => return Ok(Err(e.to_string())),
    };
    Ok(Ok(RobotSampleEvaluation {
        id: sample.id.clone(),
        segments: judged
            .segments
            .iter()
            .zip(params)
            .map(|(e, p)| SampleEvaluation {
                id: sample.id.clone(),
                params: p,
                mean_deviation: e.mean_deviation,
                max_deviation: e.max_deviation,
                tip_position_error: e.tip_position_error,
                tip_error_deg: e.tip_error_deg,
                fit_mean_deviation: None,
            })
            .collect(),
        chain: judged.chain,
    }))
}
