//! `softkin fea`, `softkin fea collect`, `softkin fea import` and `softkin fea slurm`.

use crate::args::{FeaArgs, FeaCommand, FeaRunArgs, FeaSlurmArgs};
use crate::output::outln;
use crate::simulate::{design_pressures, load_design, sweep_max_pressure, vec3};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use softkin_fea::{
    cases_from_csv, collect, latin_hypercube_cases, run_campaign, threads_per_job, CalculixRunner,
    Campaign, CaseState, FeaLoad, FeaOptions, LoadCase, MeshSettings, Progress, RunOptions,
    RunSummary, Shard, SlurmJob, SlurmTime, SolveProgress, Tools,
};
use softkin_sim::Design;
use std::collections::HashMap;
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

pub fn run(a: &FeaArgs) -> Result<ExitCode> {
    match &a.command {
        Some(FeaCommand::Collect(c)) => {
            crate::files::check_dataset_output(
                "--output",
                &c.output,
                &[("campaign folder", &c.campaign)],
            )?;
            let mut dataset = collect(&c.campaign)
                .with_context(|| format!("cannot collect the campaign {}", c.campaign.display()))?;
            if let Some(k) = c.holdout_every {
                if k == 0 {
                    bail!("--holdout-every: give K >= 1 (every K-th solve is held out)");
                }
                let ids: Vec<String> = Campaign::open(&c.campaign)?
                    .cases
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| (i + 1) % k == 0)
                    .map(|(_, case)| case.id.clone())
                    .collect();
                if let softkin::Source::Fea(f) = &mut dataset.source {
                    f.holdout = Some(ids);
                }
            }
            crate::files::write_dataset(&c.output, &dataset)?;
            let fea = dataset.source.fea().cloned().unwrap_or_default();
            let limit_ids: Vec<&str> = fea.limits.iter().flatten().map(|l| l.id.as_str()).collect();
            let is_limit = |id: &str| limit_ids.contains(&id);
            let counts = fea.counts.unwrap_or_default();
            outln!(
                "collected {} sample(s) from {} → {}; cases: {} done, {} at a limit point, {} failed, \
                 {} being solved, {} interrupted, {} pending, {} corrupt",
                dataset.samples.len(),
                c.campaign.display(),
                c.output.display(),
                counts.done,
                counts.limit,
                counts.failed,
                counts.running,
                counts.interrupted,
                counts.pending,
                counts.corrupt
            );
            for f in &dataset.failed {
                if is_limit(&f.id) {
                    eprintln!("limit: {}: {}", f.id, f.reason);
                } else {
                    eprintln!("failed: {}: {}", f.id, f.reason);
                }
            }
            for x in fea.corrupt.iter().flatten() {
                eprintln!("corrupt (skipped): {}: {}", x.id, x.reason);
            }
            let incomplete = counts.incomplete();
            if incomplete > 0 && !c.partial {
                eprintln!(
                    "{incomplete} case(s) neither done nor at a limit point: the dataset is \
                     partial (exit status 3; --partial makes it 0)"
                );
                return Ok(ExitCode::from(3));
            }
            Ok(ExitCode::SUCCESS)
        }
        Some(FeaCommand::Import(i)) => {
            let campaign = Campaign::open(&i.campaign)
                .with_context(|| format!("campaign {}", i.campaign.display()))?;
            import(&campaign, &i.datasets)?;
            Ok(ExitCode::SUCCESS)
        }
        Some(FeaCommand::Slurm(s)) => slurm(s),
        None => campaign(&a.run),
    }
}

/// Import the solved cases of `datasets` into `campaign` ([`Campaign::import`]), saying what
/// was taken, kept and left to a live runner. All datasets are read before any is imported;
/// each is checked whole before anything of it is written.
fn import(campaign: &Campaign, datasets: &[std::path::PathBuf]) -> Result<()> {
    import_loaded(campaign, &read_resume_datasets(datasets)?)
}

/// Read the datasets to import, each whole (no rejected sample).
fn read_resume_datasets(
    datasets: &[std::path::PathBuf],
) -> Result<Vec<(&std::path::PathBuf, softkin::Dataset)>> {
    let mut loaded = Vec::new();
    for path in datasets {
        let l = crate::files::read_dataset(path)?;
        if let Some(r) = l.rejected.first() {
            bail!(
                "{}: {r}; a dataset to resume from must be whole, as `softkin fea collect` wrote it",
                path.display()
            );
        }
        loaded.push((path, l.dataset));
    }
    Ok(loaded)
}

/// Import datasets read by [`read_resume_datasets`] into `campaign`, saying what was taken.
fn import_loaded(
    campaign: &Campaign,
    loaded: &[(&std::path::PathBuf, softkin::Dataset)],
) -> Result<()> {
    for (path, dataset) in loaded {
        let origin = path.display().to_string();
        let s = campaign.import(dataset, &origin)?;
        outln!(
            "{}: {} solved case(s) imported from {origin}, {} finished here (kept), {} being solved \
             (left to their runner)",
            campaign.dir.display(),
            s.imported.len(),
            s.kept.len(),
            s.locked.len()
        );
    }
    Ok(())
}

/// The time a case still needs `[s]` at the pace of its increments so far: `elapsed` for the
/// `load` (0–1) done; none before any load is done.
fn time_left(elapsed: f64, load: f64) -> Option<f64> {
    (load > 0.0 && load < 1.0 && elapsed > 0.0).then(|| elapsed * (1.0 - load) / load)
}

/// A duration in words: `42 s`, `12 min`, `3.1 h`.
fn duration_words(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

/// The progress bar of a campaign run. It counts load, not cases: each case is 1000 units, of
/// which the running ones have done the fraction of their ramp that ccx's `.sta` shows, so the
/// ETA moves within a case.
struct LoadBar<'a> {
    bar: ProgressBar,
    campaign: &'a Campaign,
    /// Load steps of each case (gravity is ramped in its own step before the pressures).
    steps: HashMap<&'a str, u32>,
    /// The running cases with their start.
    running: Mutex<Vec<(String, Instant)>>,
    /// Cases finished in this run.
    finished: Mutex<u64>,
}

impl<'a> LoadBar<'a> {
    fn new(campaign: &'a Campaign) -> LoadBar<'a> {
        let bar = ProgressBar::new(0).with_style(
            ProgressStyle::with_template(
                "fea {bar:30} {percent:>3}% of the load, {elapsed} elapsed, ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        let steps = campaign
            .cases
            .iter()
            .map(|c| (c.id.as_str(), c.load.steps()))
            .collect();
        LoadBar {
            bar,
            campaign,
            steps,
            running: Mutex::new(Vec::new()),
            finished: Mutex::new(0),
        }
    }

    /// The load a running case has done (0–1) from its `.sta`, and the words for it.
    fn case_state(&self, id: &str, start: Instant) -> (f64, String) {
        let steps = self.steps.get(id).copied().unwrap_or(1);
        let sta = std::fs::read_to_string(self.campaign.case_dir(id).join("job.sta")).ok();
        let elapsed = start.elapsed().as_secs_f64();
        let Some(p) = sta.as_deref().and_then(SolveProgress::from_sta) else {
            return (0.0, format!("{id}: starting ccx, {elapsed:.0} s"));
        };
        // Each step counts as an equal share of the case.
        let step = p.step.min(steps);
        let load = (f64::from(step - 1) + p.fraction) / f64::from(steps);
        let what = if steps > 1 {
            let kind = if step == 1 { "gravity" } else { "pressure" };
            format!("step {step}/{steps} ({kind})")
        } else {
            "ramp".to_string()
        };
        let cut = if p.cutbacks > 0 {
            format!(", {} cut back", p.cutbacks)
        } else {
            String::new()
        };
        let words = format!(
            "{id}: {what} at {:.0} %, {} increments converged{cut}, {}{}",
            100.0 * p.fraction,
            p.increments,
            duration_words(elapsed),
            time_left(elapsed, load)
                .map_or_else(String::new, |t| format!(", ~{} left", duration_words(t)))
        );
        (load, words)
    }

    /// Redraws the bar from the finished cases and the running cases' `.sta` files.
    fn show(&self) {
        let running = self.running.lock().unwrap_or_else(|e| e.into_inner());
        let mut load = 0.0;
        let mut parts = Vec::new();
        for (id, start) in running.iter() {
            let (l, words) = self.case_state(id, *start);
            load += l;
            parts.push(words);
        }
        let finished = *self.finished.lock().unwrap_or_else(|e| e.into_inner());
        self.bar
            .set_position(finished * 1000 + (1000.0 * load) as u64);
        if !parts.is_empty() || finished > 0 {
            // (Before the first case: the meshing message stays.)
            self.bar.set_message(parts.join("; "));
        }
    }

    /// A line above the bar; on stderr as it is when the bar is hidden (not a terminal: a
    /// cluster job's log).
    fn say(&self, line: String) {
        if self.bar.is_hidden() {
            eprintln!("{line}");
        } else {
            self.bar.println(line);
        }
    }

    /// Follows the campaign's progress events.
    fn on(&self, p: &Progress) {
        match p {
            Progress::Started { total, to_run } => {
                self.bar.set_length(*to_run as u64 * 1000);
                self.say(format!(
                    "{total} case(s) in this shard, {} already finished, {to_run} to run",
                    total - to_run
                ));
            }
            Progress::CaseStarted { id } => {
                self.running
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push((id.clone(), Instant::now()));
                self.show();
                if self.bar.is_hidden() {
                    eprintln!("{id}: started");
                }
            }
            Progress::CaseFinished {
                id,
                state,
                seconds,
                reason,
                ..
            } => {
                self.running
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .retain(|(r, _)| r != id);
                *self.finished.lock().unwrap_or_else(|e| e.into_inner()) += 1;
                self.show();
                self.say(match reason {
                    Some(r) => format!("{id}: {state:?} after {seconds:.0} s: {r}"),
                    None => format!("{id}: {state:?} in {seconds:.0} s"),
                });
            }
            Progress::Waiting { ids } => self.say(format!(
                "waiting for {} case(s) other runners hold: {}",
                ids.len(),
                ids.join(", ")
            )),
        }
    }
}

/// Create or resume a campaign and run its (shard's) unfinished cases with CalculiX.
pub fn run_fea(
    dir: &Path,
    design: &softkin_sim::Design,
    mesh: &MeshSettings,
    options: &FeaOptions,
    cases: &[LoadCase],
    run: &RunOptions,
    resume_from: &[std::path::PathBuf],
) -> Result<RunSummary> {
    let tools = Tools::locate()?;
    let campaign = write_campaign(dir, design, mesh, options, cases, resume_from)?;
    run_written(&campaign, tools, run)
}

/// Create or resume the campaign folder `dir` and import the datasets `resume_from` into it.
/// The datasets are read before the folder is made; a folder made here is removed again when
/// they do not belong to its campaign.
fn write_campaign(
    dir: &Path,
    design: &softkin_sim::Design,
    mesh: &MeshSettings,
    options: &FeaOptions,
    cases: &[LoadCase],
    resume_from: &[std::path::PathBuf],
) -> Result<Campaign> {
    let loaded = read_resume_datasets(resume_from)?;
    let fresh = !dir.exists();
    let campaign = Campaign::create_or_resume(dir, design, mesh, options, cases)
        .with_context(|| format!("campaign {}", dir.display()))?;
    if let Err(e) = import_loaded(&campaign, &loaded) {
        if fresh {
            let _ = std::fs::remove_dir_all(dir);
        }
        return Err(e);
    }
    Ok(campaign)
}

/// Run a written campaign's unfinished cases with CalculiX, showing progress.
fn run_written(campaign: &Campaign, tools: Tools, run: &RunOptions) -> Result<RunSummary> {
    let runner = CalculixRunner::new(tools);
    let bar = LoadBar::new(campaign);
    let done = AtomicBool::new(false);
    bar.bar
        .set_message("meshing the design with gmsh (kept in the campaign for later runs)");
    let summary = std::thread::scope(|scope| {
        scope.spawn(|| {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(500));
                bar.show();
            }
        });
        let summary = run_campaign(campaign, &runner, run, &|p: &Progress| bar.on(p));
        done.store(true, Ordering::Relaxed);
        summary
    })?;
    bar.bar.finish_and_clear();
    Ok(summary)
}

/// Refuses a case of a cases file below vacuum, or beyond the design's pressure bound unless
/// `--allow-beyond-range`.
fn check_file_cases(
    file: &Path,
    cases: &[LoadCase],
    design: &Design,
    allow_beyond: bool,
) -> Result<()> {
    use softkin_sim::plausible::{pressure, PressureIssue};
    for (i, c) in cases.iter().enumerate() {
        let case = || {
            format!(
                "{}: case {} (data row {})",
                file.display(),
                softkin_fea::case_id(i),
                i + 1
            )
        };
        // Vacuum first (whatever is allowed), then gravity, then the design's bound.
        if let Some(p) = pressure(&c.pressure, design, true) {
            bail!(
                "{}: {} Pa is below vacuum (-101325 Pa gauge)",
                case(),
                p.value
            );
        }
        crate::simulate::check_gravity(c.gravity, &case(), allow_beyond)?;
        if let Some(p) = pressure(&c.pressure, design, allow_beyond) {
            if let PressureIssue::BeyondBound(bound) = p.issue {
                bail!(
                    "{}: {:.1} mbar is beyond what the design can take ({:.1} mbar); \
                     --allow-beyond-range solves it anyway",
                    case(),
                    p.value / 100.0,
                    bound / 100.0
                );
            }
        }
    }
    Ok(())
}

/// The load cases `a` asks for: a Latin hypercube (`--cases`), a cases file, or one case.
fn load_cases(a: &FeaRunArgs, design: &Design) -> Result<Vec<LoadCase>> {
    let g = vec3(&a.gravity, "--gravity")?;
    crate::simulate::check_gravity(g, "--gravity", a.allow_beyond_range)?;
    let pressures = design_pressures(&a.pressure, design, a.allow_beyond_range)?;
    Ok(match (a.cases, &a.cases_file) {
        (Some(n), _) => {
            if n == 0 || n > MAX_FEA_CASES {
                bail!("--cases: {n} cases; give 1 to {MAX_FEA_CASES}");
            }
            let max = sweep_max_pressure(&pressures, design);
            let ranges: Vec<(f64, f64)> = max.iter().map(|&m| (0.0, m)).collect();
            latin_hypercube_cases(n, &ranges, g, a.seed)?
        }
        (None, Some(file)) => {
            let text = crate::files::read_text(file, "cases file")?;
            let chambers = design.chambers.len();
            let cases = cases_from_csv(&text, &file.display().to_string(), chambers, g)?;
            if cases.len() > MAX_FEA_CASES {
                bail!(
                    "{}: {} cases; a campaign holds at most {MAX_FEA_CASES}",
                    file.display(),
                    cases.len()
                );
            }
            check_file_cases(file, &cases, design, a.allow_beyond_range)?;
            cases
        }
        (None, None) => match pressures {
            Some(p) if a.find_limit && p.iter().all(|&x| x == 0.0) => bail!(
                "--find-limit ramps the load toward --pressure, which is zero in every chamber: \
                 give the direction and upper end of the ramp (e.g. --pressure 400mbar,0,0)"
            ),
            Some(p) => vec![LoadCase::pressures(p).with_gravity(g)],
            None => bail!(
                "give the load: --pressure P0,P1,P2, --cases N [--seed S], or --cases-file CSV"
            ),
        },
    })
}

/// The most cases solved at the same time (`--jobs`).
const MAX_JOBS: usize = 256;
/// The most points per output path (`--points`).
const MAX_POINTS: usize = 100_000;
/// The most cases of one campaign (`--cases`, a cases file).
const MAX_FEA_CASES: usize = 1_000_000;

/// The mesh, solver and run settings of `a` for `design`.
fn settings(a: &FeaRunArgs, design: &Design) -> Result<(MeshSettings, FeaOptions, RunOptions)> {
    let mut mesh = MeshSettings::from_design(design, 3);
    if let Some(size) = a.mesh_size {
        mesh.size = size;
        if design.mesh.axial_size.is_none() && a.axial_size.is_none() {
            mesh.axial_size = 2.0 * size;
        }
    }
    if let Some(axial) = a.axial_size {
        mesh.axial_size = axial;
    }
    // Checked before the campaign folder is made (it is never made for bad options).
    let points = a.points.unwrap_or(DEFAULT_POINTS);
    if !(2..=MAX_POINTS).contains(&points) {
        bail!("--points: {points} points per path; give 2 to {MAX_POINTS}");
    }
    let threads = ccx_threads(a)?;
    check_time_limits(a)?;
    let mut options = FeaOptions {
        points,
        solve_timeout_s: a.timeout,
        stall_timeout_s: a.stall_timeout,
        threads,
        // The design's own increments ([mesh] max_increment, min_increment) where it has them.
        step: softkin_fea::StepOptions::from_design(design),
        ..FeaOptions::default()
    };
    if a.find_limit {
        if a.pressure.is_none() {
            bail!("--find-limit needs the load direction and its upper end: --pressure P0,P1,P2");
        }
        // Bracketing wants small increments: at most 0.05, down to 1e-4.
        options.step.max_increment = options.step.max_increment.min(0.05);
        options.step.min_increment = options.step.min_increment.min(1e-4);
    }
    if let Some(m) = a.max_increment {
        if !(m > 0.0 && m <= 1.0) {
            bail!("--max-increment: {m} is not a fraction of the step's load in (0, 1]");
        }
        options.step.max_increment = m;
        options.step.min_increment = options.step.min_increment.min(m);
    }
    if let Some(m) = a.min_increment {
        if !(m > 0.0 && m <= options.step.max_increment) {
            bail!(
                "--min-increment: {m} is not a fraction of the step's load in (0, {}] (the \
                 largest increment, --max-increment)",
                options.step.max_increment
            );
        }
        options.step.min_increment = m;
    }
    Ok((mesh, options, run_options(a, threads)?))
}

/// The run settings of `a` (how to run, not what), with `threads` per ccx run.
fn run_options(a: &FeaRunArgs, threads: usize) -> Result<RunOptions> {
    Ok(RunOptions {
        jobs: a.jobs,
        threads,
        shard: match &a.shard {
            Some(s) => Shard::parse(s)?,
            None => Shard::ALL,
        },
        retry_failed: a.retry_failed,
        wait_for_locked: a.wait_locked,
    })
}

/// The most threads of one ccx run (`--threads`).
const MAX_THREADS: usize = 1024;
/// Points per output path without `--points`.
const DEFAULT_POINTS: usize = 50;

/// `--jobs` checked, and the threads of each ccx run: `--threads`, or the machine's cores
/// over `--jobs`.
fn ccx_threads(a: &FeaRunArgs) -> Result<usize> {
    if a.jobs == 0 || a.jobs > MAX_JOBS {
        bail!(
            "--jobs: {} cases at a time; give 1 to {MAX_JOBS} (each case runs its own ccx; \
             more than the machine's cores only slows each one)",
            a.jobs
        );
    }
    match a.threads {
        Some(t) if t == 0 || t > MAX_THREADS => {
            bail!("--threads: {t} threads per ccx run; give 1 to {MAX_THREADS}")
        }
        Some(t) => Ok(t),
        None => Ok(threads_per_job(a.jobs)),
    }
}

/// `--timeout` and `--stall-timeout` checked.
fn check_time_limits(a: &FeaRunArgs) -> Result<()> {
    for (flag, v) in [
        ("--timeout", a.timeout),
        ("--stall-timeout", a.stall_timeout),
    ] {
        if let Some(v) = v {
            softkin_fea::check_timeout(flag, v)?;
        }
    }
    Ok(())
}

/// Whether `a` resumes the campaign folder `dir` as it was created: no load given, and the
/// folder holds a campaign. Design, mesh or solver options without a load are refused (they
/// would not be used).
fn resumes_the_folder_as_it_is(a: &FeaRunArgs, dir: &Path) -> Result<bool> {
    let load = a.pressure.is_some() || a.cases.is_some() || a.cases_file.is_some();
    if load {
        return Ok(false);
    }
    if !dir.join("campaign.json").exists() {
        // No load and no campaign to resume: say what to give (the load's own message, and
        // where the folder is expected when it should have been there).
        if dir.exists() && !a.find_limit {
            bail!(
                "{} holds no campaign (no campaign.json) to resume; give the load to create \
                 one: --pressure P0,P1,P2, --cases N [--seed S], or --cases-file CSV",
                dir.display()
            );
        }
        return Ok(false);
    }
    let physics = [
        ("--design", a.design.is_some()),
        ("--gravity", a.gravity.is_some()),
        ("--mesh-size", a.mesh_size.is_some()),
        ("--axial-size", a.axial_size.is_some()),
        ("--points", a.points.is_some()),
        ("--max-increment", a.max_increment.is_some()),
        ("--min-increment", a.min_increment.is_some()),
        ("--find-limit", a.find_limit),
    ];
    if let Some((flag, _)) = physics.iter().find(|(_, given)| *given) {
        bail!(
            "{flag} without a load: give the campaign's whole command (with its load: \
             --pressure, --cases or --cases-file), or --campaign alone to resume {} as it was \
             created",
            dir.display()
        );
    }
    check_time_limits(a)?;
    Ok(true)
}

/// A library option error as the flag that set it: `cpus_per_task: …` → `--cpus-per-task: …`.
fn as_flag(e: softkin_fea::FeaError) -> anyhow::Error {
    match e {
        softkin_fea::FeaError::Invalid { field, message } => {
            let name = field.split('[').next().unwrap_or(&field).replace('_', "-");
            anyhow::anyhow!("--{name}: {message}")
        }
        e => e.into(),
    }
}

/// `softkin fea slurm`: the campaign folder and its Slurm jobs; submitted with `--submit`.
fn slurm(s: &FeaSlurmArgs) -> Result<ExitCode> {
    let a = &s.run;
    let Some(dir) = &a.campaign else {
        bail!("give --campaign DIR: the campaign folder, on a file system every node sees");
    };
    if a.shard.is_some() {
        bail!(
            "--shard: the array's tasks share the campaign's cases by their locks (each takes \
             the next case no task holds); run `fea slurm` without --shard"
        );
    }
    if a.threads.is_some() {
        bail!("--threads: each array task's ccx threads are --cpus-per-task / --jobs");
    }
    // Every option is checked before anything is written.
    let design = load_design(a.design.as_deref())?;
    let cases = load_cases(a, &design)?;
    let (mesh, options, _) = settings(a, &design)?;
    let time = s
        .time
        .as_deref()
        .map(SlurmTime::parse)
        .transpose()
        .map_err(as_flag)?;
    let campaign_dir =
        std::path::absolute(dir).with_context(|| format!("--campaign: {}", dir.display()))?;
    let softkin = match &s.softkin {
        Some(p) => std::path::absolute(p).with_context(|| format!("--softkin: {}", p.display()))?,
        None => std::env::current_exe().context("cannot find the running softkin binary")?,
    };
    if !softkin.is_file() {
        bail!(
            "--softkin: {} is not a file (give the softkin binary the nodes run)",
            softkin.display()
        );
    }
    let mut job = SlurmJob::new(&campaign_dir, &softkin, s.tasks);
    if let Some(d) = &s.dataset {
        job.dataset =
            std::path::absolute(d).with_context(|| format!("--dataset: {}", d.display()))?;
    }
    job.cpus_per_task = s.cpus_per_task;
    job.jobs = a.jobs;
    job.partition = s.partition.clone();
    job.time = time;
    job.sbatch = s.sbatch.clone();
    job.solve_timeout_s = a.timeout;
    job.stall_timeout_s = a.stall_timeout;
    job.retry_failed = a.retry_failed;
    job.check().map_err(as_flag)?;
    if s.tasks > cases.len() {
        bail!(
            "--tasks: {} tasks for {} case(s); give at most {} (each task solves whole cases)",
            s.tasks,
            cases.len(),
            cases.len()
        );
    }
    crate::files::check_dataset_output("--dataset", &job.dataset, &[("campaign folder", dir)])?;
    let campaign = write_campaign(dir, &design, &mesh, &options, &cases, &a.resume_from)?;
    let scripts = job.write()?;
    let unfinished = campaign
        .cases
        .iter()
        .filter(|c| {
            campaign.status(&c.id).map_or(true, |st| match st.state {
                CaseState::Done | CaseState::Limit => false,
                CaseState::Failed => a.retry_failed,
                CaseState::Pending | CaseState::Running => true,
            })
        })
        .count();
    outln!(
        "{}: {} case(s), {unfinished} to solve by {} array task(s) of {} CPU(s); scripts in {}",
        dir.display(),
        campaign.cases.len(),
        s.tasks,
        s.cpus_per_task,
        job.script_dir().display()
    );
    if !s.submit {
        outln!(
            "submit with: {}
(that is: sbatch --parsable {}, then sbatch \
             --dependency=afterany:ARRAY_ID {}); the dataset goes to {}",
            scripts.submit.display(),
            scripts.array.display(),
            scripts.collect.display(),
            job.dataset.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let array = sbatch(&[scripts.array.as_os_str()])?;
    let dependency = format!("--dependency=afterany:{array}");
    let collect =
        sbatch(&[dependency.as_ref(), scripts.collect.as_os_str()]).with_context(|| {
            format!(
                "the array job {array} is submitted, its collect job is not; submit it with \
             `sbatch {dependency} {}`",
                scripts.collect.display()
            )
        })?;
    outln!(
        "submitted array job {array} ({} tasks) and collect job {collect} (after the array \
         ends; the dataset goes to {}); follow them with `squeue -j {array},{collect}`, logs in {}",
        s.tasks,
        job.dataset.display(),
        job.script_dir().display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Run `sbatch --parsable ARGS…` and return the job id it printed.
fn sbatch(args: &[&std::ffi::OsStr]) -> Result<String> {
    let out = std::process::Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .output()
        .map_err(|e| {
            anyhow::anyhow!(
                "--submit: cannot run sbatch ({e}); run this on a Slurm login node, or submit \
                 the scripts there"
            )
        })?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        bail!(
            "sbatch failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    softkin_fea::parse_sbatch_job_id(&stdout)
        .ok_or_else(|| anyhow::anyhow!("sbatch printed no job id: {}", stdout.trim()))
}

fn campaign(a: &FeaRunArgs) -> Result<ExitCode> {
    let Some(dir) = &a.campaign else {
        bail!("give --campaign DIR (the campaign folder), or use `softkin fea collect`");
    };
    let result = if resumes_the_folder_as_it_is(a, dir)? {
        let threads = ccx_threads(a)?;
        let run = run_options(a, threads)?;
        let tools = Tools::locate()?;
        let mut campaign =
            Campaign::open(dir).with_context(|| format!("campaign {}", dir.display()))?;
        // How to run comes from the command; what to solve from the folder.
        if a.timeout.is_some() {
            campaign.options.solve_timeout_s = a.timeout;
        }
        if a.stall_timeout.is_some() {
            campaign.options.stall_timeout_s = a.stall_timeout;
        }
        campaign.options.threads = threads;
        import(&campaign, &a.resume_from)?;
        softkin_fea::stop_on_signals();
        run_written(&campaign, tools, &run)
    } else {
        let design = load_design(a.design.as_deref())?;
        let cases = load_cases(a, &design)?;
        let (mesh, options, run) = settings(a, &design)?;
        softkin_fea::stop_on_signals();
        run_fea(dir, &design, &mesh, &options, &cases, &run, &a.resume_from)
    };
    let summary = match result {
        Ok(s) => s,
        Err(e)
            if matches!(
                e.downcast_ref(),
                Some(softkin_fea::FeaError::Interrupted { .. })
            ) =>
        {
            eprintln!(
                "{}: stopped by a signal; the running case(s) stay `running` and are redone when \
                 the same command is run again",
                dir.display()
            );
            return Ok(ExitCode::from(130));
        }
        Err(e) => return Err(e),
    };
    for l in &summary.locked {
        eprintln!("skipped: {l}");
    }
    if !summary.unreadable.is_empty() {
        eprintln!(
            "not run: {} (their case.json cannot be read, so their load is unknown); run the \
             campaign's own command, with its load options, to rewrite and solve them",
            summary.unreadable.join(", ")
        );
    }
    outln!(
        "{}: {} done, {} at a limit point, {} failed, {} already finished (skipped), {:.0} s; merge with `softkin fea collect --campaign {} --output DATASET`",
        dir.display(),
        summary.done,
        summary.limit,
        summary.failed,
        summary.skipped,
        summary.seconds,
        dir.display()
    );
    // Failed cases of earlier runs are among the skipped: say so, they are not samples.
    if summary.skipped > 0 && !a.retry_failed {
        if let Ok(campaign) = softkin_fea::Campaign::open(dir) {
            let earlier = campaign
                .cases
                .iter()
                .filter(|c| {
                    campaign
                        .status(&c.id)
                        .is_ok_and(|s| s.state == softkin_fea::CaseState::Failed)
                })
                .count()
                .saturating_sub(summary.failed);
            if earlier > 0 {
                eprintln!(
                    "note: {earlier} of the skipped cases failed in an earlier run (their \
                     reasons are in their status.json); `--retry-failed` redoes them"
                );
            }
        }
    }
    if a.find_limit {
        report_limit(dir)?;
    }
    if summary.failed > 0 {
        eprintln!(
            "{} case(s) failed in this run (exit status 3); their reasons are in their \
             status.json; `--retry-failed` redoes them",
            summary.failed
        );
        return Ok(ExitCode::from(3));
    }
    Ok(ExitCode::SUCCESS)
}

/// Print where the single case of a `--find-limit` campaign lost equilibrium.
fn report_limit(dir: &Path) -> Result<()> {
    let campaign = Campaign::open(dir)?;
    let Some(case) = campaign.cases.first() else {
        return Ok(());
    };
    let status = campaign.status(&case.id)?;
    let kpa = |p: &[f64]| {
        p.iter()
            .map(|x| format!("{:.2}", x / 1e3))
            .collect::<Vec<_>>()
            .join(", ")
    };
    match (&status.state, &status.limit) {
        (CaseState::Limit, Some(l)) => outln!(
            "limit point between [{}] kPa and [{}] kPa ({:.4}–{:.4} of the ramp to [{}] kPa)",
            kpa(&l.pressure),
            kpa(&l.upper_pressure),
            l.fraction,
            l.upper_fraction,
            kpa(&case.load.pressure)
        ),
        (CaseState::Done, _) => outln!(
            "no limit point up to [{}] kPa: the ramp converged to the full load",
            kpa(&case.load.pressure)
        ),
        _ => outln!(
            "the ramp stopped without a limit point: {}",
            status
                .reason
                .as_deref()
                .unwrap_or("see the case's status.json")
        ),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{duration_words, time_left};

    #[test]
    fn the_time_left_is_the_pace_so_far() {
        // A quarter of the load in 10 min: three quarters more in 30 min.
        assert_eq!(time_left(600.0, 0.25), Some(1800.0));
        assert_eq!(time_left(600.0, 0.0), None);
        assert_eq!(time_left(600.0, 1.0), None);
        assert_eq!(duration_words(42.4), "42 s");
        assert_eq!(duration_words(1800.0), "30 min");
        assert_eq!(duration_words(11_160.0), "3.1 h");
    }
}
