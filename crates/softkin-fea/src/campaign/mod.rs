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
//! case left `running` (the run was interrupted) is redone. Runners share a folder by the
//! cases' locks (`case-0001/lock` while one solves it; the rule and what it needs of a shared
//! file system: [`CaseLock`]): any number of them, on this host or on the nodes
//! of a cluster, each taking the cases no other holds — a Slurm job array's tasks
//! ([`SlurmJob`](crate::SlurmJob)) are such runners. A shard `i/N` runs only the cases whose
//! 0-based index is ≡ i (mod N), for splitting a campaign between folders; [`collect`] merges
//! whatever all runners have finished.

mod import;
mod lock;
mod run;

pub use import::{collect, ImportSummary};
pub use lock::{CaseLock, LOCK_HEARTBEAT_S, LOCK_POLL_S, LOCK_STALE_S};
pub use run::{
    remove_stale_mesh_folders, run_campaign, threads_per_job, CalculixRunner, CaseRunner, Progress,
    RunOptions, RunSummary,
};

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use softkin::Dataset;
use softkin_sim::{Design, MeshKind};

use crate::deck::{FeaLoad, LoadCase};
use crate::error::FeaError;
use crate::geometry::MeshSettings;
use crate::solve::{FeaOptions, LimitPoint, Provenance};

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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct CampaignFile {
    format: String,
    version: u32,
    design_name: String,
    design_toml: String,
    mesh_size: f64,
    mesh_order: u8,
    /// `tetrahedra` (also what a campaign.json without the key means) or `extruded`.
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

/// Cases whose `case.json` cannot be read: their id and what is wrong.
type Unreadable = Vec<(String, String)>;

/// The `case.json` of the first `count` cases of the campaign folder `dir`; a case whose file is
/// lost or garbled is listed as unreadable (id, what is wrong) with an empty load.
fn read_case_specs(dir: &Path, count: usize) -> Result<(Vec<CaseSpec>, Unreadable), FeaError> {
    let mut cases = Vec::with_capacity(count);
    let mut unreadable = Vec::new();
    for i in 0..count {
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
    Ok((cases, unreadable))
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
        let wanted = Campaign::checked(dir, design, mesh, options, cases)?;
        if dir.join("campaign.json").exists() {
            return Campaign::open(dir)?.resumed_as(wanted);
        }
        wanted.create()
    }

    /// The campaign the arguments describe, every one checked (the design meshable, the mesh
    /// and options valid and agreeing on the paths, the cases of the design); nothing written.
    fn checked(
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
        Ok(Campaign {
            dir: dir.to_path_buf(),
            design: design.clone(),
            mesh: mesh.clone(),
            options: options.clone(),
            cases: specs,
            unreadable: Vec::new(),
        })
    }

    /// This campaign (opened from its folder) resumed as `wanted`: an error when it is another
    /// campaign; else lost case files restored from `wanted` and its run settings taken.
    fn resumed_as(self, wanted: Campaign) -> Result<Campaign, FeaError> {
        let existing = self;
        let dir = &wanted.dir;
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
        match mismatch {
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
        }
    }

    /// Write a new campaign's folder: a folder per case with its `case.json` and a pending
    /// status, then `campaign.json` last (a folder with it is complete).
    fn create(self) -> Result<Campaign, FeaError> {
        let wanted = self;
        let dir = &wanted.dir;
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
            design_name: wanted.design.name.clone(),
            design_toml: wanted.design.to_toml_string(),
            mesh_size: wanted.mesh.size,
            mesh_order: wanted.mesh.order,
            mesh_kind: wanted.mesh.kind.name().to_owned(),
            mesh_axial_size: wanted.mesh.axial_size,
            options: wanted.options.clone(),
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
        let (cases, unreadable) = read_case_specs(dir, file.cases)?;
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

    fn write_status(&self, id: &str, status: &CaseStatus) -> Result<(), FeaError> {
        write_atomic(&self.case_dir(id).join("status.json"), &to_json(status))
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
