//! Where a dataset came from: the typed `source` record of a dataset file.
//!
//! The record is a JSON object whose `kind` says what made the samples: `simulate` (the
//! built-in rod simulator), `fea` (a collected CalculiX campaign, or one case of it), `measured`
//! (motion capture, a CSV pair). Each kind's known keys are typed fields; every other key is
//! kept in `extra` and written back, so a record reads and writes unchanged. A record of another
//! kind, or with no kind, is kept whole as [`Source::Other`].

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// The provenance of a dataset.
// One record per dataset: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// Made by the built-in rod simulator (`kind: "simulate"`).
    Simulated(Simulated),
    /// Solved by CalculiX in a campaign (`kind: "fea"`).
    Fea(Fea),
    /// Measured (`kind: "measured"`).
    Measured(Measured),
    /// Any other record (another kind, no kind, or not an object), kept as written.
    Other(Value),
}

impl Default for Source {
    /// The empty record `{}`.
    fn default() -> Self {
        Source::Other(Value::Object(Map::new()))
    }
}

/// The record of a simulated dataset.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Simulated {
    /// The solver and its settings, in words.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<String>,
    /// The design as TOML (a single actuator).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design: Option<String>,
    /// The design's name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_name: Option<String>,
    /// The design's physics hash (`fnv1a64:…`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_hash: Option<String>,
    /// The robot's name (a robot dataset).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<String>,
    /// Per segment of a robot: its design and mounting.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments: Option<Vec<SimulatedSegment>>,
    /// How the load cases were drawn.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<Value>,
    /// The tip force of every case `[N]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip_force: Option<[f64; 3]>,
    /// The tip moment of every case `[N·m]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip_moment: Option<[f64; 3]>,
    /// What the file is for (the demo's datasets say it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub what: Option<String>,
    /// Every other key, as written.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// One segment of a simulated robot.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimulatedSegment {
    /// The segment's design name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_name: Option<String>,
    /// The design file it was read from (`null` for the built-in design).
    #[serde(default)]
    pub design_file: Option<String>,
    /// The design's physics hash.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_hash: Option<String>,
    /// The design as TOML.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design: Option<String>,
    /// The number of its first chamber across the robot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_chamber: Option<u64>,
    /// How it is mounted on the one before (`twist_deg`, `offset` `[m]`, connector `mass` `[kg]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mounting: Option<Value>,
    /// Every other key, as written.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// The record of an FEA dataset: a collected campaign, or one case's samples.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Fea {
    /// The solver and its version (`CalculiX 2.21`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<String>,
    /// The mesher and its version (`gmsh 4.11.1`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesher: Option<String>,
    /// The design's name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design: Option<String>,
    /// The design's physics hash.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_hash: Option<String>,
    /// The mesh.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<FeaMesh>,
    /// The load fractions of the ramp, one sample each.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load_fractions: Option<Vec<f64>>,
    /// The load stepping (the campaign's step options).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<Value>,
    /// Every case of the campaign: its state and solver counts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cases: Option<Vec<FeaCase>>,
    /// The cases that stopped at a limit point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits: Option<Vec<FeaLimit>>,
    /// The cases not finished when the campaign was collected.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unfinished: Option<Vec<String>>,
    /// The cases whose files could not be read, with the reason.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corrupt: Option<Vec<FeaCorrupt>>,
    /// How many cases are in each state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counts: Option<FeaCounts>,
    /// The solves held out of a calibration (`fea collect --holdout-every`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub holdout: Option<Vec<String>>,
    /// The case (a case folder's own samples).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub case: Option<String>,
    /// The dataset a case was imported from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imported_from: Option<String>,
    /// Every other key, as written.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// The mesh of an FEA campaign.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FeaMesh {
    /// The element size `[m]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<f64>,
    /// The element order (1 or 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub order: Option<u64>,
    /// The kind of mesh (`tet`, `hex`, …).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    /// The axial element size `[m]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axial_size: Option<f64>,
    /// The CalculiX element type.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub element_type: Option<String>,
    /// The number of elements.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elements: Option<u64>,
    /// The number of nodes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nodes: Option<u64>,
    /// Every other key, as written.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// One case of a collected campaign.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FeaCase {
    /// The case id.
    pub id: String,
    /// Its state (`done`, `limit`, `failed`, `pending`, `running`).
    pub state: String,
    /// Converged increments.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub increments: Option<u64>,
    /// Newton iterations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations: Option<u64>,
    /// Increments cut back.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cutbacks: Option<u64>,
    /// The solve's wall time `[s]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solve_seconds: Option<f64>,
    /// The solver's threads.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<u64>,
    /// The dataset it was imported from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imported_from: Option<String>,
    /// Every other key, as written.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// A case that stopped at a limit point.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FeaLimit {
    /// The case id.
    pub id: String,
    /// Every other key (`fraction`, `pressure`, `upper_pressure`, `gravity`), as written.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// A case whose files could not be read.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FeaCorrupt {
    /// The case id.
    pub id: String,
    /// Why it could not be read.
    pub reason: String,
}

/// How many cases of a campaign are in each state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct FeaCounts {
    /// Solved to the full load.
    pub done: u64,
    /// Stopped at a limit point.
    pub limit: u64,
    /// Failed.
    pub failed: u64,
    /// Being solved by a live runner.
    pub running: u64,
    /// Started and left unfinished.
    pub interrupted: u64,
    /// Not started.
    pub pending: u64,
    /// Unreadable.
    pub corrupt: u64,
}

impl FeaCounts {
    /// The cases neither done nor at a limit point.
    pub fn incomplete(&self) -> u64 {
        self.failed + self.running + self.interrupted + self.pending + self.corrupt
    }
}

/// The record of a measured dataset.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Measured {
    /// The file format it was read from (`csv`, …).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub format: Option<String>,
    /// Every other key, as written.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// A `source` record that does not read as its kind: the key and what would be valid.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("source (kind `{kind}`): {reason}")]
pub struct SourceError {
    /// The record's kind.
    pub kind: String,
    /// What is wrong.
    pub reason: String,
}

impl Source {
    /// The record's `kind`, when it has one.
    pub fn kind(&self) -> Option<&str> {
        match self {
            Source::Simulated(_) => Some("simulate"),
            Source::Fea(_) => Some("fea"),
            Source::Measured(_) => Some("measured"),
            Source::Other(v) => v.get("kind").and_then(Value::as_str),
        }
    }

    /// The record read from JSON: typed by its `kind`, the rest kept whole.
    ///
    /// A record of a known kind whose known key has the wrong type is an error naming the key.
    pub fn from_value(value: Value) -> Result<Source, SourceError> {
        let kind = value.get("kind").and_then(Value::as_str).map(str::to_owned);
        let typed = |e: serde_json::Error, kind: &str| SourceError {
            kind: kind.to_owned(),
            reason: e.to_string(),
        };
        let mut value = value;
        let strip = |v: &mut Value| {
            if let Value::Object(o) = v {
                o.remove("kind");
            }
        };
        Ok(match kind.as_deref() {
            Some(k @ "simulate") => {
                strip(&mut value);
                Source::Simulated(serde_json::from_value(value).map_err(|e| typed(e, k))?)
            }
            Some(k @ "fea") => {
                strip(&mut value);
                Source::Fea(serde_json::from_value(value).map_err(|e| typed(e, k))?)
            }
            Some(k @ "measured") => {
                strip(&mut value);
                Source::Measured(serde_json::from_value(value).map_err(|e| typed(e, k))?)
            }
            _ => Source::Other(value),
        })
    }

    /// The record as JSON (keys sorted, as every writer writes them).
    pub fn to_value(&self) -> Value {
        let with_kind = |kind: &str, v: serde_json::Result<Value>| {
            let mut o = match v {
                Ok(Value::Object(o)) => o,
                _ => Map::new(),
            };
            o.insert("kind".into(), Value::from(kind));
            Value::Object(o)
        };
        match self {
            Source::Simulated(s) => with_kind("simulate", serde_json::to_value(s)),
            Source::Fea(s) => with_kind("fea", serde_json::to_value(s)),
            Source::Measured(s) => with_kind("measured", serde_json::to_value(s)),
            Source::Other(v) => v.clone(),
        }
    }

    /// The design hash the record names (a simulated or FEA single actuator).
    pub fn design_hash(&self) -> Option<&str> {
        match self {
            Source::Simulated(s) => s.design_hash.as_deref(),
            Source::Fea(s) => s.design_hash.as_deref(),
            _ => None,
        }
    }

    /// The design's name the record gives.
    pub fn design_name(&self) -> Option<&str> {
        match self {
            Source::Simulated(s) => s.design_name.as_deref(),
            Source::Fea(s) => s.design.as_deref(),
            _ => None,
        }
    }

    /// The FEA record, when this is one.
    pub fn fea(&self) -> Option<&Fea> {
        match self {
            Source::Fea(s) => Some(s),
            _ => None,
        }
    }

    /// The names of the samples' inputs (`input_names`), when the record lists them as strings.
    pub fn input_names(&self) -> Option<Vec<String>> {
        let record = self.to_value();
        let names = record.get("input_names")?.as_array()?;
        names
            .iter()
            .map(|n| n.as_str().map(str::to_owned))
            .collect()
    }
}

impl std::fmt::Display for Source {
    /// The record as JSON text.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.to_value())
    }
}

impl Serialize for Source {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.to_value().serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Source {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let value = Value::deserialize(deserializer)?;
        Source::from_value(value).map_err(serde::de::Error::custom)
    }
}

impl From<Value> for Source {
    /// The record typed by its kind, or kept whole when it does not read as that kind.
    fn from(value: Value) -> Self {
        Source::from_value(value.clone()).unwrap_or(Source::Other(value))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn every_kind_reads_and_writes_back_unchanged() {
        for v in [
            json!({}),
            json!({ "kind": "measured", "format": "csv" }),
            json!({ "kind": "simulate", "solver": "rod", "design_hash": "fnv1a64:1",
                    "sweep": { "n": 3 }, "tip_force": [0.0, 0.0, 0.1], "custom": [1, 2] }),
            json!({ "kind": "fea", "design": "d", "design_hash": "h",
                    "mesh": { "size": 0.003, "order": 2, "elements": 10, "extra_key": true },
                    "cases": [{ "id": "case-0001", "state": "done", "increments": 4 }],
                    "counts": { "done": 1, "limit": 0, "failed": 0, "running": 0,
                                "interrupted": 0, "pending": 0, "corrupt": 0 },
                    "holdout": ["case-0001"] }),
            json!({ "kind": "synthetic", "what": 3 }),
            json!("a string"),
        ] {
            let s = Source::from_value(v.clone()).unwrap();
            assert_eq!(s.to_value(), v);
            assert_eq!(s.to_value().to_string(), v.to_string());
        }
    }

    #[test]
    fn a_known_key_of_the_wrong_type_is_named() {
        let e = Source::from_value(json!({ "kind": "fea", "holdout": 3 })).unwrap_err();
        assert!(e.to_string().contains("fea"), "{e}");
        assert!(e.reason.contains("sequence"), "{e}");
        assert_eq!(
            Source::from(json!({ "kind": "fea", "holdout": 3 })).kind(),
            Some("fea")
        );
    }

    #[test]
    fn accessors_read_the_typed_fields() {
        let s = Source::from_value(json!({ "kind": "fea", "design": "d", "design_hash": "h" }))
            .unwrap();
        assert_eq!(
            (s.kind(), s.design_hash(), s.design_name()),
            (Some("fea"), Some("h"), Some("d"))
        );
        assert!(s.fea().is_some());
        assert_eq!(Source::default().to_value(), json!({}));
    }
}
