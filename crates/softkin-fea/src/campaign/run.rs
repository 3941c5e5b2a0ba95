//! Running a campaign: the runners that solve a case (CalculiX, or a fake in tests) and
//! [`run_campaign`], which runs a shard's unfinished cases in parallel and records each outcome.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use softkin::{Dataset, FeaSource, Source};

use crate::error::FeaError;
use crate::solve::{load_mesh, mesh_design, solve_case, CaseOutcome, MeshedModel, MESH_FILE};
use crate::tools::Tools;

use super::{
    now_unix, write_atomic, Campaign, CaseSpec, CaseState, CaseStatus, Shard, LOCK_POLL_S,
};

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
    /// When the cases left are held by other runners, wait for them (looking every
    /// [`LOCK_POLL_S`]) instead of returning: each ends finished by its holder, or its lock goes
    /// stale (the holder killed: at once on this host, after [`LOCK_STALE_S`](super::LOCK_STALE_S) without a
    /// heartbeat on another) and this runner solves it. What a job array's tasks do, so that a
    /// task killed mid-case loses only that case, which another task redoes.
    pub wait_for_locked: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            jobs: 1,
            threads: threads_per_job(1),
            shard: Shard::ALL,
            retry_failed: false,
            wait_for_locked: false,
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
    /// The runner waits for cases other runners hold ([`RunOptions::wait_for_locked`]); sent
    /// when the set of them changes.
    Waiting {
        /// Their ids.
        ids: Vec<String>,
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
    /// Cases not run because their `case.json` cannot be read (their load is unknown; the
    /// campaign's own command rewrites it, see [`Campaign::unreadable`]).
    pub unreadable: Vec<String>,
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
    let unreadable: Vec<String> = campaign
        .cases
        .iter()
        .enumerate()
        .filter(|(i, c)| opts.shard.contains(*i) && campaign.is_unreadable(&c.id))
        .map(|(_, c)| c.id.clone())
        .collect();
    let mut summary = RunSummary {
        skipped: total - to_run - unreadable.len(),
        unreadable,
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
    run.cases(&pool, &todo)?;
    if opts.wait_for_locked {
        run.wait_for_locked(&pool)?;
    }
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

/// The cases of the shard that are to run (pending, interrupted, with files that cannot be
/// read, or failed when retrying; never one whose load is unknown), and how many cases the
/// shard has in all.
fn cases_to_run<'a>(campaign: &'a Campaign, opts: &RunOptions) -> (Vec<&'a CaseSpec>, usize) {
    let mut todo = Vec::new();
    let mut total = 0;
    for (i, c) in campaign.cases.iter().enumerate() {
        if !opts.shard.contains(i) {
            continue;
        }
        total += 1;
        if campaign.is_unreadable(&c.id) {
            continue;
        }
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
    /// The cases left alone: each one's id and who holds its lock.
    locked: std::sync::Mutex<Vec<(String, String)>>,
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
        summary.locked = self
            .locked
            .into_inner()
            .unwrap_or_default()
            .into_iter()
            .map(|(_, holder)| holder)
            .collect();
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
    /// Run `cases`, `opts.jobs` at a time.
    fn cases(&self, pool: &rayon::ThreadPool, cases: &[&CaseSpec]) -> Result<(), FeaError> {
        let results: Vec<Result<(), FeaError>> = pool.install(|| {
            use rayon::prelude::*;
            cases.par_iter().map(|c| self.case(c)).collect()
        });
        results.into_iter().collect::<Result<Vec<()>, FeaError>>()?;
        Ok(())
    }

    /// Wait for the cases left alone because other runners held them: look at their locks
    /// every [`LOCK_POLL_S`] and run each that is free (finished meanwhile, it is skipped), until
    /// none is left or the run is stopped.
    fn wait_for_locked(&self, pool: &rayon::ThreadPool) -> Result<(), FeaError> {
        let mut shown: Vec<String> = Vec::new();
        loop {
            let waiting: Vec<(String, String)> = self
                .tally
                .locked
                .lock()
                .map(|mut l| std::mem::take(&mut *l))
                .unwrap_or_default();
            if waiting.is_empty() {
                return Ok(());
            }
            let ids: Vec<String> = waiting.iter().map(|(id, _)| id.clone()).collect();
            if ids != shown {
                (self.progress)(&Progress::Waiting { ids: ids.clone() });
                shown = ids;
            }
            let deadline = Instant::now() + Duration::from_secs_f64(LOCK_POLL_S);
            while Instant::now() < deadline && !self.stopped() {
                std::thread::sleep(Duration::from_millis(100));
            }
            if self.stopped() {
                // Still left to their holders.
                self.tally.locked.lock().map(|mut l| *l = waiting).ok();
                return Ok(());
            }
            let cases: Vec<&CaseSpec> = self
                .campaign
                .cases
                .iter()
                .filter(|c| shown.contains(&c.id))
                .collect();
            self.cases(pool, &cases)?;
        }
    }

    /// Whether no new case may start (a runner panicked, or a signal came).
    fn stopped(&self) -> bool {
        self.tally.stop.load(Ordering::SeqCst) || crate::tools::interrupted()
    }

    /// Run case `c` under its lock (left alone when another runner holds it), recording its
    /// status before and after.
    fn case(&self, c: &CaseSpec) -> Result<(), FeaError> {
        if self.stopped() {
            return Ok(());
        }
        let campaign = self.campaign;
        let _lock = match campaign.lock_case(&c.id) {
            Ok(l) => l,
            Err(FeaError::Locked { message }) => {
                self.tally
                    .locked
                    .lock()
                    .map(|mut l| l.push((c.id.clone(), message)))
                    .ok();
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
