//! `softkin simulate`: the built-in simulator, one case or a sweep.

use crate::args::SimulateArgs;
use crate::output::outln;
use anyhow::{bail, Context, Result};
use softkin::{Dataset, FailedCase, Sample};
use softkin_sim::{
    default_design, Design, LoadCase, Robot, RobotSimulator, Simulator, SolveOptions,
};
use std::path::Path;
use std::process::ExitCode;

/// Default upper end of a sweep's pressure range `[Pa]` for a design without a recorded
/// working range (250 mbar).
const SWEEP_MAX_PRESSURE: f64 = 25_000.0;

/// The upper end of each chamber's range in a sweep (`simulate` and `fea` alike): the given
/// `--pressure`, or the design's working range (`[range] max_pressure`), or 250 mbar. Warns on
/// stderr, before any work starts, when the sweep reaches beyond the recorded working range.
pub fn sweep_max_pressure(given: &Option<Vec<f64>>, design: &Design) -> Vec<f64> {
    let chambers = design.chambers.len();
    let default = design.range.map_or(SWEEP_MAX_PRESSURE, |r| r.max_pressure);
    let max = given.clone().unwrap_or_else(|| vec![default; chambers]);
    if let Some(r) = design.range {
        if let Some((i, &p)) = max
            .iter()
            .enumerate()
            .find(|(_, &p)| p > r.max_pressure * (1.0 + 1e-12))
        {
            eprintln!(
                "warning: the sweep reaches {:.1} mbar in chamber {i}, beyond the design's working \
                 range ([range] max_pressure = {:.1} mbar){}: cases above it may stop at a limit \
                 point",
                p / 100.0,
                r.max_pressure / 100.0,
                r.limit_pressure.map_or(String::new(), |l| format!(
                    "; one chamber alone balloons near {:.1} mbar",
                    l / 100.0
                ))
            );
        }
    }
    max
}

/// The most load cases one `simulate` call runs (10 million; a sweep's dataset then holds ~60 GB).
const MAX_CASES: usize = 10_000_000;

/// Peak memory of a sweep per output point (a path's or the backbone's), measured: 23 000 cases
/// of 3 paths + backbone × 50 points peak at 641 MB (samples, solutions and the JSON text).
const BYTES_PER_POINT: f64 = 140.0;

/// Refuse a sweep whose samples would not fit in the memory available now (Linux
/// `MemAvailable`; unchecked where that cannot be read), before anything is solved.
fn check_memory(cases: usize, options: &softkin_sim::SolveOptions) -> Result<()> {
    let need = cases as f64 * ((options.paths + 1) * options.points) as f64 * BYTES_PER_POINT;
    if let Some(available) = softkin::files::memory_available() {
        if need > available {
            bail!(
                "{cases} cases of {} paths × {} points would need about {:.1} GB of memory and \
                 {:.1} GB are available; run fewer cases per call (e.g. several seeds into \
                 separate files) or fewer --points",
                options.paths,
                options.points,
                need / 1e9,
                available / 1e9
            );
        }
    }
    Ok(())
}

/// A pressure with an optional unit suffix (Pa, kPa, mbar, bar) → Pa.
pub fn parse_pressure(text: &str) -> Result<f64> {
    let t = text.trim();
    // `MPa` only as written, so that `mpa` (milli-pascal?) is never taken for mega; the others
    // in any case. Longest suffix first (`mbar` before `bar`, `kpa` before `pa`).
    let lower = t.to_ascii_lowercase();
    let found = if let Some(n) = t.strip_suffix("MPa") {
        Some((n, 1e6))
    } else if lower.ends_with("mpa") {
        bail!(
            "--pressure: {text:?}: write megapascal as `MPa` (the unit is case-sensitive only \
             there); the other units are Pa, kPa, mbar, bar and psi in any case"
        );
    } else {
        [
            ("kpa", 1e3),
            ("mbar", 100.0),
            ("bar", 1e5),
            ("psi", 6_894.757_293_168_361),
            ("pa", 1.0),
        ]
        .iter()
        .find_map(|(suffix, scale)| lower.strip_suffix(suffix).map(|n| (&t[..n.len()], *scale)))
    };
    let (number, scale) = found.unwrap_or((t, 1.0));
    match number.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v * scale),
        _ => bail!(
            "--pressure: {text:?} is not a pressure; give a number in Pa or with a unit: 23000, \
             23kPa, 230mbar, 0.23bar, 3.3psi, 0.023MPa"
        ),
    }
}

/// A length with an optional unit suffix (m, cm, mm; any case) → m: for clap's value parser.
pub fn parse_length(text: &str) -> std::result::Result<f64, String> {
    let t = text.trim();
    let lower = t.to_ascii_lowercase();
    let (number, scale) = [("mm", 1e-3), ("cm", 1e-2), ("m", 1.0)]
        .iter()
        .find_map(|(suffix, scale)| lower.strip_suffix(suffix).map(|n| (&t[..n.len()], *scale)))
        .unwrap_or((t, 1.0));
    match number.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v * scale),
        _ => Err(format!(
            "{text:?} is not a length; give metres or a unit: 0.008, 8mm, 0.8cm"
        )),
    }
}

/// The `--pressure` list in Pa, when given.
fn parse_pressures(list: &Option<Vec<String>>) -> Result<Option<Vec<f64>>> {
    list.as_ref()
        .map(|l| l.iter().map(|p| parse_pressure(p)).collect())
        .transpose()
}

/// `--pressure` values (with units) for `design`: one per chamber.
pub fn design_pressures(
    list: &Option<Vec<String>>,
    design: &Design,
    allow_beyond_range: bool,
) -> Result<Option<Vec<f64>>> {
    let Some(p) = parse_pressures(list)? else {
        return Ok(None);
    };
    let chambers = design.chambers.len();
    if p.len() != chambers {
        bail!(
            "--pressure gives {} value(s) but the design {:?} has {chambers} chamber(s)",
            p.len(),
            design.name
        );
    }
    check_pressures(&p, design, 0, allow_beyond_range)?;
    Ok(Some(p))
}

/// `--pressure` values (with units) for a robot: every chamber of every segment, segment by
/// segment, each checked against its own segment's design.
pub fn robot_pressures(
    list: &Option<Vec<String>>,
    robot: &Robot,
    allow_beyond_range: bool,
) -> Result<Option<Vec<f64>>> {
    let Some(p) = parse_pressures(list)? else {
        return Ok(None);
    };
    let chambers = robot.chamber_count();
    if p.len() != chambers {
        bail!(
            "--pressure gives {} value(s) but the robot {:?} has {chambers} chamber(s) ({}), \
             listed segment by segment",
            p.len(),
            robot.name,
            robot
                .segments
                .iter()
                .map(|s| s.design.chambers.len().to_string())
                .collect::<Vec<_>>()
                .join(" + ")
        );
    }
    for (seg, first) in robot.segments.iter().zip(robot.chamber_offsets()) {
        let n = seg.design.chambers.len();
        check_pressures(&p[first..first + n], &seg.design, first, allow_beyond_range)?;
    }
    Ok(Some(p))
}

/// Every pressure of `p` (chambers `first`, `first + 1`, … of `design`) at or above vacuum and,
/// unless allowed, within the design's plausible bound ([`softkin_sim::plausible::pressure`]).
fn check_pressures(
    p: &[f64],
    design: &Design,
    first: usize,
    allow_beyond_range: bool,
) -> Result<()> {
    use softkin_sim::plausible::{ImplausiblePressure, PressureIssue};
    let Some(ImplausiblePressure {
        chamber,
        value: v,
        issue,
    }) = softkin_sim::plausible::pressure(p, design, allow_beyond_range)
    else {
        return Ok(());
    };
    let i = first + chamber;
    match issue {
        PressureIssue::BelowVacuum => bail!(
            "--pressure: {v} Pa in chamber {i} is below vacuum; gauge pressures cannot fall \
             below -1 atm (-101325 Pa)"
        ),
        PressureIssue::BeyondBound(bound) => bail!(
            "--pressure: {:.1} mbar in chamber {i} is beyond what the design {:?} can take \
             ({:.1} mbar: {}); --allow-beyond-range solves it anyway",
            v / 100.0,
            design.name,
            bound / 100.0,
            if design.range.is_some() {
                "twice its working range [range] max_pressure, or its limit point"
            } else {
                "ten times the body's Young's modulus, with no [range] recorded"
            }
        ),
    }
}

/// A three-number flag (`X,Y,Z`); zero when absent.
pub fn vec3(v: &Option<Vec<f64>>, flag: &str) -> Result<[f64; 3]> {
    match v {
        None => Ok([0.0; 3]),
        Some(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => Ok([v[0], v[1], v[2]]),
        Some(v) if v.len() != 3 => bail!(
            "{flag} needs three finite numbers X,Y,Z, got {} value(s)",
            v.len()
        ),
        Some(v) => {
            let (i, x) = v
                .iter()
                .enumerate()
                .find(|(_, x)| !x.is_finite())
                .expect("a value that is not finite");
            bail!("{flag} needs three finite numbers X,Y,Z; component {i} is {x}")
        }
    }
}

/// Refuses a tip force or moment beyond the plausible bounds
/// ([`softkin_sim::plausible::load`]) unless allowed.
fn check_tip_load(force: [f64; 3], moment: [f64; 3], allow_beyond_range: bool) -> Result<()> {
    if allow_beyond_range {
        return Ok(());
    }
    let names = ("--gravity", "--tip-force", "--tip-moment");
    match softkin_sim::plausible::load([0.0; 3], force, moment, names) {
        Some(why) => bail!("{why}; --allow-beyond-range solves it anyway"),
        None => Ok(()),
    }
}

/// The largest gravitational acceleration solved without `--allow-beyond-range` `[m/s²]`.
pub use softkin_sim::GRAVITY_BOUND;

/// Gravity `g` (from `what`: a flag, or a row of a cases file) within [`GRAVITY_BOUND`] unless
/// allowed ([`softkin_sim::plausible::gravity`]).
pub fn check_gravity(g: [f64; 3], what: &str, allow_beyond_range: bool) -> Result<()> {
    if allow_beyond_range {
        return Ok(());
    }
    if let Some(norm) = softkin_sim::plausible::gravity(g) {
        bail!(
            "{what}: |g| = {norm:e} m/s² is beyond 100 g ({GRAVITY_BOUND} m/s²); gravity is \
             given in m/s² (Earth: 0,-9.81,0); --allow-beyond-range solves it anyway"
        );
    }
    Ok(())
}

/// Read and check a design file, or the built-in design.
pub fn load_design(path: Option<&std::path::Path>) -> Result<Design> {
    match path {
        None => Ok(default_design()),
        Some(_) => Ok(load_design_text(path)?.1),
    }
}

/// A design file's text and the design (the built-in design's text when `path` is `None`).
pub fn load_design_text(path: Option<&std::path::Path>) -> Result<(String, Design)> {
    match path {
        None => Ok((
            softkin_sim::DEFAULT_DESIGN_TOML.to_owned(),
            default_design(),
        )),
        Some(p) => {
            let text = crate::files::read_text(p, "design")?;
            let design =
                Design::from_toml_str(&text).with_context(|| format!("design {}", p.display()))?;
            Ok((text, design))
        }
    }
}

/// Read and check a robot file; its designs are read relative to the robot file's folder.
pub fn load_robot(path: &std::path::Path) -> Result<Robot> {
    let text = crate::files::read_text(path, "robot")?;
    let folder = path.parent().unwrap_or(std::path::Path::new(""));
    Robot::from_toml_str(&text, |name| {
        let file = folder.join(name);
        crate::files::read_text(&file, "design").map_err(|e| format!("{e:#}"))
    })
    .with_context(|| format!("robot {}", path.display()))
}

/// Solves `cases` on all cores ([`Simulator::simulate`]), with a progress bar for sweeps of 200
/// cases or more.
pub fn run_cases(sim: &Simulator, cases: &[(String, LoadCase)]) -> (Vec<Sample>, Vec<FailedCase>) {
    with_bar(cases.len(), |tick| sim.simulate(cases, tick))
}

/// Solves a robot's `cases` on all cores ([`RobotSimulator::simulate`]), with a progress bar
/// for sweeps of 20 cases or more (a chain takes tens of solves per case).
pub fn run_robot_cases(
    sim: &RobotSimulator,
    cases: &[(String, LoadCase)],
) -> (Vec<Sample>, Vec<FailedCase>) {
    with_bar(cases.len(), |tick| sim.simulate(cases, tick))
}

fn with_bar<T>(cases: usize, run: impl FnOnce(&(dyn Fn() + Sync)) -> T) -> T {
    let bar = crate::progress::bar(cases, 200, "simulate", "cases");
    let out = run(&|| {
        if let Some(b) = &bar {
            b.inc(1);
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    out
}

/// The pressure sets of the sweep `a` asks for (`--cases`, `--grid`, or the one case of
/// `--pressure`) and its record for the dataset's `source.sweep`.
fn sweep_pressures(
    a: &SimulateArgs,
    designs: &[&Design],
    pressures: &Option<Vec<f64>>,
    options: &SolveOptions,
) -> Result<(Vec<Vec<f64>>, serde_json::Value)> {
    let chambers: usize = designs.iter().map(|d| d.chambers.len()).sum();
    let sweep_max = if a.cases.is_some() || a.grid.is_some() {
        let mut max = Vec::with_capacity(chambers);
        for d in designs {
            let given = pressures
                .as_ref()
                .map(|p| p[max.len()..max.len() + d.chambers.len()].to_vec());
            max.extend(sweep_max_pressure(&given, d));
        }
        max
    } else {
        pressures
            .clone()
            .unwrap_or_else(|| vec![SWEEP_MAX_PRESSURE; chambers])
    };
    // A robot's sample holds every segment's paths.
    let per_case = designs.len();
    let ranges: Vec<(f64, f64)> = sweep_max.iter().map(|&m| (0.0, m)).collect();
    Ok(match (a.cases, a.grid) {
        (Some(n), _) => {
            if n == 0 || n > MAX_CASES {
                bail!("--cases must be between 1 and {MAX_CASES}");
            }
            check_memory(n * per_case, options)?;
            (
                softkin_sim::latin_hypercube(n, &ranges, a.seed),
                serde_json::json!({ "kind": "latin_hypercube", "cases": n, "seed": a.seed, "max_pressure": sweep_max }),
            )
        }
        (None, Some(k)) => {
            let total = (k as f64).powi(chambers as i32);
            if total > MAX_CASES as f64 {
                bail!(
                    "--grid {k} gives {total:e} cases for {chambers} chambers; at most {MAX_CASES}"
                );
            }
            check_memory(total as usize * per_case, options)?;
            (
                softkin_sim::grid(&ranges, &vec![k; chambers]).context("--grid")?,
                serde_json::json!({ "kind": "grid", "per_chamber": k, "max_pressure": sweep_max }),
            )
        }
        (None, None) => (
            vec![pressures.clone().unwrap_or_else(|| vec![0.0; chambers])],
            serde_json::json!({ "kind": "single" }),
        ),
    })
}

/// Warns about the samples kept (`--allow-beyond-range`) although their fibres strain beyond
/// the rod model's range of validity: how many, and the worst.
fn warn_beyond_range(beyond: &[(String, [f64; 2])]) {
    let [lo, hi] = softkin_sim::FIBRE_STRAIN_RANGE;
    // How far outside the range, as a multiple of the range's own bound.
    let excess = |s: &[f64; 2]| (s[0] / lo).max(s[1] / hi);
    let Some((id, worst)) = beyond
        .iter()
        .max_by(|a, b| excess(&a.1).total_cmp(&excess(&b.1)))
    else {
        return;
    };
    eprintln!(
        "warning: {} sample(s) strain fibres beyond the rod model's range of validity \
         ({:+.0} % to {:+.0} %) and were kept (--allow-beyond-range); the worst, {id}, from \
         {:+.1} % to {:+.1} %",
        beyond.len(),
        100.0 * lo,
        100.0 * hi,
        100.0 * worst[0],
        100.0 * worst[1]
    );
}

/// Warns when a sweep repeats pressure sets (a grid over a zero range, say): they are solved
/// once each but say nothing new.
fn warn_repeated(cases: &[Vec<f64>]) {
    let distinct: std::collections::HashSet<Vec<u64>> = cases
        .iter()
        .map(|p| p.iter().map(|x| x.to_bits()).collect())
        .collect();
    if distinct.len() < cases.len() {
        eprintln!(
            "warning: the sweep's {} cases hold only {} distinct pressure sets (a range of 0 in \
             some chamber?); the duplicates are written as separate samples",
            cases.len(),
            distinct.len()
        );
    }
}

/// The robot `--robot` names: the built-in arm for `built-in` (unless a file of that name
/// exists: then it is the user's), else the file.
pub fn robot_of(path: &Path) -> Result<Robot> {
    if path == Path::new(crate::args::BUILT_IN_ROBOT) && !path.exists() {
        Ok(softkin_sim::default_robot())
    } else {
        load_robot(path)
    }
}

/// The rod solver's options of `--points`, `--steps` and `--max-iterations`, with the id
/// prefix checked.
fn solve_options(a: &SimulateArgs) -> Result<SolveOptions> {
    if a.points > 100_000 || a.steps > 1_000_000 {
        bail!("--points is at most 100000 and --steps at most 1000000");
    }
    if a.id_prefix.is_empty() || a.id_prefix.contains(|c: char| c.is_control() || c == ',') {
        bail!(
            "--id-prefix {:?}: give a non-empty prefix without commas or control characters",
            a.id_prefix
        );
    }
    Ok(SolveOptions {
        points: a.points,
        steps: a.steps,
        max_iterations: a.max_iterations,
        ..SolveOptions::default()
    })
}

/// The robot of `--robot`, and the output checked against every input file (the design,
/// the robot file and its segments' design files, relative to it).
fn robot_and_output(a: &SimulateArgs) -> Result<Option<softkin_sim::Robot>> {
    let mut inputs: Vec<(&str, &Path)> = Vec::new();
    if let Some(d) = &a.design {
        inputs.push(("design file", d));
    }
    if let Some(r) = &a.robot {
        inputs.push(("robot file", r));
    }
    let robot = a.robot.as_deref().map(robot_of).transpose()?;
    // A robot's segment designs are inputs too (their files, relative to the robot file).
    let segment_files: Vec<std::path::PathBuf> = match (&robot, &a.robot) {
        (Some(r), Some(file)) => r
            .segments
            .iter()
            .filter_map(|s| s.design_file.as_deref())
            .map(|f| file.parent().unwrap_or(Path::new(".")).join(f))
            .collect(),
        _ => Vec::new(),
    };
    inputs.extend(
        segment_files
            .iter()
            .map(|f| ("segment design file", f.as_path())),
    );
    crate::files::check_dataset_output("--output", &a.output, &inputs)?;
    Ok(robot)
}

/// Say every failed case on stderr, with the load beside its pressures when there is one
/// (gravity, tip force and tip moment: the same for every case).
fn say_failed(failed: &[softkin::FailedCase], (gravity, tip_force, tip_moment): Load3) {
    // The load beside the pressures, when there is one: a case that does not converge is said
    // with all of its load.
    let mut beside = String::new();
    for (what, v, unit) in [
        ("gravity", gravity, "m/s²"),
        ("tip force", tip_force, "N"),
        ("tip moment", tip_moment, "N·m"),
    ] {
        if v.iter().any(|&x| x != 0.0) {
            beside.push_str(&format!(", {what} {v:?} {unit}"));
        }
    }
    for f in failed {
        eprintln!(
            "failed: {} (pressure {:?} Pa{beside}): {}",
            f.id, f.pressure, f.reason
        );
    }
}

/// 0 when every case was solved, 3 when some failed, 2 when none was solved; said on stderr.
fn exit_status(dataset: &Dataset, cases: usize) -> ExitCode {
    if dataset.samples.is_empty() {
        eprintln!("no case was solved (see the failures above); the dataset holds only `failed`");
        return ExitCode::from(2);
    }
    if !dataset.failed.is_empty() {
        eprintln!(
            "{} of {} case(s) failed (listed above and under `failed` in the dataset, which holds \
             the solved ones): exit status 3",
            dataset.failed.len(),
            cases
        );
        return ExitCode::from(3);
    }
    ExitCode::SUCCESS
}

/// Gravity `[m/s²]`, tip force `[N]` and tip moment `[N·m]`.
type Load3 = ([f64; 3], [f64; 3], [f64; 3]);

pub fn run(a: &SimulateArgs) -> Result<ExitCode> {
    let robot = robot_and_output(a)?;
    let design = load_design(a.design.as_deref())?;
    let gravity = vec3(&a.gravity, "--gravity")?;
    check_gravity(gravity, "--gravity", a.allow_beyond_range)?;
    let tip_force = vec3(&a.tip_force, "--tip-force")?;
    let tip_moment = vec3(&a.tip_moment, "--tip-moment")?;
    check_tip_load(tip_force, tip_moment, a.allow_beyond_range)?;
    let pressures = match &robot {
        Some(r) => robot_pressures(&a.pressure, r, a.allow_beyond_range)?,
        None => design_pressures(&a.pressure, &design, a.allow_beyond_range)?,
    };
    let options = solve_options(a)?;
    let designs: Vec<&Design> = match &robot {
        Some(r) => r.segments.iter().map(|s| &s.design).collect(),
        None => vec![&design],
    };
    let (pressure_sets, sweep) = sweep_pressures(a, &designs, &pressures, &options)?;
    warn_repeated(&pressure_sets);
    let cases = softkin_sim::numbered_cases(&a.id_prefix, pressure_sets, |p| LoadCase {
        pressure: p,
        gravity,
        tip_force,
        tip_moment,
    });
    let allow = a.allow_beyond_range;
    let (simulated, source) = match &robot {
        Some(r) => {
            let sim =
                RobotSimulator::new(r, &options).context("cannot set up the robot's simulator")?;
            let out = with_bar(cases.len(), |tick| sim.simulate_with(&cases, allow, tick));
            (out, sim.dataset_source(sweep))
        }
        None => {
            let sim = Simulator::new(&design, &options).context("cannot set up the simulator")?;
            let out = with_bar(cases.len(), |tick| sim.simulate_with(&cases, allow, tick));
            (out, sim.dataset_source(sweep))
        }
    };
    let softkin_sim::Simulated {
        samples,
        failed,
        beyond_range,
    } = simulated;
    say_failed(&failed, (gravity, tip_force, tip_moment));
    warn_beyond_range(&beyond_range);
    let dataset = Dataset {
        source: {
            let mut source = source;
            if let softkin::Source::Simulated(s) = &mut source {
                s.tip_force = Some(tip_force);
                s.tip_moment = Some(tip_moment);
            }
            source
        },
        samples,
        failed,
    };
    crate::files::write_dataset(&a.output, &dataset)?;
    outln!(
        "simulated {} case(s): {} solved, {} failed → {}",
        cases.len(),
        dataset.samples.len(),
        dataset.failed.len(),
        a.output.display()
    );
    Ok(exit_status(&dataset, cases.len()))
}
