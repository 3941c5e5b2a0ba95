//! Run gmsh and CalculiX for a design and a load case, and turn the results into
//! `softkin::Sample`s.

use std::collections::HashMap;
use std::path::Path;
use std::time::Duration;

use softkin::{Point3, Sample, Vector3};
use softkin_sim::Design;

use crate::deck::{path_set_name, write_deck, FeaLoad, LoadCase, Ramp, StepOptions};
use crate::error::FeaError;
use crate::geometry::{geometry_script, MeshSettings};
use crate::mesh::{FeMesh, ModelSets};
use crate::results::{
    converged_displacement_increments, parse_dat, parse_sta, DatTable, SolveProgress, StaRow,
};
use crate::tools::{run_logged, tail, RunReport, Stall, Tools, Watch};

/// How the deformed paths are resampled to [`FeaOptions::points`] points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Resample {
    /// Uniform in the *undeformed* arc length: the same material points in every sample, as the
    /// built-in simulator gives them (the default).
    #[default]
    UndeformedArcLength,
    /// Uniform in the arc length of the deformed path polyline.
    DeformedArcLength,
}

/// Settings of an FEA run. [`FeaOptions::check`] validates them.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FeaOptions {
    /// Number of surface paths k ≥ 3 (angles as in `docs/architecture.md`: 180°, 300°, 60° for 3).
    /// Default 3.
    pub paths: usize,
    /// Points per output path, ≥ 2. Default 50.
    pub points: usize,
    /// How the paths are resampled. Default [`Resample::UndeformedArcLength`].
    pub resample: Resample,
    /// The static step settings (load fractions written, increment limits).
    pub step: StepOptions,
    /// Threads of one ccx run (`OMP_NUM_THREADS`), ≥ 1. Default 1.
    pub threads: usize,
    /// Wall-clock limit of one gmsh run `[s]`, in (0, [`MAX_TIMEOUT_S`]]. Default 600.
    pub mesh_timeout_s: f64,
    /// Wall-clock limit of one ccx run `[s]`, in (0, [`MAX_TIMEOUT_S`]]; `None` (the default):
    /// none, a run that goes on converging increments is never stopped for its total time.
    #[serde(default)]
    pub solve_timeout_s: Option<f64>,
    /// A ccx run is stopped when no increment has converged for this long `[s]`, in
    /// (0, [`MAX_TIMEOUT_S`]]; `None` (the default): [`StepOptions::default_stall_s`], grown to
    /// [`STALL_GROWTH`] × the longest interval between two converged increments of the run.
    #[serde(default)]
    pub stall_timeout_s: Option<f64>,
}

/// The largest time limit accepted `[s]`: a year.
pub const MAX_TIMEOUT_S: f64 = 365.0 * 86_400.0;

/// A default stall limit grows to this many times the longest interval between two converged
/// increments seen in the run, so that a machine on which every increment is slow (a busy one,
/// a fine mesh) is not taken for a stalled solve.
pub const STALL_GROWTH: u32 = 10;

impl FeaOptions {
    /// The stall limit of a ccx run `[s]` and whether it grows with the run's slowest increment
    /// (the default does; one given is kept as it is).
    pub fn stall_limit(&self) -> (f64, bool) {
        match self.stall_timeout_s {
            Some(s) => (s, false),
            None => (self.step.default_stall_s(), true),
        }
    }
}

impl Default for FeaOptions {
    fn default() -> Self {
        FeaOptions {
            paths: 3,
            points: 50,
            resample: Resample::default(),
            step: StepOptions::default(),
            threads: 1,
            mesh_timeout_s: 600.0,
            solve_timeout_s: None,
            stall_timeout_s: None,
        }
    }
}

impl FeaOptions {
    /// Check the settings (ranges in the field docs).
    pub fn check(&self) -> Result<(), FeaError> {
        if self.paths < 3 {
            return Err(FeaError::invalid(
                "paths",
                format!("{} given; at least 3", self.paths),
            ));
        }
        if self.points < 2 {
            return Err(FeaError::invalid(
                "points",
                format!("{} given; at least 2", self.points),
            ));
        }
        if self.threads < 1 {
            return Err(FeaError::invalid("threads", "0 given; at least 1"));
        }
        for (name, v) in [
            ("mesh_timeout_s", Some(self.mesh_timeout_s)),
            ("solve_timeout_s", self.solve_timeout_s),
            ("stall_timeout_s", self.stall_timeout_s),
        ] {
            if let Some(v) = v {
                check_timeout(name, v)?;
            }
        }
        self.step.check()
    }
}

/// Check a time limit `[s]`: positive, finite and at most [`MAX_TIMEOUT_S`] (`name` names it).
///
/// ```
/// assert!(softkin_fea::check_timeout("--timeout", 3600.0).is_ok());
/// for bad in [0.0, -1.0, f64::NAN, 1e300] {
///     let e = softkin_fea::check_timeout("--timeout", bad).unwrap_err().to_string();
///     assert!(e.contains("--timeout"), "{e}");
/// }
/// ```
pub fn check_timeout(name: &str, v: f64) -> Result<(), FeaError> {
    if v.is_finite() && v > 0.0 && v <= MAX_TIMEOUT_S {
        return Ok(());
    }
    Err(FeaError::invalid(
        name,
        format!(
            "{} s is not a time limit; give a number of seconds in (0, {MAX_TIMEOUT_S:.0}] (a \
             year at most)",
            crate::error::short_number(v)
        ),
    ))
}

/// A meshed design: the mesh, its sets and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshedModel {
    /// The design.
    pub design: Design,
    /// The mesh settings used.
    pub settings: MeshSettings,
    /// The mesh (SI units).
    pub mesh: FeMesh,
    /// Base, chamber-wall and path sets.
    pub sets: ModelSets,
    /// gmsh's version.
    pub gmsh_version: String,
}

/// File names inside a mesh folder.
pub const GEO_FILE: &str = "mesh.geo";
/// The mesh gmsh writes.
pub const MESH_FILE: &str = "mesh.inp";

/// Write `dir/mesh.geo`, run gmsh in `dir` (one thread, killed after `timeout_s`) and read
/// `dir/mesh.inp`.
pub fn mesh_design(
    design: &Design,
    settings: &MeshSettings,
    dir: &Path,
    tools: &Tools,
    timeout_s: f64,
) -> Result<MeshedModel, FeaError> {
    let geo = geometry_script(design, settings)?;
    std::fs::create_dir_all(dir).map_err(|e| FeaError::io(dir, e))?;
    let geo_path = dir.join(GEO_FILE);
    std::fs::write(&geo_path, geo).map_err(|e| FeaError::io(&geo_path, e))?;
    let order = settings.order.to_string();
    let report = run_logged(
        "gmsh",
        &tools.gmsh,
        &[
            "-3", "-order", &order, "-nt", "1", GEO_FILE, "-format", "inp", "-o", MESH_FILE,
        ],
        dir,
        "gmsh.log",
        &[],
        &Watch::total(Duration::from_secs_f64(timeout_s)),
    )?;
    let log = std::fs::read_to_string(dir.join("gmsh.log")).unwrap_or_default();
    if report.status != 0 || log.contains("Error") {
        let errors: Vec<&str> = log.lines().filter(|l| l.contains("Error")).collect();
        return Err(FeaError::Mesher {
            dir: dir.to_path_buf(),
            status: report.status,
            message: if errors.is_empty() {
                tail(&log, 5)
            } else {
                errors.join("\n")
            },
        });
    }
    let mut model = load_mesh(design, settings, dir)?;
    model.gmsh_version = tools.gmsh_version.clone();
    Ok(model)
}

/// Read an existing `dir/mesh.inp` of a design (made by [`mesh_design`]) and build its sets.
pub fn load_mesh(
    design: &Design,
    settings: &MeshSettings,
    dir: &Path,
) -> Result<MeshedModel, FeaError> {
    let path = dir.join(MESH_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| FeaError::io(&path, e))?;
    let mesh = FeMesh::from_inp_str(&text, &path.display().to_string())?;
    let sets = ModelSets::build(design, &mesh, settings.paths)?;
    Ok(MeshedModel {
        design: design.clone(),
        settings: settings.clone(),
        mesh,
        sets,
        gmsh_version: String::new(),
    })
}

/// Where a sample or a case came from.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Provenance {
    /// Largest element size `[m]`.
    pub mesh_size: f64,
    /// Element order (1 or 2).
    pub element_order: u8,
    /// Element type (`C3D10`).
    pub element_type: String,
    /// Number of elements.
    pub elements: usize,
    /// Number of nodes.
    pub nodes: usize,
    /// Converged increments (all steps).
    pub increments: usize,
    /// Newton iterations (all attempts, converged or not).
    pub iterations: usize,
    /// Increment attempts that were cut back.
    pub cutbacks: usize,
    /// Wall time of the ccx run `[s]`.
    pub solve_seconds: f64,
    /// Threads of the ccx run.
    pub threads: usize,
    /// CalculiX version.
    pub ccx_version: String,
    /// gmsh version.
    pub gmsh_version: String,
}

/// One converged output point of a case's ramp.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadPoint {
    /// The fraction of the ramp, in (0, 1].
    pub fraction: f64,
    /// The sample at that load (id `case` at 1, `case@0.25` below; pressure and gravity the
    /// load at that point).
    pub sample: Sample,
}

/// A limit point of a load ramp: the load beyond which the design has no nearby equilibrium
/// (ballooning, snap-through), bracketed by the last converged increment and the smallest
/// increment beyond it that CalculiX tried.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LimitPoint {
    /// The last converged fraction of the ramp (the bracket's lower end), in [0, 1).
    pub fraction: f64,
    /// The upper end of the bracket: the last converged fraction plus the last attempted
    /// increment, ≤ 1.
    pub upper_fraction: f64,
    /// The chamber pressures at the lower end `[Pa]` (for a gravity ramp: the case's pressures).
    pub pressure: Vec<f64>,
    /// The chamber pressures at the upper end `[Pa]`.
    pub upper_pressure: Vec<f64>,
}

/// The result of one load case.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseOutcome {
    /// The converged output points (all of them when the case converged to the full load).
    pub points: Vec<LoadPoint>,
    /// `None` when the full load was reached; else why not (`limit point near p = …` for a
    /// limit point, `failed: …` otherwise).
    pub failure: Option<String>,
    /// The limit point, when the ramp stopped at one (then `failure` says so too); `None` when
    /// the full load was reached or the solve failed for another reason.
    pub limit: Option<LimitPoint>,
    /// The fraction of the ramp reached (1 when converged).
    pub converged_fraction: f64,
    /// Mesh and solver facts.
    pub provenance: Provenance,
}

/// Sample id of output point `fraction` of case `id`: `id` itself at 1, else `id@0.25`.
pub fn sample_id(id: &str, fraction: f64) -> String {
    if (fraction - 1.0).abs() < 1e-9 {
        id.to_owned()
    } else {
        format!("{id}@{fraction:.2}")
    }
}

/// Resample a polyline (`deformed`, with its `undeformed` counterpart) to `n` points, uniform in
/// arc length of the undeformed or the deformed polyline.
pub fn resample_path(
    undeformed: &[Point3],
    deformed: &[Point3],
    n: usize,
    how: Resample,
) -> Vec<Point3> {
    let basis = match how {
        Resample::UndeformedArcLength => undeformed,
        Resample::DeformedArcLength => deformed,
    };
    let m = basis.len().min(deformed.len());
    if m == 0 {
        return Vec::new();
    }
    let mut s = Vec::with_capacity(m);
    s.push(0.0);
    for i in 1..m {
        let ds = (basis[i] - basis[i - 1]).norm();
        s.push(s[i - 1] + ds);
    }
    let total = s[m - 1];
    let mut out = Vec::with_capacity(n);
    let mut seg = 0;
    for j in 0..n {
        let target = if n > 1 {
            total * j as f64 / (n - 1) as f64
        } else {
            0.0
        };
        while seg + 2 < m && s[seg + 1] < target {
            seg += 1;
        }
        if m == 1 {
            out.push(deformed[0]);
            continue;
        }
        let (a, b) = (s[seg], s[seg + 1]);
        let t = if b > a {
            ((target - a) / (b - a)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(deformed[seg] + (deformed[seg + 1] - deformed[seg]) * t);
    }
    out
}

/// File name of the deck in a case folder (`job.inp`; results `job.dat`, `job.frd`, `job.sta`).
pub const JOB: &str = "job";

/// Solve one load case of a meshed design in `dir` (created if needed): write `job.inp`, run
/// ccx (killed after `opts.solve_timeout_s`), read `job.dat` and `job.sta`.
///
/// A ramp that stops short of the full load gives `Ok` with [`CaseOutcome::failure`] set
/// (`limit point near p = …`, or `failed: …` for stalled iterations) and the converged output
/// points below it. So does a ccx run killed at the wall-clock limit: its reason says how far
/// it got and that a larger `--timeout` with `--retry-failed` redoes it, and the output points
/// it had written stay samples (a table cut short by the kill is dropped). Errors of the tools
/// themselves (bad input, a crash) give `Err`.
pub fn solve_case(
    model: &MeshedModel,
    id: &str,
    case: &LoadCase,
    dir: &Path,
    tools: &Tools,
    opts: &FeaOptions,
) -> Result<CaseOutcome, FeaError> {
    opts.check()?;
    let deck = write_deck(&model.design, &model.mesh, &model.sets, case, &opts.step)?;
    let run = CcxRun::run(&deck, dir, tools, opts)?;
    let two_steps = case.steps() == 2;
    let out_step = if two_steps { 2 } else { 1 };
    let reached = run.reached(out_step);
    let dat_path = dir.join(format!("{JOB}.dat"));
    if let Some(stop) = run.stopped {
        let tables = match std::fs::read_to_string(&dat_path) {
            Ok(text) => parse_dat_cut_short(&text, &dat_path.display().to_string()),
            Err(_) => Vec::new(),
        };
        let points = load_points(model, id, case, &tables, reached, two_steps, opts, true)?;
        let gravity_step = (two_steps && reached == 0.0).then(|| run.reached(1));
        return Ok(CaseOutcome {
            points,
            failure: Some(stop_at_limit_reason(case, reached, gravity_step, stop)),
            limit: None,
            converged_fraction: reached,
            provenance: run.provenance(model, tools, opts.threads),
        });
    }
    let converged = run.converged(reached);
    run.check_ran(dir, converged)?;
    let tables = match std::fs::read_to_string(&dat_path) {
        Ok(text) => parse_dat(&text, &dat_path.display().to_string())?,
        Err(e) if converged => return Err(FeaError::io(&dat_path, e)),
        Err(_) => Vec::new(),
    };
    let points = load_points(model, id, case, &tables, reached, two_steps, opts, false)?;
    let (failure, limit) = if converged {
        if points
            .last()
            .is_none_or(|p| (p.fraction - 1.0).abs() > 1e-9)
        {
            return Err(FeaError::parse(
                dat_path.display().to_string(),
                0,
                "ccx converged but the .dat holds no full-load displacement table for the paths",
            ));
        }
        (None, None)
    } else {
        let (reason, limit) = stop_reason(case, &run, reached, two_steps, out_step, opts);
        (Some(reason), limit)
    };
    Ok(CaseOutcome {
        points,
        failure,
        limit,
        converged_fraction: if converged { 1.0 } else { reached },
        provenance: run.provenance(model, tools, opts.threads),
    })
}

/// One ccx run of a case: its exit, its log and its `.sta` increments.
struct CcxRun {
    report: RunReport,
    log: String,
    rows: Vec<StaRow>,
    /// The limit at which ccx was stopped, if it was.
    stopped: Option<Stopped>,
}

/// A limit that stopped a ccx run.
#[derive(Debug, Clone, Copy)]
enum Stopped {
    /// The total wall-clock limit `[s]` (`--timeout`).
    Total(f64),
    /// The stall limit `[s]`: no increment converged for that long.
    Stall(f64),
}

impl CcxRun {
    /// Write `deck` to `dir/job.inp` (removing old results), run ccx on it with `opts.threads`
    /// threads (stopped at the time limits of `opts`) and read its log and `.sta`.
    fn run(deck: &str, dir: &Path, tools: &Tools, opts: &FeaOptions) -> Result<CcxRun, FeaError> {
        std::fs::create_dir_all(dir).map_err(|e| FeaError::io(dir, e))?;
        for ext in ["dat", "sta", "frd", "cvg"] {
            let _ = std::fs::remove_file(dir.join(format!("{JOB}.{ext}")));
        }
        let inp = dir.join(format!("{JOB}.inp"));
        std::fs::write(&inp, deck).map_err(|e| FeaError::io(&inp, e))?;
        let threads = opts.threads.to_string();
        let sta_path = dir.join(format!("{JOB}.sta"));
        // Progress: the converged increments ccx has written to its `.sta` so far.
        let progress = || {
            std::fs::read_to_string(&sta_path)
                .ok()
                .and_then(|t| SolveProgress::from_sta(&t))
                .map_or(0, |p| p.increments)
        };
        let (stall_s, adaptive) = opts.stall_limit();
        let watch = Watch {
            total: opts.solve_timeout_s.map(Duration::from_secs_f64),
            stall: Some(Stall {
                limit: Duration::from_secs_f64(stall_s),
                adaptive: adaptive.then_some(STALL_GROWTH),
                progress: &progress,
            }),
        };
        let ran = run_logged(
            "ccx",
            &tools.ccx,
            &["-i", JOB],
            dir,
            "ccx.log",
            &[
                ("OMP_NUM_THREADS", threads.clone()),
                ("CCX_NPROC_EQUATION_SOLVER", threads.clone()),
                ("CCX_NPROC_STIFFNESS", threads.clone()),
                ("CCX_NPROC_RESULTS", threads),
            ],
            &watch,
        );
        // A run killed at its limit has still written the increments it converged.
        let (report, stopped) = match ran {
            Ok(report) => (report, None),
            // `run_logged` kills it with SIGKILL: status −9 by `RunReport`'s convention.
            Err(FeaError::Timeout { limit_s, .. }) => (
                RunReport {
                    status: -9,
                    seconds: limit_s,
                },
                Some(Stopped::Total(limit_s)),
            ),
            Err(FeaError::Stalled {
                limit_s, seconds, ..
            }) => (
                RunReport {
                    status: -9,
                    seconds,
                },
                Some(Stopped::Stall(limit_s)),
            ),
            Err(e) => return Err(e),
        };
        let log = std::fs::read_to_string(dir.join("ccx.log")).unwrap_or_default();
        let rows = match std::fs::read_to_string(&sta_path) {
            Ok(text) => parse_sta(&text, &sta_path.display().to_string())?,
            Err(_) => Vec::new(),
        };
        Ok(CcxRun {
            report,
            log,
            rows,
            stopped,
        })
    }

    /// The log's `*ERROR` lines.
    fn error_lines(&self) -> Vec<&str> {
        self.log.lines().filter(|l| l.contains("*ERROR")).collect()
    }

    /// The fraction of step `out_step` (the ramp) reached by converged increments.
    fn reached(&self, out_step: u32) -> f64 {
        self.rows
            .iter()
            .filter(|r| r.converged && r.step == out_step)
            .map(|r| r.step_time)
            .fold(0.0, f64::max)
    }

    /// Whether the ramp reached the full load (`reached` of it) and ccx finished cleanly.
    fn converged(&self, reached: f64) -> bool {
        self.log.contains("Job finished") && self.error_lines().is_empty() && reached >= 1.0 - 1e-6
    }

    /// Errors when ccx did not solve the case at all (bad input or setup, a crash), as opposed
    /// to a ramp that stopped short.
    fn check_ran(&self, dir: &Path, converged: bool) -> Result<(), FeaError> {
        let error_lines = self.error_lines();
        if !converged
            && self.rows.iter().all(|r| !r.converged)
            && !error_lines.is_empty()
            && !has_divergence(&self.log)
        {
            // Nothing converged and ccx complains: an input or setup error, not mechanics.
            return Err(FeaError::Solver {
                dir: dir.to_path_buf(),
                status: self.report.status,
                message: error_lines.join("\n"),
            });
        }
        if !converged && self.rows.is_empty() && error_lines.is_empty() {
            return Err(FeaError::Solver {
                dir: dir.to_path_buf(),
                status: self.report.status,
                message: tail(&self.log, 8),
            });
        }
        Ok(())
    }

    /// The mesh and solver facts of the run.
    fn provenance(&self, model: &MeshedModel, tools: &Tools, threads: usize) -> Provenance {
        let rows = &self.rows;
        let mut provenance = Provenance {
            mesh_size: model.settings.size,
            element_order: model.settings.order,
            element_type: model.mesh.element_type.name().to_owned(),
            elements: model.mesh.element_count(),
            nodes: model.mesh.node_count(),
            increments: rows.iter().filter(|r| r.converged).count(),
            iterations: rows.iter().map(|r| r.iterations as usize).sum(),
            cutbacks: rows.iter().filter(|r| !r.converged).count(),
            solve_seconds: self.report.seconds,
            threads,
            ccx_version: tools.ccx_version.clone(),
            gmsh_version: model.gmsh_version.clone(),
        };
        if provenance.gmsh_version.is_empty() {
            provenance.gmsh_version = tools.gmsh_version.clone();
        }
        provenance
    }
}

/// The samples at the output fractions up to `reached` that the `.dat` tables hold. With
/// `cut_short` (ccx was killed, so its last table may be incomplete) a fraction whose tables
/// lack nodes ends the list instead of failing it.
#[allow(clippy::too_many_arguments)]
fn load_points(
    model: &MeshedModel,
    id: &str,
    case: &LoadCase,
    tables: &[DatTable],
    reached: f64,
    two_steps: bool,
    opts: &FeaOptions,
    cut_short: bool,
) -> Result<Vec<LoadPoint>, FeaError> {
    let mut points = Vec::new();
    for &fraction in &opts.step.fractions() {
        if fraction > reached + 1e-6 {
            break;
        }
        let paths = match deformed_paths(model, tables, fraction, two_steps, opts) {
            None => continue,
            Some(Err(_)) if cut_short => break,
            Some(paths) => paths,
        };
        let load = case.at_fraction(fraction);
        let mut sample = Sample::from_paths(sample_id(id, fraction), paths?);
        sample.pressure = load.pressure.clone();
        sample.gravity = Vector3::from(load.gravity);
        points.push(LoadPoint { fraction, sample });
    }
    Ok(points)
}

/// The displacement tables of a `.dat` that a killed ccx may have left mid-line or mid-table:
/// a last line without its newline is dropped, and if the rest still does not parse, the last
/// table is dropped with it (an incomplete table is caught later, by its missing nodes).
fn parse_dat_cut_short(text: &str, file: &str) -> Vec<DatTable> {
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    if let Ok(tables) = parse_dat(complete, file) {
        return tables;
    }
    let head = complete
        .rfind(" displacements (vx,vy,vz) for set ")
        .map_or("", |i| &complete[..i]);
    parse_dat(head, file).unwrap_or_default()
}

/// The failure reason of a ccx run stopped at a time limit (`stop`) after reaching `reached` of
/// the ramp (`gravity_step`: how far the gravity step of a pressure-with-gravity case got, when
/// the ramp had not started).
fn stop_at_limit_reason(
    case: &LoadCase,
    reached: f64,
    gravity_step: Option<f64>,
    stop: Stopped,
) -> String {
    let load = match (case.ramp(), gravity_step) {
        (Ramp::Pressure, None) => {
            let pmax = case.pressure.iter().fold(0.0_f64, |a, &b| a.max(b.abs())) * reached;
            format!("{reached:.3} of the load (p = {:.2} kPa)", pmax / 1e3)
        }
        (Ramp::Pressure, Some(g)) => {
            format!("{g:.3} of gravity, before the pressure ramp began")
        }
        (Ramp::Gravity, _) => format!("{reached:.3} of gravity"),
    };
    match stop {
        Stopped::Total(limit_s) => format!(
            "failed: ccx ran past its wall-clock limit of {limit_s} s (--timeout) and was killed \
             at {load}; the output points below were kept; rerun with a larger --timeout and \
             --retry-failed"
        ),
        Stopped::Stall(limit_s) => format!(
            "failed: ccx converged no increment for {limit_s:.0} s (the stall limit, \
             --stall-timeout) and was killed at {load}; the output points below were kept; \
             rerun with a larger --stall-timeout and --retry-failed"
        ),
    }
}

/// Why a ramp that reached `reached` < 1 stopped, and its limit point when it is one (the
/// bracket from `reached` to `reached` plus the last increment attempted).
fn stop_reason(
    case: &LoadCase,
    run: &CcxRun,
    reached: f64,
    two_steps: bool,
    out_step: u32,
    opts: &FeaOptions,
) -> (String, Option<LimitPoint>) {
    let rows = &run.rows;
    let growth = compliance_growth(rows, &converged_displacement_increments(&run.log), out_step);
    let (reason, is_limit) =
        limit_point_reason(case, reached, two_steps, rows, &run.error_lines(), growth);
    if !is_limit {
        return (reason, None);
    }
    let upper =
        (reached + last_attempt(rows, out_step).unwrap_or(opts.step.min_increment)).min(1.0);
    let limit = LimitPoint {
        fraction: reached,
        upper_fraction: upper,
        pressure: case.at_fraction(reached).pressure,
        upper_pressure: case.at_fraction(upper).pressure,
    };
    (reason, Some(limit))
}

fn has_divergence(log: &str) -> bool {
    log.contains("divergence")
        || log.contains("too many cutbacks")
        || log.contains("increment size smaller")
}

/// Growth of the tangent compliance (largest displacement increment per load increment) from
/// the first to the last converged increment of the output step; `None` when the log and the
/// `.sta` do not pair up or the step has fewer than two converged increments.
fn compliance_growth(rows: &[StaRow], disp: &[f64], out_step: u32) -> Option<f64> {
    let converged: Vec<&StaRow> = rows.iter().filter(|r| r.converged).collect();
    if converged.len() != disp.len() {
        return None;
    }
    let c: Vec<f64> = converged
        .iter()
        .zip(disp)
        .filter(|(r, _)| r.step == out_step && r.increment_size > 0.0)
        .map(|(r, d)| d / r.increment_size)
        .collect();
    match (c.first(), c.last()) {
        (Some(&a), Some(&b)) if c.len() >= 2 && a > 0.0 => Some(b / a),
        _ => None,
    }
}

/// Compliance growth over the ramp above which a stop counts as a limit point (the structure
/// softening towards zero stiffness) rather than stalled Newton iterations.
pub const LIMIT_POINT_COMPLIANCE_GROWTH: f64 = 5.0;

/// The size of the last increment attempted in the output step after its last converged one
/// (the step CalculiX could not take), if any.
fn last_attempt(rows: &[StaRow], out_step: u32) -> Option<f64> {
    let last_ok = rows.iter().rposition(|r| r.converged && r.step == out_step);
    rows.iter()
        .enumerate()
        .filter(|&(i, r)| !r.converged && r.step == out_step && last_ok.is_none_or(|k| i > k))
        .map(|(_, r)| r.increment_size)
        .filter(|&d| d > 0.0)
        .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.min(d))))
}

/// Why a ramp stopped short, and whether the stop is a limit point of the design (`true`) or a
/// failure (stalled iterations, no equilibrium under gravity alone).
fn limit_point_reason(
    case: &LoadCase,
    reached: f64,
    two_steps: bool,
    rows: &[StaRow],
    errors: &[&str],
    growth: Option<f64>,
) -> (String, bool) {
    let why = errors
        .first()
        .map(|e| {
            e.trim()
                .trim_start_matches("*ERROR")
                .trim_start_matches(':')
                .trim()
                .to_owned()
        })
        .filter(|e| !e.is_empty())
        .unwrap_or_else(|| "ccx stopped".into());
    if two_steps
        && !rows.iter().any(|r| r.step == 2 && r.converged)
        && rows.iter().all(|r| r.step == 1)
    {
        let g = rows
            .iter()
            .filter(|r| r.converged)
            .map(|r| r.step_time)
            .fold(0.0, f64::max);
        return (
            format!("failed: no equilibrium under gravity alone beyond {g:.3} of it ({why})"),
            false,
        );
    }
    match case.ramp() {
        Ramp::Pressure => {
            let p: Vec<String> = case
                .pressure
                .iter()
                .map(|p| format!("{:.2}", p * reached / 1e3))
                .collect();
            let pmax = case.pressure.iter().fold(0.0_f64, |a, &b| a.max(b.abs())) * reached;
            match growth {
                Some(g) if g < LIMIT_POINT_COMPLIANCE_GROWTH => (
                    format!(
                        "failed: no convergence beyond p = {:.2} kPa ({reached:.3} of the load: \
                         [{}] kPa; {why}); not a limit point: the compliance grew only {g:.1}x \
                         over the ramp, the Newton iterations stalled (a bifurcation of the \
                         model, or a mesh failing locally: rerun on a finer mesh to tell them \
                         apart — a stop at the same load is the model's)",
                        pmax / 1e3,
                        p.join(", ")
                    ),
                    false,
                ),
                _ => (
                    format!(
                        "limit point near p = {:.2} kPa ({reached:.3} of the load: [{}] kPa; \
                         {why}{})",
                        pmax / 1e3,
                        p.join(", "),
                        growth.map_or(String::new(), |g| format!("; compliance grew {g:.1}x"))
                    ),
                    true,
                ),
            }
        }
        Ramp::Gravity => (
            format!(
                "limit point near {reached:.3} of gravity [{}, {}, {}] m/s² ({why})",
                case.gravity[0], case.gravity[1], case.gravity[2]
            ),
            true,
        ),
    }
}

/// The deformed paths at `fraction` of the ramp from the `.dat` tables; `None` when the tables
/// hold no output at that fraction.
fn deformed_paths(
    model: &MeshedModel,
    tables: &[DatTable],
    fraction: f64,
    two_steps: bool,
    opts: &FeaOptions,
) -> Option<Result<Vec<Vec<Point3>>, FeaError>> {
    let matches = |t: f64| {
        // The time printed is the step time or (in step 2) the total time: accept both.
        (t - fraction).abs() < 1e-5 || (two_steps && (t - 1.0 - fraction).abs() < 1e-5)
    };
    let mut out = Vec::with_capacity(model.sets.paths.len());
    for (k, nodes) in model.sets.paths.iter().enumerate() {
        let name = path_set_name(k);
        // The last table of that set at that time (a repeated time point prints once more at the
        // end of the step).
        let table = tables
            .iter()
            .rev()
            .find(|t| t.set.eq_ignore_ascii_case(&name) && matches(t.time))?;
        let u: HashMap<u32, [f64; 3]> = table.values.iter().copied().collect();
        let mut undeformed = Vec::with_capacity(nodes.len());
        let mut deformed = Vec::with_capacity(nodes.len());
        for &n in nodes {
            let id = model.mesh.node_ids[n];
            let Some(d) = u.get(&id) else {
                return Some(Err(FeaError::parse(
                    "job.dat",
                    0,
                    format!(
                        "node {id} of {name} is missing from the table at time {}",
                        table.time
                    ),
                )));
            };
            let x = model.mesh.coordinates[n];
            let p = Point3::new(x[0], x[1], x[2]);
            undeformed.push(p);
            deformed.push(p + Vector3::new(d[0], d[1], d[2]));
        }
        out.push(resample_path(
            &undeformed,
            &deformed,
            opts.points,
            opts.resample,
        ));
    }
    Some(Ok(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: u32, converged: bool, size: f64) -> StaRow {
        StaRow {
            step,
            increment: 1,
            converged,
            iterations: 3,
            total_time: 0.0,
            step_time: 0.0,
            increment_size: size,
        }
    }

    #[test]
    fn stalled_iterations_are_not_called_a_limit_point() {
        let case = LoadCase::pressures(vec![20e3, 0.0, 0.0]);
        let rows = [row(1, true, 0.1), row(1, true, 0.1), row(1, false, 0.1)];
        // Compliance doubles: stalled Newton iterations.
        let g = compliance_growth(&rows, &[1e-4, 2e-4], 1);
        assert_eq!(g, Some(2.0));
        let r = limit_point_reason(
            &case,
            0.5,
            false,
            &rows,
            &["*ERROR: increment size smaller than minimum"],
            g,
        );
        assert!(
            r.0.starts_with("failed: no convergence beyond p = 10.00 kPa"),
            "{}",
            r.0
        );
        assert!(r.0.contains("not a limit point"), "{}", r.0);
        assert!(!r.1, "a failure, not a limit point");
        // Compliance ×20: the structure softens toward a limit point.
        let g = compliance_growth(&rows, &[1e-4, 2e-3], 1);
        let r = limit_point_reason(&case, 0.5, false, &rows, &[], g);
        assert!(r.0.starts_with("limit point near p = 10.00 kPa"), "{}", r.0);
        assert!(r.1, "a limit point");
        // Unpaired data: a limit point is assumed (the safe reading: no result either way).
        assert_eq!(compliance_growth(&rows, &[1e-4], 1), None);
        // Only the output step counts.
        let two = [row(1, true, 1.0), row(2, true, 0.1), row(2, true, 0.1)];
        let g = compliance_growth(&two, &[5.0, 1e-4, 3e-4], 2).unwrap();
        assert!((g - 3.0).abs() < 1e-12, "{g}");
    }

    #[test]
    fn the_bracket_ends_at_the_smallest_failed_attempt_after_the_last_converged_one() {
        let rows = [
            row(1, true, 0.1),
            row(1, false, 0.1),
            row(1, true, 0.05),
            row(1, false, 0.05),
            row(1, false, 0.0125),
            row(1, false, 0.003),
        ];
        assert_eq!(last_attempt(&rows, 1), Some(0.003));
        // Failed attempts before the last converged increment do not count.
        assert_eq!(last_attempt(&rows[..3], 1), None);
        // Only the output step counts.
        assert_eq!(last_attempt(&rows, 2), None);
    }

    #[test]
    fn log_pairs_displacements_with_convergence() {
        let log = " largest increment of disp= 1.0e-04\n no convergence\n \
                   largest increment of disp= 2.0e-04\n convergence\n \
                   largest increment of disp= 3.0e-04\n convergence; the increment size is \
                   increased to 1.5e-01\n";
        assert_eq!(converged_displacement_increments(log), vec![2e-4, 3e-4]);
    }
}
