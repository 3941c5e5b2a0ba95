//! Moving solved cases between a campaign and datasets: [`Campaign::import`] takes a dataset's
//! solved cases into a folder, [`collect`] merges a folder's finished cases into one dataset.

use std::path::Path;

use serde_json::json;
use softkin::{
    Dataset, FailedCase, FeaCase, FeaCorrupt, FeaCounts, FeaLimit, FeaMesh, FeaSource, Source,
};

use crate::error::FeaError;
use crate::solve::{LimitPoint, Provenance};

use super::{case_id, write_atomic, Campaign, CaseSpec, CaseState, CaseStatus};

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

impl Campaign {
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
        self.check_import_source(src, origin)?;
        let Some(entries) = &src.cases else {
            return Err(bad("lists no cases (`source.cases`)".into()));
        };
        // Check everything first: a bad dataset writes nothing.
        let mut solved = Vec::new();
        for e in entries {
            if e.state != "done" {
                continue;
            }
            solved.push(self.imported_case(e, dataset, src, origin)?);
        }
        self.write_imported(solved, origin)
    }

    /// That a collected dataset's `src` is FEA of this campaign: its design hash, its mesh, its
    /// ramp's load fractions and load steps.
    fn check_import_source(&self, src: &FeaSource, origin: &str) -> Result<(), FeaError> {
        let bad = |message: String| FeaError::invalid(origin, message);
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
        Ok(())
    }

    /// The `done` case `e` of a collected `dataset` (of source `src`, named `origin`) checked
    /// against this campaign's case of that id (its load, one sample per load fraction): its
    /// id, its samples and the provenance its status will record.
    fn imported_case(
        &self,
        e: &FeaCase,
        dataset: &Dataset,
        src: &FeaSource,
        origin: &str,
    ) -> Result<(String, Vec<softkin::Sample>, Provenance), FeaError> {
        let bad = |message: String| FeaError::invalid(origin, message);
        let mesh = src.mesh.clone().unwrap_or_default();
        let fractions = self.options.step.fractions();
        let strip = |text: &Option<String>, prefix: &str| {
            text.as_deref()
                .map(|t| t.strip_prefix(prefix).unwrap_or(t).to_owned())
                .unwrap_or_default()
        };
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
        Ok((id.to_owned(), samples, provenance))
    }

    /// Write the checked `solved` cases (id, samples, provenance) of the dataset `origin` into
    /// their folders, each under its lock: a case finished here is kept, a locked one left.
    fn write_imported(
        &self,
        solved: Vec<(String, Vec<softkin::Sample>, Provenance)>,
        origin: &str,
    ) -> Result<ImportSummary, FeaError> {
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
    let mut collected = Collected::default();
    for c in &campaign.cases {
        collected.add(&campaign, c)?;
    }
    Ok(collected.into_dataset(&campaign))
}

/// What [`collect`] gathers from a campaign's cases, in case order.
#[derive(Default)]
struct Collected {
    samples: Vec<softkin::Sample>,
    failed: Vec<FailedCase>,
    unfinished: Vec<String>,
    limits: Vec<FeaLimit>,
    cases: Vec<FeaCase>,
    /// The ccx and gmsh versions of the first solved case.
    versions: Option<(String, String)>,
    /// Elements, nodes and element type of the first solved case's mesh.
    mesh_counts: Option<(usize, usize, String)>,
    corrupt: Vec<FeaCorrupt>,
    counts: FeaCounts,
}

impl Collected {
    /// Case `c` of `campaign`, counted by its state: an unreadable one listed as corrupt, an
    /// unfinished one as unfinished, a finished one's samples, limit point, failure and
    /// record taken.
    fn add(&mut self, campaign: &Campaign, c: &CaseSpec) -> Result<(), FeaError> {
        let counts = &mut self.counts;
        let status = match campaign.health(&c.id) {
            Ok(s) => s,
            Err(e) => {
                counts.corrupt += 1;
                self.corrupt.push(FeaCorrupt {
                    id: c.id.clone(),
                    reason: e.to_string(),
                });
                return Ok(());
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
            self.unfinished.push(c.id.clone());
            return Ok(());
        }
        if status.samples > 0 {
            self.samples.extend(campaign.samples(&c.id, &status)?);
        }
        if let Some(l) = &status.limit {
            self.limits.push(limit_record(&c.id, l, c.load.gravity));
        }
        if matches!(status.state, CaseState::Failed | CaseState::Limit) {
            self.failed.push(FailedCase {
                id: c.id.clone(),
                pressure: c.load.pressure.clone(),
                gravity: c.load.gravity,
                reason: status.reason.clone().unwrap_or_else(|| "failed".into()),
            });
        }
        if let Some(p) = &status.provenance {
            self.versions
                .get_or_insert((p.ccx_version.clone(), p.gmsh_version.clone()));
            self.mesh_counts
                .get_or_insert((p.elements, p.nodes, p.element_type.clone()));
        }
        self.cases.push(case_record(&c.id, &status));
        Ok(())
    }

    /// The dataset of the gathered cases, its `source` the campaign's FEA provenance.
    fn into_dataset(self, campaign: &Campaign) -> Dataset {
        let (ccx, gmsh) = self.versions.unwrap_or_default();
        let (elements, nodes, element_type) = self.mesh_counts.unwrap_or_default();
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
            cases: Some(self.cases),
            limits: Some(self.limits),
            unfinished: Some(self.unfinished),
            corrupt: Some(self.corrupt),
            counts: Some(self.counts),
            ..FeaSource::default()
        });
        Dataset {
            source,
            samples: self.samples,
            failed: self.failed,
        }
    }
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
