//! Campaigns: many load cases of one design, each in its own folder, run in parallel, resumable
//! and shardable, merged into one dataset by [`collect`].
//!
//! # Layout
//!
//! ```text
//! CAMPAIGN/
//!   campaign.json        design (TOML text), mesh and FEA settings, number of cases
//!   mesh/                mesh.geo, mesh.inp, gmsh.log (meshed once, shared by all cases)
//!   case-0001/
//!     case.json          {"id", "pressure" [Pa], "gravity" [m/s²]}
//!     status.json        {"state": pending | running | done | failed, "reason", timings, provenance}
//!     samples.json       the case's samples (softkin-dataset JSON), when any converged
//!     job.inp, job.dat, job.frd, job.sta, ccx.log
//! ```
//!
//! Rerunning a campaign resumes it: `done` and `failed` cases are kept, `pending` ones run, and a
//! case left `running` (the run was interrupted) is redone. A shard `i/N` runs the cases whose
//! 0-based index is ≡ i (mod N), so that a cluster job array can split a campaign; [`collect`]
//! merges whatever all shards have finished.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use serde_json::json;
use softkin::{
    Dataset, FailedCase, FeaCase, FeaCorrupt, FeaCounts, FeaLimit, FeaMesh, FeaSource, Source,
};
use softkin_sim::{Design, MeshKind};

use crate::deck::{FeaLoad, LoadCase};
use crate::error::FeaError;
use crate::geometry::MeshSettings;
use crate::solve::{
    load_mesh, mesh_design, solve_case, CaseOutcome, FeaOptions, LimitPoint, MeshedModel,
    Provenance, MESH_FILE,
};
use crate::tools::Tools;

/// `format` tag of `campaign.json`.
pub const CAMPAIGN_FORMAT: &str = "softkin-fea-campaign";

/// One case of a campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseSpec {
    /// Its id, `case-0001` … (also its folder name).
    pub id: String,
    /// Its load.
    #[serde(flatten)]
    pub load: LoadCase,
}

/// Where a case stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CaseState {
    /// Not run yet.
    Pending,
    /// Running, or interrupted while running (redone on resume).
    Running,
    /// Converged to the full load.
    Done,
    /// Stopped at a limit point of the design (ballooning, snap-through) before the full load:
    /// a property of the design at that load, not a failure; see `limit` for where.
    Limit,
    /// Did not reach the full load for another reason (stalled iterations, a tool failed);
    /// see the reason.
    Failed,
}

impl CaseState {
    /// The state as `status.json` writes it.
    pub fn name(self) -> &'static str {
        match self {
            CaseState::Pending => "pending",
            CaseState::Running => "running",
            CaseState::Done => "done",
            CaseState::Limit => "limit",
            CaseState::Failed => "failed",
        }
    }
}

/// The content of a case's `status.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseStatus {
    /// The state.
    pub state: CaseState,
    /// Why it failed (for `failed`), or where it stopped (for `limit`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// The limit point (for `limit`): the bracket of the ramp fraction and the pressures at
    /// its ends `[Pa]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<LimitPoint>,
    /// When the last run started `[s since the Unix epoch]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub started: Option<f64>,
    /// When it ended `[s since the Unix epoch]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finished: Option<f64>,
    /// Wall time of the case (deck, solve, read) `[s]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seconds: Option<f64>,
    /// The fraction of the ramp reached.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub converged_fraction: Option<f64>,
    /// Samples written to `samples.json`.
    #[serde(default)]
    pub samples: usize,
    /// Mesh and solver facts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
    /// The dataset the case was taken from by [`Campaign::import`] (solved in an earlier
    /// campaign folder of the same campaign), absent for a case solved in this folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imported_from: Option<String>,
}

impl CaseStatus {
    fn pending() -> CaseStatus {
        CaseStatus {
            state: CaseState::Pending,
            reason: None,
            limit: None,
            started: None,
            finished: None,
            seconds: None,
            converged_fraction: None,
            samples: 0,
            provenance: None,
            imported_from: None,
        }
    }
}

/// What [`Campaign::import`] did with the solved cases of a dataset.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ImportSummary {
    /// Cases taken from the dataset: their samples and solver record, marked `imported_from`.
    pub imported: Vec<String>,
    /// Cases this folder had finished itself (done or at a limit point): kept as they are.
    pub kept: Vec<String>,
    /// Cases being solved by a live runner: left to it.
    pub locked: Vec<String>,
}

/// Whether two numbers agree to the digits a JSON round trip keeps.
fn same_number(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct CampaignFile {
    format: String,
    version: u32,
    design_name: String,
    design_toml: String,
    mesh_size: f64,
    mesh_order: u8,
    /// `tetrahedra` (absent in campaigns written before extruded meshes) or `extruded`.
    #[serde(default = "tetrahedra")]
    mesh_kind: String,
    /// Layer thickness of an extruded mesh `[m]`.
    #[serde(default)]
    mesh_axial_size: f64,
    options: FeaOptions,
    cases: usize,
}

/// A campaign folder and what it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Campaign {
    /// The campaign folder.
    pub dir: PathBuf,
    /// The design.
    pub design: Design,
    /// The mesh settings.
    pub mesh: MeshSettings,
    /// The FEA settings (`threads` is set per run from [`RunOptions`]).
    pub options: FeaOptions,
    /// The cases, in order.
    pub cases: Vec<CaseSpec>,
    /// The cases whose `case.json` cannot be read (id, why): their load is not known from the
    /// folder (their entry in `cases` has no pressures). [`collect`] skips them as corrupt; a
    /// resume with the campaign's own command rewrites them and solves them again.
    pub unreadable: Vec<(String, String)>,
}

fn tetrahedra() -> String {
    MeshKind::Tetrahedra.name().to_owned()
}

fn now_unix() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn read_text(path: &Path) -> Result<String, FeaError> {
    std::fs::read_to_string(path).map_err(|e| FeaError::io(path, e))
}

/// Write a file atomically ([`softkin::files::write_atomic`]). Campaign records are not synced
/// when new: a record lost in a crash is found by [`Campaign::health`] and its case redone.
fn write_atomic(path: &Path, text: &str) -> Result<(), FeaError> {
    softkin::files::write_atomic(path, text.as_bytes()).map_err(|e| FeaError::io(path, e))
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, FeaError> {
    let text = read_text(path)?;
    serde_json::from_str(&text)
        .map_err(|e| FeaError::parse(path.display().to_string(), e.line(), e.to_string()))
}

fn to_json<T: Serialize>(v: &T) -> String {
    // Plain data without maps keyed by non-strings: serialisation cannot fail.
    serde_json::to_string_pretty(v).expect("campaign records serialise to JSON") + "\n"
}

/// The most cases a campaign holds.
pub const MAX_CAMPAIGN_CASES: usize = 1_000_000;

/// Case id of the `i`-th case (0-based): `case-0001`, …
pub fn case_id(i: usize) -> String {
    format!("case-{:04}", i + 1)
}

impl Campaign {
    /// Create a campaign folder, or reopen it for a resume when it already holds the same
    /// campaign (same design physics — [`Design::physics_hash`]: its name, range and calibration
    /// may have changed —, mesh, settings and cases; the thread count and time limits may
    /// differ). A folder holding a different campaign is an error that says so.
    pub fn create_or_resume(
        dir: &Path,
        design: &Design,
        mesh: &MeshSettings,
        options: &FeaOptions,
        cases: &[LoadCase],
    ) -> Result<Campaign, FeaError> {
        crate::geometry::check_design(design)?;
        mesh.check(design)?;
        options.check()?;
        if mesh.paths != options.paths {
            return Err(FeaError::invalid(
                "paths",
                format!(
                    "mesh settings have {} paths, FEA options {}",
                    mesh.paths, options.paths
                ),
            ));
        }
        if cases.is_empty() {
            return Err(FeaError::invalid("cases", "no load case given"));
        }
        let specs: Vec<CaseSpec> = cases
            .iter()
            .enumerate()
            .map(|(i, c)| {
                c.check(design, &case_id(i))?;
                Ok(CaseSpec {
                    id: case_id(i),
                    load: c.clone(),
                })
            })
            .collect::<Result<_, FeaError>>()?;
        let wanted = Campaign {
            dir: dir.to_path_buf(),
            design: design.clone(),
            mesh: mesh.clone(),
            options: options.clone(),
            cases: specs,
            unreadable: Vec::new(),
        };
        if dir.join("campaign.json").exists() {
            let existing = Campaign::open(dir)?;
            // The physics, not the file: a design renamed, recalibrated or given a working
            // range since is the same FEA (the hash datasets carry).
            let mismatch = if existing.design.physics_hash() != wanted.design.physics_hash() {
                Some("its design differs (geometry, materials or chambers)")
            } else if existing.mesh != wanted.mesh {
                Some("its mesh settings differ")
            } else if !same_settings(&existing.options, &wanted.options) {
                Some("its FEA settings differ (paths, points, resampling or step)")
            } else if existing.cases.len() != wanted.cases.len()
                || existing
                    .cases
                    .iter()
                    .zip(&wanted.cases)
                    .any(|(e, w)| !existing.is_unreadable(&e.id) && e != w)
            {
                Some("its load cases differ")
            } else {
                None
            };
            return match mismatch {
                // The time limits and threads are how to run, not what: the new ones apply.
                None => {
                    let mut existing = existing;
                    // A case whose case.json was lost gets it back from the command, and is
                    // solved again (its results cannot be tied to its load).
                    for (id, _) in std::mem::take(&mut existing.unreadable) {
                        let Some(i) = existing.cases.iter().position(|c| c.id == id) else {
                            continue;
                        };
                        let cdir = dir.join(&id);
                        std::fs::create_dir_all(&cdir).map_err(|e| FeaError::io(&cdir, e))?;
                        for f in ["status.json", "samples.json"] {
                            let _ = std::fs::remove_file(cdir.join(f));
                        }
                        write_atomic(&cdir.join("case.json"), &to_json(&wanted.cases[i]))?;
                        existing.cases[i] = wanted.cases[i].clone();
                    }
                    existing.options.solve_timeout_s = wanted.options.solve_timeout_s;
                    existing.options.stall_timeout_s = wanted.options.stall_timeout_s;
                    existing.options.mesh_timeout_s = wanted.options.mesh_timeout_s;
                    existing.options.threads = wanted.options.threads;
                    Ok(existing)
                }
                Some(why) => Err(FeaError::Campaign {
                    dir: dir.to_path_buf(),
                    message: format!(
                        "the folder holds another campaign: {why}; choose a new --campaign folder \
                         (or delete this one to start over)"
                    ),
                }),
            };
        }
        std::fs::create_dir_all(dir).map_err(|e| FeaError::io(dir, e))?;
        for c in &wanted.cases {
            let cdir = dir.join(&c.id);
            std::fs::create_dir_all(&cdir).map_err(|e| FeaError::io(&cdir, e))?;
            write_atomic(&cdir.join("case.json"), &to_json(c))?;
            if !cdir.join("status.json").exists() {
                write_atomic(&cdir.join("status.json"), &to_json(&CaseStatus::pending()))?;
            }
        }
        let file = CampaignFile {
            format: CAMPAIGN_FORMAT.into(),
            version: 1,
            design_name: design.name.clone(),
            design_toml: design.to_toml_string(),
            mesh_size: mesh.size,
            mesh_order: mesh.order,
            mesh_kind: mesh.kind.name().to_owned(),
            mesh_axial_size: mesh.axial_size,
            options: options.clone(),
            cases: wanted.cases.len(),
        };
        // Written last: a folder with campaign.json is complete.
        write_atomic(&dir.join("campaign.json"), &to_json(&file))?;
        Ok(wanted)
    }

    /// Open an existing campaign folder.
    pub fn open(dir: &Path) -> Result<Campaign, FeaError> {
        let path = dir.join("campaign.json");
        let file: CampaignFile = read_json(&path)?;
        let name = path.display().to_string();
        if file.format != CAMPAIGN_FORMAT {
            return Err(FeaError::parse(
                name,
                0,
                format!("format is `{}`, expected `{CAMPAIGN_FORMAT}`", file.format),
            ));
        }
        let design = Design::from_toml_str(&file.design_toml).map_err(|e| FeaError::Design {
            field: e.key().unwrap_or("design_toml").to_owned(),
            message: format!("{name}: design_toml: {e}"),
        })?;
        if file.cases > MAX_CAMPAIGN_CASES {
            return Err(FeaError::parse(
                name,
                0,
                format!(
                    "cases is {}, beyond the {MAX_CAMPAIGN_CASES} a campaign may hold",
                    file.cases
                ),
            ));
        }
        let mut cases = Vec::with_capacity(file.cases);
        let mut unreadable = Vec::new();
        for i in 0..file.cases {
            let id = case_id(i);
            let case_path = dir.join(&id).join("case.json");
            let spec = read_json::<CaseSpec>(&case_path).and_then(|spec| {
                if spec.id == id {
                    Ok(spec)
                } else {
                    Err(FeaError::parse(
                        case_path.display().to_string(),
                        0,
                        format!("id is `{}`, expected `{id}`", spec.id),
                    ))
                }
            });
            // Lost (no file) or garbled (not a case spec) makes the case unreadable; any other
            // read error (permissions, a shared folder's hiccup) is the campaign's, and said.
            match spec {
                Ok(spec) => cases.push(spec),
                Err(e @ FeaError::Io { .. })
                    if !matches!(&e, FeaError::Io { source, .. }
                        if source.kind() == std::io::ErrorKind::NotFound) =>
                {
                    return Err(e)
                }
                Err(e) => {
                    unreadable.push((id.clone(), e.to_string()));
                    cases.push(CaseSpec {
                        id,
                        load: LoadCase::pressures(Vec::new()),
                    });
                }
            }
        }
        let kind = MeshKind::from_name(&file.mesh_kind).ok_or_else(|| {
            FeaError::parse(
                &name,
                0,
                format!(
                    "mesh_kind is `{}`, expected `tetrahedra` or `extruded`",
                    file.mesh_kind
                ),
            )
        })?;
        Ok(Campaign {
            dir: dir.to_path_buf(),
            mesh: MeshSettings {
                size: file.mesh_size,
                order: file.mesh_order,
                paths: file.options.paths,
                kind,
                axial_size: if file.mesh_axial_size > 0.0 {
                    file.mesh_axial_size
                } else {
                    2.0 * file.mesh_size
                },
            },
            design,
            options: file.options,
            cases,
            unreadable,
        })
    }

    /// The folder of a case.
    pub fn case_dir(&self, id: &str) -> PathBuf {
        self.dir.join(id)
    }

    /// The status of a case (`pending` when it has no `status.json` yet).
    pub fn status(&self, id: &str) -> Result<CaseStatus, FeaError> {
        let path = self.case_dir(id).join("status.json");
        if !path.exists() {
            return Ok(CaseStatus::pending());
        }
        read_json(&path)
    }

    /// The status of a case whose files are sound: `status.json` parses, and a case with
    /// samples has a `samples.json` that reads as a dataset of that many valid samples. An
    /// error names the file and what is wrong with it (the case is then redone on resume and
    /// skipped by [`collect`]).
    pub fn health(&self, id: &str) -> Result<CaseStatus, FeaError> {
        if let Some((_, why)) = self.unreadable.iter().find(|(u, _)| u == id) {
            return Err(FeaError::Campaign {
                dir: self.dir.clone(),
                message: format!(
                    "{why} (its load is unknown: rerun the campaign's command to solve it again)"
                ),
            });
        }
        let status = self.status(id)?;
        if status.samples > 0 && !matches!(status.state, CaseState::Pending | CaseState::Running) {
            self.samples(id, &status)?;
        }
        Ok(status)
    }

    /// Whether case `id`'s `case.json` could not be read ([`Campaign::unreadable`]).
    pub fn is_unreadable(&self, id: &str) -> bool {
        self.unreadable.iter().any(|(u, _)| u == id)
    }

    /// The samples of a finished case (checked against its status's count).
    fn samples(&self, id: &str, status: &CaseStatus) -> Result<Vec<softkin::Sample>, FeaError> {
        let path = self.case_dir(id).join("samples.json");
        let name = path.display().to_string();
        let loaded = Dataset::from_json_str(&read_text(&path)?)
            .map_err(|e| FeaError::parse(name.clone(), 0, e.to_string()))?;
        if let Some(r) = loaded.rejected.first() {
            return Err(FeaError::parse(name, 0, r.to_string()));
        }
        if let Some(other) = loaded
            .dataset
            .samples
            .iter()
            .find(|x| x.id != id && !x.id.starts_with(&format!("{id}@")))
        {
            return Err(FeaError::parse(
                name,
                0,
                format!(
                    "holds sample `{}`, which is not of {id} (its samples are {id}@F and {id})",
                    other.id
                ),
            ));
        }
        if loaded.dataset.samples.len() != status.samples {
            return Err(FeaError::parse(
                name,
                0,
                format!(
                    "holds {} samples where status.json counts {}",
                    loaded.dataset.samples.len(),
                    status.samples
                ),
            ));
        }
        Ok(loaded.dataset.samples)
    }

    /// Take the solved cases of `dataset`, collected earlier ([`collect`]) from the same
    /// campaign in another folder (one lost with its machine, or a shard run elsewhere), into
    /// this folder, so that a resume does not solve them again and [`collect`] merges them
    /// with the cases solved here. `origin` names the dataset (its file) in errors and in each
    /// imported case's `imported_from`.
    ///
    /// The dataset must be FEA of this design (its design hash), on this mesh (size and order;
    /// kind and layer thickness where it records them) with this ramp's load fractions, and
    /// each of its `done` cases must be a case of this campaign with the same load and one
    /// sample per load fraction; anything else is an error naming the dataset and the case,
    /// and nothing is written. Only `done` cases are taken (a case that failed or stopped at a
    /// limit point there is solved here). A case this folder has finished itself (done or at
    /// a limit point) is kept; one a live runner holds is left to it; a pending, interrupted
    /// or failed one is replaced.
    pub fn import(&self, dataset: &Dataset, origin: &str) -> Result<ImportSummary, FeaError> {
        let bad = |message: String| FeaError::invalid(origin, message);
        let Some(src) = dataset.source.fea() else {
            return Err(bad(
                "not a collected FEA campaign (its `source.kind` is not `fea`); give a dataset \
                 written by `softkin fea collect`"
                    .into(),
            ));
        };
        let hash = self.design.physics_hash();
        if src.design_hash.as_deref() != Some(hash.as_str()) {
            return Err(bad(format!(
                "FEA of another design: its design hash is {}, this campaign's design `{}` has {hash}",
                src.design_hash.as_deref().unwrap_or("missing"),
                self.design.name
            )));
        }
        let mesh = src.mesh.clone().unwrap_or_default();
        let same_mesh = mesh.size.is_some_and(|v| same_number(v, self.mesh.size))
            && mesh.order == Some(u64::from(self.mesh.order))
            && mesh
                .kind
                .as_deref()
                .is_none_or(|k| k == self.mesh.kind.name())
            && mesh
                .axial_size
                .is_none_or(|v| same_number(v, self.mesh.axial_size));
        if !same_mesh {
            return Err(bad(format!(
                "solved on another mesh ({}), this campaign meshes {} elements of order {} at {} m",
                serde_json::to_value(&src.mesh).unwrap_or_default(),
                self.mesh.kind.name(),
                self.mesh.order,
                self.mesh.size
            )));
        }
        let fractions = self.options.step.fractions();
        let theirs: Vec<f64> = src.load_fractions.clone().unwrap_or_default();
        if theirs.len() != fractions.len()
            || theirs
                .iter()
                .zip(&fractions)
                .any(|(a, b)| !same_number(*a, *b))
        {
            return Err(bad(format!(
                "its load fractions {theirs:?} are not this campaign's {fractions:?}"
            )));
        }
        if let Some(step) = &src.step {
            let mine = serde_json::to_value(&self.options.step).unwrap_or_default();
            if step != &mine {
                return Err(bad(format!(
                    "solved with other load steps ({step}), this campaign's are {mine}"
                )));
            }
        }
        let Some(entries) = &src.cases else {
            return Err(bad("lists no cases (`source.cases`)".into()));
        };
        let strip = |text: &Option<String>, prefix: &str| {
            text.as_deref()
                .map(|t| t.strip_prefix(prefix).unwrap_or(t).to_owned())
                .unwrap_or_default()
        };
        // Check everything first: a bad dataset writes nothing.
        let mut solved = Vec::new();
        for e in entries {
            if e.state != "done" {
                continue;
            }
            let id = e.id.as_str();
            let Some(spec) = self.cases.iter().find(|c| c.id == id) else {
                return Err(bad(format!(
                    "case `{id}` is not a case of this campaign ({} cases, case-0001 … {})",
                    self.cases.len(),
                    case_id(self.cases.len() - 1)
                )));
            };
            let below = format!("{id}@");
            let samples: Vec<softkin::Sample> = dataset
                .samples
                .iter()
                .filter(|s| s.id == id || s.id.starts_with(&below))
                .cloned()
                .collect();
            let Some(full) = samples.iter().find(|s| s.id == id) else {
                return Err(bad(format!(
                    "case `{id}` is done but its full-load sample `{id}` is missing"
                )));
            };
            if samples.len() != fractions.len() {
                return Err(bad(format!(
                    "case `{id}` has {} samples, a solved case of this campaign has one per \
                     load fraction ({})",
                    samples.len(),
                    fractions.len()
                )));
            }
            let load = &spec.load;
            let same_load = full.pressure.len() == load.pressure.len()
                && full
                    .pressure
                    .iter()
                    .zip(&load.pressure)
                    .all(|(a, b)| same_number(*a, *b))
                && (0..3).all(|k| same_number(full.gravity[k], load.gravity[k]));
            if !same_load {
                return Err(bad(format!(
                    "case `{id}` was solved at p = {:?} Pa, g = {:?} m/s², this campaign's \
                     `{id}` is p = {:?} Pa, g = {:?} m/s²: the cases differ",
                    full.pressure,
                    full.gravity.as_slice(),
                    load.pressure,
                    load.gravity
                )));
            }
            let count = |k: Option<u64>| k.unwrap_or(0) as usize;
            let provenance = Provenance {
                mesh_size: self.mesh.size,
                element_order: self.mesh.order,
                element_type: mesh.element_type.clone().unwrap_or_default(),
                elements: count(mesh.elements),
                nodes: count(mesh.nodes),
                increments: count(e.increments),
                iterations: count(e.iterations),
                cutbacks: count(e.cutbacks),
                solve_seconds: e.solve_seconds.unwrap_or(0.0),
                threads: count(e.threads),
                ccx_version: strip(&src.solver, "CalculiX "),
                gmsh_version: strip(&src.mesher, "gmsh "),
            };
            solved.push((id.to_owned(), samples, provenance));
        }
        let mut summary = ImportSummary::default();
        for (id, samples, provenance) in solved {
            let _lock = match self.lock_case(&id) {
                Ok(l) => l,
                Err(FeaError::Locked { .. }) => {
                    summary.locked.push(id);
                    continue;
                }
                Err(e) => return Err(e),
            };
            // Read under the lock, as a runner does: a case finished here is final.
            if let Ok(s) = self.health(&id) {
                if matches!(s.state, CaseState::Done | CaseState::Limit) {
                    summary.kept.push(id);
                    continue;
                }
            }
            let dir = self.case_dir(&id);
            let status = CaseStatus {
                state: CaseState::Done,
                seconds: Some(provenance.solve_seconds),
                converged_fraction: Some(1.0),
                samples: samples.len(),
                provenance: Some(provenance),
                imported_from: Some(origin.to_owned()),
                ..CaseStatus::pending()
            };
            let ds = Dataset {
                source: Source::Fea(FeaSource {
                    case: Some(id.clone()),
                    imported_from: Some(origin.to_owned()),
                    ..FeaSource::default()
                }),
                samples,
                failed: Vec::new(),
            };
            // Samples first, the status last: a case whose status says done is complete.
            write_atomic(&dir.join("samples.json"), &ds.to_json_string())?;
            self.write_status(&id, &status)?;
            summary.imported.push(id);
        }
        Ok(summary)
    }

    fn write_status(&self, id: &str, status: &CaseStatus) -> Result<(), FeaError> {
        write_atomic(&self.case_dir(id).join("status.json"), &to_json(status))
    }
}

/// The lock of a case folder while a runner solves it (`lock`: pid, host and start time);
/// its holder touches it every [`LOCK_HEARTBEAT_S`] (its modification time is the holder's
/// heartbeat); removed when dropped.
pub struct CaseLock {
    path: PathBuf,
    /// Stops the heartbeat thread (dropping it ends the thread's wait).
    stop: Option<std::sync::mpsc::Sender<()>>,
    heartbeat: Option<std::thread::JoinHandle<()>>,
}

/// How often the holder of a case lock touches it `[s]`.
pub const LOCK_HEARTBEAT_S: u64 = 60;

/// A lock not touched for this long `[s]` is stale whoever holds it: its runner is gone (ten
/// heartbeats missed; a lock on a shared folder is judged by the file server's clock, which
/// may be a few minutes off this host's).
pub const LOCK_STALE_S: f64 = 600.0;

impl CaseLock {
    fn new(path: PathBuf) -> CaseLock {
        let (stop, wait) = std::sync::mpsc::channel::<()>();
        let touched = path.clone();
        let heartbeat = std::thread::Builder::new()
            .name("case-lock".into())
            .spawn(move || {
                while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
                    wait.recv_timeout(Duration::from_secs(LOCK_HEARTBEAT_S))
                {
                    let touch = std::fs::OpenOptions::new()
                        .append(true)
                        .open(&touched)
                        .and_then(|f| f.set_modified(SystemTime::now()));
                    // The lock gone (taken over as stale): nothing left to keep alive. Any
                    // other failure (a shared folder's hiccup) is tried again next beat.
                    if touch.is_err_and(|e| e.kind() == std::io::ErrorKind::NotFound) {
                        return;
                    }
                }
            })
            .ok();
        CaseLock {
            path,
            stop: Some(stop),
            heartbeat,
        }
    }
}

impl Drop for CaseLock {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(h) = self.heartbeat.take() {
            let _ = h.join();
        }
        // Only a lock that is still this process's: another runner may have taken it over.
        let ours = std::fs::read_to_string(&self.path)
            .ok()
            .and_then(|t| serde_json::from_str::<LockFile>(&t).ok())
            .is_some_and(|h| h.pid == std::process::id() && h.host == host_name());
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[derive(Serialize, Deserialize)]
struct LockFile {
    pid: u32,
    host: String,
    started: f64,
}

fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_owned())
        .unwrap_or_else(|_| "unknown".into())
}

impl Campaign {
    /// Whether a lock (`h`, the file at `path`) is held: touched within [`LOCK_STALE_S`] and,
    /// on this host, by a live process. No runner's own time limits enter: a long solve on
    /// another host keeps its lock alive by its heartbeat.
    fn lock_is_live(path: &Path, h: &LockFile) -> bool {
        let fresh = std::fs::metadata(path)
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_none_or(|age| age.as_secs_f64() < LOCK_STALE_S);
        if h.host == host_name() {
            fresh && softkin::files::process_alive(h.pid)
        } else {
            fresh
        }
    }

    /// Whether a runner is solving case `id` now (its `lock` is live, see
    /// [`Campaign::lock_case`]).
    pub fn is_being_solved(&self, id: &str) -> bool {
        let path = self.case_dir(id).join("lock");
        std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<LockFile>(&t).ok())
            .is_some_and(|h| Campaign::lock_is_live(&path, &h))
    }

    /// Lock a case folder for this process. A lock held by a live process on this host, or by
    /// another host and touched within [`LOCK_STALE_S`], refuses ([`FeaError::Locked`],
    /// naming the holder); a lock whose process is gone (same host) or whose heartbeat stopped
    /// is stale and taken over.
    pub fn lock_case(&self, id: &str) -> Result<CaseLock, FeaError> {
        let path = self.case_dir(id).join("lock");
        let me = LockFile {
            pid: std::process::id(),
            host: host_name(),
            started: now_unix(),
        };
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    f.write_all(to_json(&me).as_bytes())
                        .map_err(|e| FeaError::io(&path, e))?;
                    return Ok(CaseLock::new(path));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let held: Option<LockFile> = std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|t| serde_json::from_str(&t).ok());
                    let live = held
                        .as_ref()
                        .is_some_and(|h| Campaign::lock_is_live(&path, h));
                    if let (true, Some(h)) = (live, &held) {
                        return Err(FeaError::Locked {
                            message: format!(
                                "{id} is being solved by process {} on {} since {:.0} s ago \
                                 (its lock {}); leave it to that runner",
                                h.pid,
                                h.host,
                                now_unix() - h.started,
                                path.display()
                            ),
                        });
                    }
                    // Stale (its process is gone, or its heartbeat stopped): take it over.
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => return Err(FeaError::io(&path, e)),
            }
        }
        Err(FeaError::Locked {
            message: format!("{id}: cannot take over the stale lock {}", path.display()),
        })
    }
}

fn same_settings(a: &FeaOptions, b: &FeaOptions) -> bool {
    a.paths == b.paths && a.points == b.points && a.resample == b.resample && a.step == b.step
}

/// One shard of a campaign: the cases with 0-based index ≡ `index` (mod `count`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, in `0..count`.
    pub index: usize,
    /// Number of shards, ≥ 1.
    pub count: usize,
}

impl Shard {
    /// The whole campaign (`0/1`).
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parse `i/N` (0 ≤ i < N).
    ///
    /// ```
    /// let s = softkin_fea::Shard::parse("2/8")?;
    /// assert_eq!((s.index, s.count), (2, 8));
    /// assert!(softkin_fea::Shard::parse("8/8").is_err());
    /// # Ok::<(), softkin_fea::FeaError>(())
    /// ```
    pub fn parse(text: &str) -> Result<Shard, FeaError> {
        let bad = || {
            FeaError::invalid(
                "shard",
                format!("`{text}` is not of the form i/N with 0 <= i < N (e.g. 0/4)"),
            )
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Whether the shard holds the case of 0-based index `i`.
    pub fn contains(&self, i: usize) -> bool {
        i % self.count == self.index
    }
}

/// How a campaign is run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunOptions {
    /// Cases solved at the same time, ≥ 1.
    pub jobs: usize,
    /// Threads per ccx run, ≥ 1 (see [`threads_per_job`]).
    pub threads: usize,
    /// Which shard to run.
    pub shard: Shard,
    /// Redo the cases that failed before (a limit point is not a failure and is kept).
    pub retry_failed: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            jobs: 1,
            threads: threads_per_job(1),
            shard: Shard::ALL,
            retry_failed: false,
        }
    }
}

/// Threads per ccx run so that `jobs` × threads fits the machine's cores (at least 1).
pub fn threads_per_job(jobs: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    (cores / jobs.max(1)).max(1)
}

/// What solves a case: CalculiX ([`CalculixRunner`]) or, in tests, a fake.
pub trait CaseRunner: Sync {
    /// Called once per [`run_campaign`] before any case runs, when there is a case to run (the
    /// CalculiX runner meshes the design here).
    fn prepare(&self, campaign: &Campaign) -> Result<(), FeaError> {
        let _ = campaign;
        Ok(())
    }

    /// Solve one case in its folder `dir` with `threads` threads.
    fn run(
        &self,
        campaign: &Campaign,
        case: &CaseSpec,
        dir: &Path,
        threads: usize,
    ) -> Result<CaseOutcome, FeaError>;
}

/// The real runner: gmsh once per campaign (into `CAMPAIGN/mesh/`, reused when present), then
/// ccx per case.
#[derive(Debug)]
pub struct CalculixRunner {
    tools: Tools,
    model: OnceLock<MeshedModel>,
}

impl CalculixRunner {
    /// A runner with located tools ([`Tools::locate`]).
    pub fn new(tools: Tools) -> CalculixRunner {
        CalculixRunner {
            tools,
            model: OnceLock::new(),
        }
    }

    /// The meshed model, once [`CaseRunner::prepare`] has run.
    pub fn model(&self) -> Option<&MeshedModel> {
        self.model.get()
    }
}

/// Removes the private meshing folders (`mesh.tmp<pid>`) in a campaign folder that are older
/// than `older_than`: left by a runner that died while meshing. No mesher runs longer than the
/// campaign's mesh timeout, so a folder older than that is stale whichever host (shards on a
/// shared file system) made it. Returns the folders removed.
pub fn remove_stale_mesh_folders(dir: &Path, older_than: Duration) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return removed;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(|n| n.strip_prefix("mesh.tmp")) else {
            continue;
        };
        if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        let age = entry
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok());
        if age.is_some_and(|a| a > older_than) && std::fs::remove_dir_all(entry.path()).is_ok() {
            removed.push(entry.path());
        }
    }
    removed
}

impl CaseRunner for CalculixRunner {
    fn prepare(&self, campaign: &Campaign) -> Result<(), FeaError> {
        if self.model.get().is_some() {
            return Ok(());
        }
        remove_stale_mesh_folders(
            &campaign.dir,
            Duration::from_secs_f64(campaign.options.mesh_timeout_s + 60.0),
        );
        let mesh_dir = campaign.dir.join("mesh");
        let model = if mesh_dir.join(MESH_FILE).exists() {
            let mut m = load_mesh(&campaign.design, &campaign.mesh, &mesh_dir)?;
            m.gmsh_version = self.tools.gmsh_version.clone();
            m
        } else {
            // Mesh into a private folder and rename it into place, so that shards starting
            // together on a shared file system do not trip over each other.
            let tmp = campaign.dir.join(format!("mesh.tmp{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&tmp);
            let m = mesh_design(
                &campaign.design,
                &campaign.mesh,
                &tmp,
                &self.tools,
                campaign.options.mesh_timeout_s,
            )?;
            if std::fs::rename(&tmp, &mesh_dir).is_err() {
                // Another shard won the race: use its mesh.
                let _ = std::fs::remove_dir_all(&tmp);
                let mut m = load_mesh(&campaign.design, &campaign.mesh, &mesh_dir)?;
                m.gmsh_version = self.tools.gmsh_version.clone();
                m
            } else {
                m
            }
        };
        let _ = self.model.set(model);
        Ok(())
    }

    fn run(
        &self,
        campaign: &Campaign,
        case: &CaseSpec,
        dir: &Path,
        threads: usize,
    ) -> Result<CaseOutcome, FeaError> {
        self.prepare(campaign)?;
        let model = self
            .model
            .get()
            .ok_or_else(|| FeaError::Mesh("the design was not meshed".into()))?;
        let mut opts = campaign.options.clone();
        opts.threads = threads;
        solve_case(model, &case.id, &case.load, dir, &self.tools, &opts)
    }
}

/// A progress event of [`run_campaign`], for a progress bar (the library prints nothing).
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// The run starts: `total` cases in this shard, `to_run` of them not finished yet.
    Started {
        /// Cases in this shard.
        total: usize,
        /// Cases that will run (pending or interrupted).
        to_run: usize,
    },
    /// A case starts.
    CaseStarted {
        /// Its id.
        id: String,
    },
    /// A case ended.
    CaseFinished {
        /// Its id.
        id: String,
        /// `Done`, `Limit` or `Failed`.
        state: CaseState,
        /// Its wall time `[s]`.
        seconds: f64,
        /// Why it failed.
        reason: Option<String>,
        /// Cases of this run finished so far (including this one).
        finished: usize,
        /// Cases of this run in all.
        to_run: usize,
    },
}

/// What a [`run_campaign`] call did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunSummary {
    /// Cases of the shard already finished before (skipped).
    pub skipped: usize,
    /// Cases that converged in this run.
    pub done: usize,
    /// Cases that stopped at a limit point of the design in this run.
    pub limit: usize,
    /// Cases that failed in this run (limit points not counted).
    pub failed: usize,
    /// Cases left alone because another runner holds their lock: who holds each.
    pub locked: Vec<String>,
    /// Wall time `[s]`.
    pub seconds: f64,
}

/// Run the unfinished cases of a campaign's shard, `opts.jobs` at a time (see the module docs
/// for resuming). Errors only for problems with the campaign itself (unwritable folder,
/// meshing); a case that fails is recorded as `failed` with its reason and the run goes on.
pub fn run_campaign(
    campaign: &Campaign,
    runner: &dyn CaseRunner,
    opts: &RunOptions,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<RunSummary, FeaError> {
    if opts.jobs == 0 || opts.threads == 0 {
        return Err(FeaError::invalid(
            "jobs",
            "jobs and threads must be at least 1",
        ));
    }
    let start = Instant::now();
    let (todo, total) = cases_to_run(campaign, opts);
    let to_run = todo.len();
    progress(&Progress::Started { total, to_run });
    let mut summary = RunSummary {
        skipped: total - to_run,
        ..RunSummary::default()
    };
    if todo.is_empty() {
        return Ok(summary);
    }
    runner.prepare(campaign)?;
    let run = CampaignRun {
        campaign,
        runner,
        opts,
        progress,
        to_run,
        tally: Tally::default(),
        started_unix: now_unix(),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs)
        .build()
        .map_err(|e| {
            FeaError::invalid("jobs", format!("cannot start {} workers: {e}", opts.jobs))
        })?;
    let results: Vec<Result<(), FeaError>> = pool.install(|| {
        use rayon::prelude::*;
        todo.par_iter().map(|c| run.case(c)).collect()
    });
    results.into_iter().collect::<Result<Vec<()>, FeaError>>()?;
    if crate::tools::interrupted() {
        return Err(FeaError::Interrupted {
            tool: "softkin fea",
            dir: campaign.dir.clone(),
        });
    }
    run.tally.add_to(&mut summary);
    summary.seconds = start.elapsed().as_secs_f64();
    Ok(summary)
}

/// The cases of the shard that are to run (pending, interrupted, unreadable, or failed when
/// retrying), and how many cases the shard has in all.
fn cases_to_run<'a>(campaign: &'a Campaign, opts: &RunOptions) -> (Vec<&'a CaseSpec>, usize) {
    let mut todo = Vec::new();
    let mut total = 0;
    for (i, c) in campaign.cases.iter().enumerate() {
        if !opts.shard.contains(i) {
            continue;
        }
        total += 1;
        match campaign.health(&c.id) {
            // A finished case whose files cannot be read is redone.
            Err(_) => todo.push(c),
            Ok(status) => match status.state {
                CaseState::Done | CaseState::Limit => {}
                CaseState::Failed if !opts.retry_failed => {}
                CaseState::Failed | CaseState::Pending | CaseState::Running => todo.push(c),
            },
        }
    }
    (todo, total)
}

/// The counts of a [`run_campaign`] call, shared by its workers.
#[derive(Default)]
struct Tally {
    finished: AtomicUsize,
    done: AtomicUsize,
    limits: AtomicUsize,
    /// Set when no new case may start: a runner panicked (a bug, or a test simulating a killed
    /// process) or was interrupted, which stops the campaign like a kill would.
    stop: AtomicBool,
    /// Who holds the lock of each case left alone.
    locked: std::sync::Mutex<Vec<String>>,
    /// Cases found finished by another runner once their lock was taken.
    elsewhere: AtomicUsize,
}

impl Tally {
    /// Count a case that ended in `state`; returns the cases finished so far.
    fn count(&self, state: CaseState) -> usize {
        match state {
            CaseState::Done => {
                self.done.fetch_add(1, Ordering::SeqCst);
            }
            CaseState::Limit => {
                self.limits.fetch_add(1, Ordering::SeqCst);
            }
            _ => {}
        }
        self.finished.fetch_add(1, Ordering::SeqCst) + 1
    }

    /// Fill in the summary's counts and locked cases.
    fn add_to(self, summary: &mut RunSummary) {
        summary.skipped += self.elsewhere.load(Ordering::SeqCst);
        summary.locked = self.locked.into_inner().unwrap_or_default();
        summary.done = self.done.load(Ordering::SeqCst);
        summary.limit = self.limits.load(Ordering::SeqCst);
        summary.failed = self.finished.load(Ordering::SeqCst) - summary.done - summary.limit;
    }
}

/// One [`run_campaign`] call: what every worker needs to run a case.
struct CampaignRun<'a> {
    campaign: &'a Campaign,
    runner: &'a dyn CaseRunner,
    opts: &'a RunOptions,
    progress: &'a (dyn Fn(&Progress) + Sync),
    to_run: usize,
    tally: Tally,
    /// When this run started `[s since the Unix epoch]`: a case that failed after it was run
    /// by another runner (with --retry-failed, this run's failures are not retried again).
    started_unix: f64,
}

impl CampaignRun<'_> {
    /// Run case `c` under its lock (left alone when another runner holds it), recording its
    /// status before and after.
    fn case(&self, c: &CaseSpec) -> Result<(), FeaError> {
        if self.tally.stop.load(Ordering::SeqCst) || crate::tools::interrupted() {
            return Ok(());
        }
        let campaign = self.campaign;
        let _lock = match campaign.lock_case(&c.id) {
            Ok(l) => l,
            Err(FeaError::Locked { message }) => {
                self.tally.locked.lock().map(|mut l| l.push(message)).ok();
                return Ok(());
            }
            Err(e) => return Err(e),
        };
        // The to-do list was made when this run started: another runner on the same folder may
        // have finished the case since (it took two cases while this one solved one). Under
        // the lock its status is final: a finished case is not solved twice.
        if let Ok(s) = campaign.health(&c.id) {
            let finished = match s.state {
                CaseState::Done | CaseState::Limit => true,
                CaseState::Failed => {
                    !self.opts.retry_failed || s.started.is_some_and(|t| t > self.started_unix)
                }
                CaseState::Pending | CaseState::Running => false,
            };
            if finished {
                self.tally.elsewhere.fetch_add(1, Ordering::SeqCst);
                return Ok(());
            }
        }
        let dir = campaign.case_dir(&c.id);
        let t0 = Instant::now();
        let mut status = CaseStatus {
            state: CaseState::Running,
            started: Some(now_unix()),
            ..CaseStatus::pending()
        };
        campaign.write_status(&c.id, &status)?;
        let _ = std::fs::remove_file(dir.join("samples.json"));
        (self.progress)(&Progress::CaseStarted { id: c.id.clone() });
        let outcome = self.solve(c, &dir);
        status.finished = Some(now_unix());
        status.seconds = Some(t0.elapsed().as_secs_f64());
        match outcome {
            Ok(out) => record_outcome(&mut status, out, &c.id, &dir)?,
            // Stopped by a signal: the case stays `running` (interrupted), redone on resume; no
            // new case starts.
            Err(e @ FeaError::Interrupted { .. }) => {
                self.tally.stop.store(true, Ordering::SeqCst);
                return Err(e);
            }
            Err(e) => {
                status.state = CaseState::Failed;
                status.reason = Some(format!("failed: {e}"));
            }
        }
        campaign.write_status(&c.id, &status)?;
        let n = self.tally.count(status.state);
        (self.progress)(&Progress::CaseFinished {
            id: c.id.clone(),
            state: status.state,
            seconds: status.seconds.unwrap_or(0.0),
            reason: status.reason.clone(),
            finished: n,
            to_run: self.to_run,
        });
        Ok(())
    }

    /// The runner's outcome of case `c`; a panic stops the campaign and goes on unwinding.
    fn solve(&self, c: &CaseSpec, dir: &Path) -> Result<CaseOutcome, FeaError> {
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            self.runner.run(self.campaign, c, dir, self.opts.threads)
        })) {
            Ok(o) => o,
            Err(panic) => {
                self.tally.stop.store(true, Ordering::SeqCst);
                std::panic::resume_unwind(panic)
            }
        }
    }
}

/// Write the samples of case `id`'s outcome to `dir/samples.json` (when any converged) and
/// set its status from the outcome: done, limit or failed.
fn record_outcome(
    status: &mut CaseStatus,
    out: CaseOutcome,
    id: &str,
    dir: &Path,
) -> Result<(), FeaError> {
    if !out.points.is_empty() {
        let ds = Dataset {
            source: Source::Fea(FeaSource {
                case: Some(id.to_owned()),
                ..FeaSource::default()
            }),
            samples: out.points.iter().map(|p| p.sample.clone()).collect(),
            failed: Vec::new(),
        };
        write_atomic(&dir.join("samples.json"), &ds.to_json_string())?;
    }
    status.samples = out.points.len();
    status.converged_fraction = Some(out.converged_fraction);
    status.provenance = Some(out.provenance);
    match (out.failure, out.limit) {
        (None, _) => status.state = CaseState::Done,
        (Some(reason), Some(limit)) => {
            status.state = CaseState::Limit;
            status.reason = Some(reason);
            status.limit = Some(limit);
        }
        (Some(reason), None) => {
            status.state = CaseState::Failed;
            status.reason = Some(reason);
        }
    }
    Ok(())
}

/// Merge a campaign's finished cases (all shards) into one dataset: the samples of `done`
/// cases, the converged output points below the stop of `limit` and `failed` ones (they are
/// real equilibria at their own, lower load), and every case without a full-load sample under
/// `failed` with its reason (a limit point's reason starts with `limit point near`). Limit
/// points are also listed in `source.limits` (id, ramp-fraction bracket, pressures at both
/// ends, gravity). Cases not finished yet (pending, or interrupted while running) are listed in
/// `source.unfinished`; a case whose files cannot be read is skipped and listed, with what is
/// wrong, in `source.corrupt`; `source.counts` counts the cases by state (done, limit, failed,
/// running — being solved now, its lock live —, interrupted, pending, corrupt). `source` also
/// records the solver, mesher, design, mesh and per-case increments and solve times.
pub fn collect(dir: &Path) -> Result<Dataset, FeaError> {
    let campaign = Campaign::open(dir)?;
    let mut samples = Vec::new();
    let mut failed = Vec::new();
    let mut unfinished = Vec::new();
    let mut limits = Vec::new();
    let mut cases = Vec::new();
    let mut versions: Option<(String, String)> = None;
    let mut mesh_counts = None;
    let mut corrupt = Vec::new();
    let mut counts = FeaCounts::default();
    for c in &campaign.cases {
        let status = match campaign.health(&c.id) {
            Ok(s) => s,
            Err(e) => {
                counts.corrupt += 1;
                corrupt.push(FeaCorrupt {
                    id: c.id.clone(),
                    reason: e.to_string(),
                });
                continue;
            }
        };
        *match status.state {
            CaseState::Pending => &mut counts.pending,
            CaseState::Running if campaign.is_being_solved(&c.id) => &mut counts.running,
            CaseState::Running => &mut counts.interrupted,
            CaseState::Done => &mut counts.done,
            CaseState::Limit => &mut counts.limit,
            CaseState::Failed => &mut counts.failed,
        } += 1;
        if matches!(status.state, CaseState::Pending | CaseState::Running) {
            unfinished.push(c.id.clone());
            continue;
        }
        if status.samples > 0 {
            samples.extend(campaign.samples(&c.id, &status)?);
        }
        if let Some(l) = &status.limit {
            limits.push(limit_record(&c.id, l, c.load.gravity));
        }
        if matches!(status.state, CaseState::Failed | CaseState::Limit) {
            failed.push(FailedCase {
                id: c.id.clone(),
                pressure: c.load.pressure.clone(),
                gravity: c.load.gravity,
                reason: status.reason.clone().unwrap_or_else(|| "failed".into()),
            });
        }
        if let Some(p) = &status.provenance {
            versions.get_or_insert((p.ccx_version.clone(), p.gmsh_version.clone()));
            mesh_counts.get_or_insert((p.elements, p.nodes, p.element_type.clone()));
        }
        cases.push(case_record(&c.id, &status));
    }
    let (ccx, gmsh) = versions.unwrap_or_default();
    let (elements, nodes, element_type) = mesh_counts.unwrap_or_default();
    let source = Source::Fea(FeaSource {
        solver: Some(format!("CalculiX {ccx}")),
        mesher: Some(format!("gmsh {gmsh}")),
        design: Some(campaign.design.name.clone()),
        design_hash: Some(campaign.design.physics_hash()),
        mesh: Some(FeaMesh {
            size: Some(campaign.mesh.size),
            order: Some(u64::from(campaign.mesh.order)),
            kind: Some(campaign.mesh.kind.name().to_owned()),
            axial_size: Some(campaign.mesh.axial_size),
            element_type: Some(element_type),
            elements: Some(elements as u64),
            nodes: Some(nodes as u64),
            extra: serde_json::Map::new(),
        }),
        load_fractions: Some(campaign.options.step.fractions()),
        step: Some(serde_json::to_value(&campaign.options.step).unwrap_or_default()),
        cases: Some(cases),
        limits: Some(limits),
        unfinished: Some(unfinished),
        corrupt: Some(corrupt),
        counts: Some(counts),
        ..FeaSource::default()
    });
    Ok(Dataset {
        source,
        samples,
        failed,
    })
}

/// A collected case's record: its state and, when it was solved, the solver's counts.
fn case_record(id: &str, status: &CaseStatus) -> FeaCase {
    let mut record = FeaCase {
        id: id.to_owned(),
        state: status.state.name().to_owned(),
        ..FeaCase::default()
    };
    if let Some(p) = &status.provenance {
        record.increments = Some(p.increments as u64);
        record.iterations = Some(p.iterations as u64);
        record.cutbacks = Some(p.cutbacks as u64);
        record.solve_seconds = Some(p.solve_seconds);
        record.threads = Some(p.threads as u64);
        record.imported_from.clone_from(&status.imported_from);
    }
    record
}

/// A limit point's record: the bracketing load fractions and pressures, and the case's gravity.
fn limit_record(id: &str, l: &LimitPoint, gravity: [f64; 3]) -> FeaLimit {
    let mut extra = serde_json::Map::new();
    extra.insert("fraction".into(), json!([l.fraction, l.upper_fraction]));
    extra.insert("pressure".into(), json!(l.pressure));
    extra.insert("upper_pressure".into(), json!(l.upper_pressure));
    extra.insert("gravity".into(), json!(gravity));
    FeaLimit {
        id: id.to_owned(),
        extra,
    }
}
