//! Saving and loading models: the only file I/O of this crate.
//!
//! A model folder holds two files:
//! - `model.safetensors`: for each layer `i` (input layer 0), `layers.{i}.weight`
//!   (f32, shape `[outputs, inputs]`) and `layers.{i}.bias` (f32, shape `[outputs]`);
//! - `model.json`: the [`ModelMetadata`] (format tag `softkin-model`, version, representation,
//!   inputs, normalisation, architecture, training parameters and history, provenance).

use crate::network::LayerWeights;
use crate::{LearnError, ModelMetadata, TrainedModel, MODEL_FORMAT, MODEL_VERSION};
use candle_core::{DType, Device, Tensor};
use softkin::files::AtomicFile;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The weights' file name in a model folder.
pub const WEIGHTS_FILE: &str = "model.safetensors";
/// The metadata's file name in a model folder.
pub const METADATA_FILE: &str = "model.json";

fn file_error(what: String) -> LearnError {
    LearnError::ModelFile(what)
}

impl TrainedModel {
    /// Write the model to the folder `dir` (created if missing; existing model files are
    /// replaced): `model.safetensors` and `model.json`.
    pub fn save(&self, dir: impl AsRef<Path>) -> Result<(), LearnError> {
        let dir = dir.as_ref();
        std::fs::create_dir_all(dir).map_err(|e| {
            file_error(format!(
                "cannot create the model folder {}: {e}",
                dir.display()
            ))
        })?;
        let mut tensors = HashMap::new();
        for (i, l) in self.layers().iter().enumerate() {
            tensors.insert(
                format!("layers.{i}.weight"),
                Tensor::from_slice(&l.weight, (l.outputs, l.inputs), &Device::Cpu)?,
            );
            tensors.insert(
                format!("layers.{i}.bias"),
                Tensor::from_slice(&l.bias, l.outputs, &Device::Cpu)?,
            );
        }
        // Both files are written beside their targets first and renamed into place only when
        // both are complete (softkin::files).
        let weights = dir.join(WEIGHTS_FILE);
        let cannot = |p: &Path, e: &dyn std::fmt::Display| {
            file_error(format!("cannot write {}: {e}", p.display()))
        };
        let new_weights = AtomicFile::new(&weights).map_err(|e| cannot(&weights, &e))?;
        candle_core::safetensors::save(&tensors, new_weights.temp_path())
            .map_err(|e| cannot(&weights, &e))?;
        // The metadata carries the checksum of the weights exactly as written.
        let written = std::fs::read(new_weights.temp_path()).map_err(|e| cannot(&weights, &e))?;
        // safetensors creates its file private (0600); written again by a plain create, it gets
        // the mode of every other softkin file (0644 under the usual umask).
        std::fs::remove_file(new_weights.temp_path())
            .and_then(|()| std::fs::write(new_weights.temp_path(), &written))
            .map_err(|e| cannot(&weights, &e))?;
        let mut metadata = self.metadata().clone();
        metadata.weights_checksum = Some(softkin_sim::design::fnv1a64(&written));
        metadata.metadata_checksum = None;
        let serialise = |e: serde_json::Error| {
            file_error(format!("cannot serialise the model's metadata: {e}"))
        };
        let mut value = serde_json::to_value(&metadata).map_err(serialise)?;
        let sum = metadata_checksum(&value);
        value["metadata_checksum"] = serde_json::Value::String(sum);
        let json = serde_json::to_string_pretty(&value).map_err(serialise)?;
        let meta = dir.join(METADATA_FILE);
        let new_meta = AtomicFile::new(&meta).map_err(|e| cannot(&meta, &e))?;
        std::fs::write(new_meta.temp_path(), json + "\n").map_err(|e| cannot(&meta, &e))?;
        new_weights.commit().map_err(|e| cannot(&weights, &e))?;
        new_meta.commit().map_err(|e| cannot(&meta, &e))?;
        // A robot model saved here before would otherwise still be what the folder is.
        let stale = dir.join(crate::ROBOT_FILE);
        if stale.is_file() {
            std::fs::remove_file(&stale).map_err(|e| {
                file_error(format!(
                    "cannot remove the older robot model's {}: {e}",
                    stale.display()
                ))
            })?;
        }
        Ok(())
    }

    /// Read a model folder written by [`TrainedModel::save`]. Errors say which folder or file is
    /// missing, unreadable or corrupt, or how the metadata and the weights disagree.
    pub fn load(dir: impl AsRef<Path>) -> Result<TrainedModel, LearnError> {
        let dir = dir.as_ref();
        let (meta_path, weights_path) = model_files(dir)?;
        let mut metadata = read_metadata(&meta_path)?;
        let bytes = std::fs::read(&weights_path)
            .map_err(|e| file_error(format!("cannot read {}: {e}", weights_path.display())))?;
        let tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
            .map_err(|e| corrupt(&weights_path, e.to_string()))?;
        // A property of the files, not of the model: checked, then dropped, so that a loaded
        // model equals the one saved.
        if let Some(want) = metadata.weights_checksum.take() {
            check_checksum(&bytes, &want, &weights_path, &meta_path)?;
        }
        metadata.metadata_checksum = None;
        let layers = layers_from(
            &tensors,
            &metadata.architecture.layer_shapes(),
            &weights_path,
        )?;
        TrainedModel::from_parts(metadata, layers)
            .map_err(|e| file_error(format!("{}: {e}", dir.display())))
    }

    /// Load a model folder and check that it predicts `model` (see
    /// [`TrainedModel::require_representation`]).
    pub fn load_for(
        dir: impl AsRef<Path>,
        model: softkin::Model,
    ) -> Result<TrainedModel, LearnError> {
        let m = TrainedModel::load(dir)?;
        m.require_representation(model)?;
        Ok(m)
    }
}

/// The metadata and weights files of the model folder `dir`; an error unless the folder
/// exists and holds both.
fn model_files(dir: &Path) -> Result<(PathBuf, PathBuf), LearnError> {
    if !dir.is_dir() {
        return Err(file_error(if dir.exists() {
            format!(
                "{} is not a folder; a model is a folder with {METADATA_FILE} and {WEIGHTS_FILE}",
                dir.display()
            )
        } else {
            format!("the model folder {} does not exist", dir.display())
        }));
    }
    let meta_path = dir.join(METADATA_FILE);
    let weights_path = dir.join(WEIGHTS_FILE);
    for p in [&meta_path, &weights_path] {
        if !p.is_file() {
            return Err(file_error(format!(
                "{} has no {}: is it a model folder written by `softkin train`?",
                dir.display(),
                p.file_name().and_then(|n| n.to_str()).unwrap_or_default()
            )));
        }
    }
    Ok((meta_path, weights_path))
}

/// Read `model.json` at `meta_path`: JSON, a softkin model of a version this crate reads,
/// then the metadata itself.
fn read_metadata(meta_path: &Path) -> Result<ModelMetadata, LearnError> {
    let bytes = std::fs::read(meta_path)
        .map_err(|e| file_error(format!("cannot read {}: {e}", meta_path.display())))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        file_error(format!(
            "{}: byte {at} (0x{:02x}) is not UTF-8; model.json is UTF-8 JSON (the file is \
             damaged: retrain, or restore it)",
            meta_path.display(),
            e.as_bytes()[at]
        ))
    })?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| file_error(format!("{} is not valid JSON: {e}", meta_path.display())))?;
    check_format_and_version(&value, meta_path)?;
    let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(1);
    let edited = |what: String| {
        file_error(format!(
            "{}: {what}; the file was edited after it was saved (retrain, or restore it)",
            meta_path.display()
        ))
    };
    match value.get("metadata_checksum") {
        Some(serde_json::Value::String(want)) => {
            let got = metadata_checksum(&value);
            if &got != want {
                return Err(edited(format!(
                    "its contents do not match its metadata_checksum ({got}, recorded {want})"
                )));
            }
        }
        Some(_) => return Err(edited("metadata_checksum is not a string".into())),
        None if version >= 4 => {
            return Err(edited(format!(
                "a version {version} model records a metadata_checksum, and this one has none"
            )))
        }
        None => {}
    }
    if version >= 2 && value.get("weights_checksum").is_none() {
        return Err(edited(format!(
            "a version {version} model records its weights' weights_checksum, and this one has none"
        )));
    }
    serde_json::from_value(value).map_err(|e| {
        file_error(format!(
            "{} is not valid model metadata: {e}",
            meta_path.display()
        ))
    })
}

/// The checksum of a `model.json` value: FNV-1a 64 of its compact JSON with the
/// `metadata_checksum` key left out (keys in sorted order).
fn metadata_checksum(value: &serde_json::Value) -> String {
    let mut rest = value.clone();
    if let Some(o) = rest.as_object_mut() {
        o.remove("metadata_checksum");
    }
    softkin_sim::design::fnv1a64(rest.to_string().as_bytes())
}

/// Check the `format` tag and the `version` (1 to [`MODEL_VERSION`]) of the metadata `value`
/// read from `meta_path`.
fn check_format_and_version(value: &serde_json::Value, meta_path: &Path) -> Result<(), LearnError> {
    match value.get("format").and_then(|f| f.as_str()) {
        Some(MODEL_FORMAT) => {}
        other => {
            return Err(file_error(format!(
                "{} is not a softkin model: its `format` is {}, not \"{MODEL_FORMAT}\"",
                meta_path.display(),
                other.map_or("missing".into(), |f| format!("{f:?}"))
            )))
        }
    }
    match value.get("version").and_then(|v| v.as_u64()) {
        Some(v) if (1..=MODEL_VERSION as u64).contains(&v) => Ok(()),
        other => Err(file_error(format!(
            "{} has model format version {}; this softkin reads versions 1 to {MODEL_VERSION}",
            meta_path.display(),
            other.map_or("(missing)".into(), |v| v.to_string())
        ))),
    }
}

/// The error for a weights file at `weights_path` that cannot be used, and `why`.
fn corrupt(weights_path: &Path, why: String) -> LearnError {
    file_error(format!("{} is corrupt: {why}", weights_path.display()))
}

/// Check the weights file's `bytes` against the checksum `want` that `meta_path` records.
fn check_checksum(
    bytes: &[u8],
    want: &str,
    weights_path: &Path,
    meta_path: &Path,
) -> Result<(), LearnError> {
    let got = softkin_sim::design::fnv1a64(bytes);
    if got != want {
        return Err(file_error(format!(
            "{} does not match its metadata: checksum {got}, {} records {want}. The \
             weights were changed, or they and the metadata come from different \
             trainings (an interrupted save); train again",
            weights_path.display(),
            meta_path.display()
        )));
    }
    Ok(())
}

/// The layers of `shapes` (`(inputs, outputs)` each) from the `tensors` of the weights file
/// at `weights_path`: exactly a weight and a bias per layer.
fn layers_from(
    tensors: &HashMap<String, Tensor>,
    shapes: &[(usize, usize)],
    weights_path: &Path,
) -> Result<Vec<LayerWeights>, LearnError> {
    let expected: usize = 2 * shapes.len();
    if tensors.len() != expected {
        return Err(corrupt(
            weights_path,
            format!(
                "it holds {} tensors; the metadata's architecture needs {expected}",
                tensors.len()
            ),
        ));
    }
    let get = |name: String, dims: &[usize]| tensor_values(tensors, name, dims, weights_path);
    let mut layers = Vec::with_capacity(shapes.len());
    for (i, &(inputs, outputs)) in shapes.iter().enumerate() {
        layers.push(LayerWeights {
            inputs,
            outputs,
            weight: get(format!("layers.{i}.weight"), &[outputs, inputs])?,
            bias: get(format!("layers.{i}.bias"), &[outputs])?,
        });
    }
    Ok(layers)
}

/// The values of the tensor `name` of the weights file at `weights_path`, which must be F32
/// of shape `dims`.
fn tensor_values(
    tensors: &HashMap<String, Tensor>,
    name: String,
    dims: &[usize],
    weights_path: &Path,
) -> Result<Vec<f32>, LearnError> {
    let t = tensors.get(&name).ok_or_else(|| {
        corrupt(
            weights_path,
            format!("it has no tensor {name} (the metadata's architecture needs it)"),
        )
    })?;
    if t.dtype() != DType::F32 || t.dims() != dims {
        return Err(corrupt(
            weights_path,
            format!(
                "{name} is {:?} {:?}; the metadata's architecture needs F32 {dims:?}",
                t.dtype(),
                t.dims()
            ),
        ));
    }
    Ok(t.flatten_all()?.to_vec1::<f32>()?)
}
