//! `softkin demo`: the main job end to end on the built-in simulator.

use crate::args::DemoArgs;
use crate::files::{with_model, write_atomic};
use crate::learn::{evaluate_on, train_model};
use crate::output::outln;
use crate::plot::{error_series_of, loss_history_of, shape_plot_of};
use crate::simulate::run_cases;
use crate::table::{comparison_table, summary_table};
use anyhow::{bail, Context, Result};
use softkin::{fit_dataset, Dataset, FitOptions, LoadedDataset, Model, SampleFit};
use softkin_learn::{
    solve_targets, IkOptions, IkReport, IkRequest, IkSettings, IkTarget, InverseKinematics,
    TrainParams, TrainedModel,
};
use softkin_plot::{render_errors, render_shape, render_training};
use softkin_sim::{default_design, LoadCase, Simulator, SolveOptions};
use std::path::Path;
use std::process::ExitCode;

/// Gravity across the actuator in the paper's second case `[m/s²]`.
const GRAVITY: [f64; 3] = [0.0, -9.81, 0.0];
/// Cases in the demo's sweep and its seed.
const SWEEP_CASES: usize = 200;
const SWEEP_SEED: u64 = 1;
/// The sweep's pressure range per chamber `[Pa]` for a design without a recorded working range
/// (`[range] max_pressure`, which the sweep covers otherwise).
const SWEEP_MAX: f64 = 25_000.0;
/// Held-out cases for judging the learned models, and their seed.
const HELD_OUT_CASES: usize = 50;
const HELD_OUT_SEED: u64 = 2;

/// The paper's two load cases (Sec. IV) with their labels: 230 mbar in chamber 0 without
/// gravity, 232 mbar in chambers 0 and 1 with gravity across the actuator.
fn paper_cases() -> (Vec<(String, LoadCase)>, [&'static str; 2]) {
    let cases = vec![
        (
            "paper-1".to_string(),
            LoadCase::pressures(vec![23_000.0, 0.0, 0.0]),
        ),
        (
            "paper-2".to_string(),
            LoadCase::pressures(vec![23_200.0, 23_200.0, 0.0]).with_gravity(GRAVITY),
        ),
    ];
    let labels = [
        "paper-1: 230 mbar ch0, no gravity",
        "paper-2: 232 mbar ch0+1, gravity −y",
    ];
    (cases, labels)
}

/// The pressure range of the demo's sweeps per chamber `[Pa]`: the design's working range.
fn sweep_max(design: &softkin_sim::Design) -> f64 {
    design.range.map_or(SWEEP_MAX, |r| r.max_pressure)
}

/// `n` seeded Latin-hypercube cases over [0, `max`] per chamber, under gravity −y, named
/// `prefix-0001`, …, and their record for the dataset's `source.sweep`.
fn sweep_cases(
    prefix: &str,
    n: usize,
    seed: u64,
    max: f64,
) -> (Vec<(String, LoadCase)>, serde_json::Value) {
    let pressures = softkin_sim::latin_hypercube(n, &[(0.0, max); 3], seed);
    let cases = softkin_sim::numbered_cases(prefix, pressures, |p| {
        LoadCase::pressures(p).with_gravity(GRAVITY)
    });
    let record = serde_json::json!({
        "kind": "latin_hypercube", "cases": n, "seed": seed, "max_pressure": vec![max; 3],
    });
    (cases, record)
}

/// Each model's fits of one dataset, in model order.
type ModelFits = Vec<(Model, Vec<SampleFit>)>;
/// Each model's fits file of one dataset, in model order.
type FitsFiles = Vec<(Model, softkin::FitsFile)>;

/// The demo's output folder and the files written into it, listed at the end.
struct Output {
    dir: std::path::PathBuf,
    files: Vec<std::path::PathBuf>,
}

impl Output {
    /// Writes `text` to `name` in the folder (atomically) and records it.
    fn write(&mut self, name: &str, text: &str) -> Result<std::path::PathBuf> {
        let path = self.dir.join(name);
        write_atomic(&path, text)?;
        self.files.push(path.clone());
        Ok(path)
    }

    /// Each model's fits of dataset `name` under the path it was written to
    /// (`fits-<name>.<model>.json`), as the figures name them.
    fn named_fits(&self, name: &str, files: &FitsFiles) -> Vec<(String, softkin::FitsFile)> {
        files
            .iter()
            .map(|(m, file)| {
                let path = with_model(&self.dir.join(format!("fits-{name}.json")), m.name());
                (path.display().to_string(), file.clone())
            })
            .collect()
    }
}

/// Simulates `cases` into the dataset `<name>.json` (the simulator's `source` with `sweep` and
/// `what`).
fn simulate(
    sim: &Simulator,
    name: &str,
    (cases, sweep): (&[(String, LoadCase)], serde_json::Value),
    out: &mut Output,
) -> Result<Dataset> {
    let (samples, failed) = run_cases(sim, cases);
    for f in &failed {
        eprintln!("failed: {}: {}", f.id, f.reason);
    }
    let mut source = sim.dataset_source(sweep);
    if let softkin::Source::Simulated(s) = &mut source {
        s.what = Some(name.to_owned());
    }
    let dataset = Dataset {
        source,
        samples,
        failed,
    };
    out.write(&format!("{name}.json"), &dataset.to_json_string())?;
    Ok(dataset)
}

/// Fits every model to the dataset `name` ([`fit_dataset`]) and writes `fits-<name>-<model>.json`;
/// the fits in model order.
fn fit_all_models(
    dataset: Dataset,
    name: &str,
    out: &mut Output,
) -> Result<(LoadedDataset, ModelFits, FitsFiles)> {
    let (loaded, files) = fit_files(dataset, name, out)?;
    let fits = files.iter().map(|(m, f)| (*m, f.samples.clone())).collect();
    Ok((loaded, fits, files))
}

/// [`fit_all_models`] with each model's whole fits file (robot fits included).
fn fit_files(
    dataset: Dataset,
    name: &str,
    out: &mut Output,
) -> Result<(LoadedDataset, Vec<(Model, softkin::FitsFile)>)> {
    let record = serde_json::json!({
        "file": out.dir.join(format!("{name}.json")).display().to_string(),
        "samples": dataset.samples.len(),
    });
    let loaded = LoadedDataset {
        dataset,
        rejected: Vec::new(),
    };
    let mut fits = Vec::new();
    for model in Model::ALL {
        let file = fit_dataset(
            &loaded,
            model,
            &FitOptions::default(),
            record.clone(),
            &|| {},
        );
        // The simulator's samples are complete shapes: a rejection is a bug, not bad data.
        if let Some(r) = file.rejected.first() {
            bail!("fitting {model} to the simulator's {name}: {r}");
        }
        let fits_name = with_model(Path::new(&format!("fits-{name}.json")), model.name());
        out.write(&fits_name.display().to_string(), &file.to_json_string())?;
        fits.push((model, file));
    }
    Ok((loaded, fits))
}

/// A sample's backbone tip `[m]`: its own backbone's last point, else the paths' (not a
/// model's fitted tip).
fn backbone_tip(s: &softkin::Sample) -> softkin::Vector3 {
    s.backbone
        .as_ref()
        .and_then(|b| b.last().copied())
        .or_else(|| softkin::Backbone::from_paths(&s.paths).tip())
        .unwrap_or_default()
        .coords
}

/// The backbone tip of each sample of `dataset` `[m]`.
fn backbone_tips(dataset: &Dataset) -> Vec<softkin::Vector3> {
    dataset.samples.iter().map(backbone_tip).collect()
}

/// Prints the paper's cases: the backbone tips and the comparison of the models (paper Table).
fn report_paper(tips: &[softkin::Vector3], labels: &[&str], fits: &[(Model, Vec<SampleFit>)]) {
    for (tip, label) in tips.iter().zip(labels) {
        outln!(
            "{label}: backbone tip at ({:.2}, {:.2}, {:.2}) mm",
            tip.x * 1e3,
            tip.y * 1e3,
            tip.z * 1e3
        );
    }
    let mut rows = Vec::new();
    for (j, label) in labels.iter().enumerate() {
        for (model, fits) in fits {
            rows.push((label.to_string(), model.name().to_string(), &fits[j]));
        }
    }
    outln!("\n{}", comparison_table(&rows));
}

/// Learning (paper Sec. VI): the map pressure → configuration under gravity for PCC and the
/// spline, trained on the sweep and judged by the shape error of the predictions on `test`;
/// writes `model-<repr>/` and `training-<repr>.png`.
fn learn(sweep: &Dataset, test: &Dataset, out: &mut Output) -> Result<TrainedModel> {
    let params = TrainParams {
        seed: SWEEP_SEED,
        ..TrainParams::default()
    };
    let mut learned = Vec::new();
    let mut left_out = std::collections::HashSet::new();
    let mut hermite = None;
    for model in [Model::Pcc, Model::Hermite] {
        let name = format!("model-{model}");
        let dir = out.dir.join(&name);
        let (trained, _) = train_model(sweep, None, model, &params, &dir, &mut left_out)?;
        let label = format!(
            "learned {model} (trained on the sweep, {} L-BFGS iterations on the shape loss)",
            trained.metadata().training.epochs_run
        );
        let e = evaluate_on(&trained, test, None, &label)?;
        learned.push(e.summary);
        let path = out.dir.join(format!("training-{model}.png"));
        let meta = serde_json::to_value(trained.metadata())?;
        render_training(&loss_history_of(&meta, &name)?, &path, (1000, 650))?;
        out.files.push(dir);
        out.files.push(path);
        hermite = Some(trained);
    }
    if let [pcc, hermite] = learned.as_slice() {
        let floor = |s: &softkin_learn::EvaluationSummary| {
            s.floor_ratio()
                .map_or_else(String::new, |r| format!(", {r:.2}× its fit floor"))
        };
        outln!(
            "learned models on held-out cases: mean deviation {:.4} mm (pcc{}) vs {:.4} mm \
             (hermite{}); tip position error {:.4} mm (pcc) vs {:.4} mm (hermite)\n",
            pcc.mean_deviation.mean * 1e3,
            floor(pcc),
            hermite.mean_deviation.mean * 1e3,
            floor(hermite),
            pcc.tip_position_error.mean * 1e3,
            hermite.tip_position_error.mean * 1e3
        );
    }
    hermite.context("the demo trains the hermite model last")
}

/// Figures: the paper's two cases with every model, and the sweep's error distributions.
fn figures(
    out: &mut Output,
    paper: &Dataset,
    paper_fits: &FitsFiles,
    sweep_fits: &FitsFiles,
) -> Result<()> {
    let paper_named = out.named_fits("paper-cases", paper_fits);
    let paper_name = out.dir.join("paper-cases.json").display().to_string();
    let sweep_named = out.named_fits("sweep", sweep_fits);
    for id in ["paper-1", "paper-2"] {
        let plot = shape_plot_of(&paper_name, paper, &paper_named, Some(id))?;
        let path = out.dir.join(format!("shape-{id}.png"));
        render_shape(&plot, &path, (1400, 1100))?;
        out.files.push(path);
    }
    let path = out.dir.join("errors-sweep.png");
    render_errors(&error_series_of(&sweep_named)?, &path, (1200, 900))?;
    out.files.push(path);
    Ok(())
}

/// The calibrated rod against the built-in design's committed FEA reference
/// (`data/fea/bending-actuator.json`, embedded): the table by split (solves fitted by the
/// calibration, solves held out of it) beside the uncalibrated rod, `rod-vs-fea.json` with every
/// sample, the reference itself (`fea-reference.json`), and the figure of the held-out sample
/// the calibrated rod misses most (`shape-rod-vs-fea.png`).
fn rod_against_fea(design: &softkin_sim::Design, out: &mut Output) -> Result<()> {
    let name = "data/fea/bending-actuator.json";
    let loaded = Dataset::from_json_str(softkin_sim::DEFAULT_FEA_DATASET_JSON)
        .with_context(|| format!("the built-in FEA reference {name}"))?;
    let fea = loaded.dataset;
    let rows = softkin_sim::against_fea::compare(design, &fea, name)?;
    let solves = |held: bool| {
        rows.iter()
            .filter(|r| r.held_out == held)
            .map(|r| softkin_sim::against_fea::solve_of(&r.id))
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    };
    let src = fea.source.fea().cloned().unwrap_or_default();
    let mesh = src.mesh.unwrap_or_default();
    outln!(
        "the rod against CalculiX ({name}, built in: {} solves, {} samples, {} of the solves held \
         out of the calibration; {} {} elements, {}):",
        solves(false) + solves(true),
        rows.len(),
        solves(true),
        serde_json::json!(mesh.elements),
        mesh.element_type.as_deref().unwrap_or("?"),
        src.solver.as_deref().unwrap_or("?")
    );
    outln!(
        "{}
",
        crate::against_fea::table(&rows, design.length)
    );
    out.write("fea-reference.json", softkin_sim::DEFAULT_FEA_DATASET_JSON)?;
    let record = softkin_sim::against_fea::RodVsFea::new(&rows, design, name);
    let json = serde_json::to_value(&record)?;
    out.write(
        "rod-vs-fea.json",
        &(serde_json::to_string_pretty(&json)? + "\n"),
    )?;
    let worst = rows
        .iter()
        .filter(|r| r.held_out || rows.iter().all(|r| !r.held_out))
        .max_by(|a, b| a.calibrated.tip.total_cmp(&b.calibrated.tip))
        .context("the FEA reference has no sample")?;
    let sample = fea
        .samples
        .iter()
        .find(|s| s.id == worst.id)
        .context("internal: a compared sample is not in the dataset")?;
    let title = format!(
        "CalculiX against the rod — {} ({}), where the calibrated rod misses most",
        worst.id,
        if worst.held_out { "held out" } else { "fitted" }
    );
    let plot = crate::against_fea::figure(design, sample, title)?;
    let path = out.dir.join("shape-rod-vs-fea.png");
    render_shape(&plot, &path, (1400, 1100))?;
    outln!("figure: {} (sample {})\n", path.display(), worst.id);
    out.files.push(path);
    Ok(())
}

/// Cases of the robot study and their seed.
const ROBOT_CASES: usize = 200;
const ROBOT_SEED: u64 = 3;
/// The robot hangs from its base: gravity along +z of the base frame `[m/s²]`.
const HANGING: [f64; 3] = [0.0, 0.0, 9.81];

/// The paper's claim made measurable: a hanging three-segment robot over a seeded
/// sweep of all nine chambers, every representation judged per segment and chained; the table,
/// the dataset and fits files, and the figure of the case where PCC's chain strays most.
fn robot_study(out: &mut Output) -> Result<()> {
    // The built-in arm (designs/robots/three-segment-arm.toml).
    let robot = softkin_sim::default_robot();
    let sim = softkin_sim::RobotSimulator::new(&robot, &SolveOptions::default())?;
    let max = robot.segments[0]
        .design
        .range
        .map_or(SWEEP_MAX, |r| r.max_pressure);
    let chambers = robot.chamber_count();
    let pressures =
        softkin_sim::latin_hypercube(ROBOT_CASES, &vec![(0.0, max); chambers], ROBOT_SEED);
    let cases = softkin_sim::numbered_cases("robot", pressures, |p| {
        LoadCase::pressures(p).with_gravity(HANGING)
    });
    let (samples, failed) = crate::simulate::run_robot_cases(&sim, &cases);
    for f in &failed {
        eprintln!("failed: {}: {}", f.id, f.reason);
    }
    let sweep = serde_json::json!({
        "kind": "latin_hypercube", "cases": ROBOT_CASES, "seed": ROBOT_SEED,
        "max_pressure": vec![max; chambers],
    });
    let mut source = sim.dataset_source(sweep);
    if let softkin::Source::Simulated(s) = &mut source {
        s.what = Some("robot".to_owned());
    }
    let dataset = Dataset {
        source,
        samples,
        failed,
    };
    out.write("robot.json", &dataset.to_json_string())?;
    let solved = dataset.samples.len();
    let (loaded, files) = fit_files(dataset, "robot", out)?;
    let named = out.named_fits("robot", &files);
    let rows: Vec<_> = files.into_iter().map(|(m, f)| (m, f.robots)).collect();
    outln!(
        "\nrobot: {} — {solved} of {ROBOT_CASES} seeded cases (Latin hypercube, 0–{:.0} mbar in \
         each of {chambers} chambers), hanging (gravity +z)",
        robot.name,
        max / 100.0
    );
    outln!("{}", robot_comparison(&rows));
    // The figure: the case where PCC's chained end strays most, every model chained.
    let worst = rows[0]
        .1
        .iter()
        .max_by(|a, b| {
            a.chain
                .tip_position_error
                .total_cmp(&b.chain.tip_position_error)
        })
        .map(|f| f.id.clone())
        .context("no robot case was solved")?;
    let name = out.dir.join("robot.json").display().to_string();
    let plot = shape_plot_of(&name, &loaded.dataset, &named, Some(&worst))?;
    let path = out.dir.join("shape-robot.png");
    render_shape(&plot, &path, (1400, 1100))?;
    outln!(
        "figure: {} (case {worst}, where PCC's chained end strays most)",
        path.display()
    );
    out.files.push(path);
    robot_ik(out, &loaded.dataset, &robot, max)?;
    Ok(())
}

/// L-BFGS iterations of the demo's robot models (a few seconds each; more change the
/// re-simulated errors by hundredths of a millimetre).
const ROBOT_EPOCHS: usize = 300;
/// Targets on the arm's end-effector circle and its radius `[m]` (the hanging arm's end reaches
/// about ±5 mm sideways over the working range).
const ARM_TARGETS: usize = 24;
const ARM_RADIUS: f64 = 1.5e-3;
/// The circle's centre: the end at these fractions of the range in each segment's chambers 0,
/// 1, 2 (every segment bent, so that the arcs' errors show: about the straight arm, where
/// gravity bends nothing, an arc is exact).
const ARM_CENTRE: [f64; 3] = [0.8, 0.2, 0.5];

/// Robot inverse kinematics, the paper's error-propagation claim in control terms: a spline
/// robot model and a PCC robot model learned from the robot sweep, the arm's end sent round a
/// circle (in the plane normal to the end tangent, about the spline model's end at
/// [`ARM_CENTRE`]) by each, every pressure set re-simulated with the rod model of the whole arm; the
/// table of true end errors, `ik-arm-<repr>.json` and the figures `ik-arm-<repr>.png`.
fn robot_ik(
    out: &mut Output,
    dataset: &Dataset,
    robot: &softkin_sim::Robot,
    max: f64,
) -> Result<()> {
    let params = TrainParams {
        seed: ROBOT_SEED,
        epochs: ROBOT_EPOCHS,
        ..TrainParams::default()
    };
    let check = softkin_learn::RodCheck::robot(robot, HANGING)?;
    let mut printed = std::collections::HashSet::new();
    let mut requests: Option<Vec<IkRequest>> = None;
    let mut rows = Vec::new();
    for model in [Model::Hermite, Model::Pcc] {
        let name = format!("model-robot-{model}");
        let dir = out.dir.join(&name);
        let trained = crate::learn::train_robot_model(
            dataset,
            None,
            model,
            &params,
            softkin_learn::Networks::One,
            &dir,
            &mut printed,
        )?;
        out.files.push(dir.clone());
        let mut ik = InverseKinematics::of_robot(&trained, &IkOptions::default())?;
        if requests.is_none() {
            let centre: Vec<f64> = (0..robot.chamber_count())
                .map(|j| ARM_CENTRE[j % 3] * max)
                .collect();
            requests = Some(arm_circle(ik.tip(&centre)?));
        }
        let requests = requests.as_deref().expect("made above");
        let outcomes = solve_targets(&mut ik, requests, Some(&check));
        crate::ik::warn_unverified(&outcomes);
        let settings = IkSettings {
            model: dir.display().to_string(),
            gravity: Some(HANGING),
            segment_inputs: Some(robot.chamber_offsets()),
            verify_robot: Some("recorded".into()),
            ..IkSettings::default()
        };
        let spec = trained.input_spec();
        let report = IkReport::new(&settings, &ik, spec, requests, &outcomes, Some(&check));
        out.write(&format!("ik-arm-{model}.json"), &report.to_json_string())?;
        let figure = out.dir.join(format!("ik-arm-{model}.png"));
        softkin_plot::render_ik(&crate::plot::trajectory_of(&report)?, &figure, (1400, 650))?;
        out.files.push(figure);
        rows.push((model, report));
    }
    outln!(
        "robot inverse kinematics: the arm's end round a circle of radius {:.1} mm in {ARM_TARGETS} \
         steps (all 9 chambers, warm-started), each model learned from the robot sweep and its \
         pressures re-simulated with the rod model of the whole arm (ik-arm-<model>.png):",
        ARM_RADIUS * 1e3
    );
    outln!("{}\n", arm_table(&rows));
    Ok(())
}

/// The circle's targets about the end `(centre, tangent)`, in the plane normal to the tangent.
fn arm_circle((centre, tangent): ([f64; 3], [f64; 3])) -> Vec<IkRequest> {
    let t = softkin::Vector3::from(tangent).normalize();
    let e1 = (softkin::Vector3::x() - t * t.x).normalize();
    let e2 = t.cross(&e1);
    (0..=ARM_TARGETS)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / ARM_TARGETS as f64;
            let p = softkin::Vector3::from(centre) + (e1 * a.cos() + e2 * a.sin()) * ARM_RADIUS;
            IkRequest::new(format!("arm-{i:02}"), IkTarget::position([p.x, p.y, p.z]))
        })
        .collect()
}

/// One row per robot model: targets reached by the model, and the re-simulated end's distance
/// from the target (median, max).
fn arm_table(rows: &[(Model, IkReport)]) -> String {
    let mut out = format!(
        "  {:<8} {:>8} {:>22} {:>22}\n",
        "model", "reached", "true end error median", "true end error max"
    );
    for (model, report) in rows {
        let mut e: Vec<f64> = report
            .results
            .iter()
            .filter_map(|r| r.verified.as_ref()?.position_error)
            .collect();
        e.sort_by(f64::total_cmp);
        let at = |i: usize| e.get(i).map_or(f64::NAN, |v| v * 1e3);
        out += &format!(
            "  {:<8} {:>8} {:>19.3} mm {:>19.3} mm\n",
            model.name(),
            format!("{}/{}", report.summary.reached, report.summary.targets),
            at(e.len() / 2),
            at(e.len().saturating_sub(1))
        );
    }
    out.push_str(
        "  (the model's end is on each target within 1 µm; the true end errs by what the \
         representation and its network miss, propagated along the chain)",
    );
    out
}

/// One row per model of the robot study: the per-segment error (each segment on its measured
/// base) beside the chained one (the robot rebuilt from the fitted tip frames), medians over
/// the cases, and the worst chained end.
fn robot_comparison(rows: &[(Model, Vec<softkin::RobotSampleFit>)]) -> String {
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let mut out = format!(
        "{:<8} {:>14} {:>14} {:>14} {:>14} {:>12} {:>12} {:>10}\n",
        "model",
        "segment [mm]",
        "chained [mm]",
        "end pos [mm]",
        "worst end [mm]",
        "end t [°]",
        "end n [°]",
        "unconv."
    );
    for (model, fits) in rows {
        let per = fits
            .iter()
            .flat_map(|f| f.segments.iter().map(|s| s.fit.mean_deviation))
            .collect();
        let chain = |g: &dyn Fn(&softkin::ChainJudgement) -> f64| {
            fits.iter().map(|f| g(&f.chain)).collect::<Vec<f64>>()
        };
        let end = chain(&|c| c.tip_position_error);
        let worst = end.iter().copied().fold(0.0, f64::max);
        let unconverged = fits
            .iter()
            .flat_map(|f| &f.segments)
            .filter(|s| !s.fit.converged)
            .count();
        out.push_str(&format!(
            "{:<8} {:>14.4} {:>14.4} {:>14.4} {:>14.4} {:>12.4} {:>12.4} {:>10}\n",
            model.name(),
            median(per) * 1e3,
            median(chain(&|c| c.mean_deviation)) * 1e3,
            median(end) * 1e3,
            worst * 1e3,
            median(chain(&|c| c.tip_error_deg.tangent)),
            median(chain(&|c| c.tip_error_deg.normal.unwrap_or(f64::NAN))),
            format!("{unconverged}/{}", fits.len() * 3),
        ));
    }
    out.push_str(
        "(medians over the cases: mean deviation of each segment on its measured base, of the \
         robot chained from the fitted tip frames, and the chained end's position and angle \
         errors; unconv.: segment fits that did not converge)",
    );
    out
}

/// Targets on the demo's inverse-kinematics circle and its radius `[m]`: the circle's centre is
/// the tip at half the sweep's range in every chamber.
const IK_TARGETS: usize = 24;
const IK_RADIUS: f64 = 4e-3;

/// Inverse kinematics on the learned Hermite model: a circle of targets in the plane normal to
/// the tip tangent through the tip at mid-range pressures (under the sweep's gravity), solved as a
/// warm-started trajectory and re-simulated with the rod model; results and one figure, and the
/// report (for the 3-D view).
fn ik_circle(
    out: &mut Output,
    max: f64,
    (model, model_dir): (&TrainedModel, &Path),
) -> Result<IkReport> {
    let centre_pressure = 0.5 * max;
    let options = IkOptions {
        tolerance: 1e-6,
        starts: 8,
        max_iterations: 100,
        ..IkOptions::default()
    };
    let (centre, tangent) = InverseKinematics::new(model, &options)?.tip(&[centre_pressure; 3])?;
    // The circle's plane is normal to the tip tangent there: the directions in which bending
    // moves the tip (along the tangent only the actuator's stretch does).
    let t = softkin::Vector3::from(tangent).normalize();
    let e1 = (softkin::Vector3::x() - t * t.x).normalize();
    let e2 = t.cross(&e1);
    let mut csv = String::from("id,x,y,z\n");
    let mut requests = Vec::new();
    for i in 0..=IK_TARGETS {
        let a = std::f64::consts::TAU * i as f64 / IK_TARGETS as f64;
        let p = softkin::Vector3::from(centre) + (e1 * a.cos() + e2 * a.sin()) * IK_RADIUS;
        let id = format!("circle-{i:02}");
        csv += &format!("{id},{},{},{}\n", p.x, p.y, p.z);
        requests.push(IkRequest {
            // The row's line in the targets file written beside the results.
            line: Some(i + 2),
            ..IkRequest::new(id, IkTarget::position([p.x, p.y, p.z]))
        });
    }
    let targets = out.dir.join("ik-circle-targets.csv");
    write_atomic(&targets, &csv)?;
    let spec = model.input_spec();
    let check = crate::ik::verifier(None, model_dir, spec, &model.metadata().source, None)?;
    let mut solver = InverseKinematics::new(model, &options)?;
    let outcomes = solve_targets(&mut solver, &requests, Some(&check));
    crate::ik::warn_unverified(&outcomes);
    let settings = IkSettings {
        model: model_dir.display().to_string(),
        tolerance: options.tolerance,
        tangent_weight: softkin_learn::DEFAULT_TANGENT_WEIGHT,
        gravity: None,
        verify_design: None,
        ..IkSettings::default()
    };
    let report = IkReport::new(&settings, &solver, spec, &requests, &outcomes, Some(&check));
    let results = out.dir.join("ik-circle.json");
    write_atomic(&results, &report.to_json_string())?;
    let trajectory = crate::plot::trajectory_of(&report)?;
    let figure = out.dir.join("ik-circle.png");
    softkin_plot::render_ik(&trajectory, &figure, (1400, 650))?;
    let mut errors: Vec<f64> = report
        .results
        .iter()
        .filter_map(|r| r.verified.as_ref()?.position_error)
        .collect();
    errors.sort_by(f64::total_cmp);
    outln!(
        "inverse kinematics (hermite model): a circle of radius {:.1} mm in {IK_TARGETS} steps \
         about the tip at {:.0} mbar per chamber, normal to its tangent: {} of {} targets reached \
         by the model; re-simulated tip error median {:.2} mm, max {:.2} mm (ik-circle.png)\n",
        IK_RADIUS * 1e3,
        centre_pressure * 1e-2,
        report.summary.reached,
        report.summary.targets,
        errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN) * 1e3,
        errors.last().copied().unwrap_or(f64::NAN) * 1e3,
    );
    out.files.extend([targets, results, figure]);
    Ok(report)
}

pub fn run(a: &DemoArgs) -> Result<ExitCode> {
    let design = default_design();
    let sim = Simulator::new(&design, &SolveOptions::default())?;
    // `--fea` needs gmsh, ccx and a sane mesh size: said before minutes of other work, and
    // before the output folder is made.
    if a.fea {
        softkin_fea::Tools::locate().context("--fea needs gmsh and CalculiX (ccx)")?;
        fea_mesh(a, &design)?;
    }
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create the output folder {}", a.output.display()))?;
    let mut out = Output {
        dir: a.output.clone(),
        files: Vec::new(),
    };
    outln!(
        "softkin demo — design {:?} (built-in), simulator: static Cosserat rod\n",
        design.name
    );
    let (paper, labels) = paper_cases();
    let paper_data = simulate(
        &sim,
        "paper-cases",
        (&paper, serde_json::json!({ "kind": "paper" })),
        &mut out,
    )?;
    if !paper_data.failed.is_empty() {
        bail!("the built-in simulator failed on the paper's cases (see above)");
    }
    let paper_tips = backbone_tips(&paper_data);
    let (paper_data, paper_fits, paper_files) =
        fit_all_models(paper_data, "paper-cases", &mut out)?;
    report_paper(&paper_tips, &labels, &paper_fits);

    rod_against_fea(&design, &mut out)?;

    let max = sweep_max(&design);
    let (cases, record) = sweep_cases("sweep", SWEEP_CASES, SWEEP_SEED, max);
    let sweep = simulate(&sim, "sweep", (&cases, record), &mut out)?;
    let (sweep, sweep_fits, sweep_files) = fit_all_models(sweep, "sweep", &mut out)?;
    for (model, fits) in &sweep_fits {
        outln!(
            "sweep of {} cases (seeded Latin hypercube, 0–{:.0} mbar per chamber, gravity −y): {model}",
            sweep.dataset.samples.len(),
            max * 1e-2
        );
        outln!("{}", summary_table(fits));
    }
    if a.fea {
        fea_cases(
            a,
            &design,
            &paper,
            &labels,
            (&paper_fits, &paper_tips),
            &mut out.files,
        )?;
    }
    let (cases, record) = sweep_cases("test", HELD_OUT_CASES, HELD_OUT_SEED, max);
    let test = simulate(&sim, "held-out", (&cases, record), &mut out)?;
    let hermite = learn(&sweep.dataset, &test, &mut out)?;
    figures(&mut out, &paper_data.dataset, &paper_files, &sweep_files)?;
    let hermite_dir = out.dir.join(format!("model-{}", Model::Hermite));
    let circle = ik_circle(&mut out, max, (&hermite, &hermite_dir))?;
    robot_study(&mut out)?;
    // The sweep in 3-D, every model and the IK circle: one page to open in a browser.
    let view = out.dir.join("view.html");
    let sweep_name = out.dir.join("sweep.json").display().to_string();
    let sweep_named = out.named_fits("sweep", &sweep_files);
    let ik = crate::plot::trajectory_of(&circle)?;
    crate::view::write(
        &view,
        (&sweep_name, &sweep.dataset),
        &sweep_named,
        None,
        Some(ik),
        None,
    )?;
    out.files.push(view);
    outln!("files:");
    for p in &out.files {
        outln!("  {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The mesh settings of `--fea`, checked against the design.
fn fea_mesh(a: &DemoArgs, design: &softkin_sim::Design) -> Result<softkin_fea::MeshSettings> {
    let mut mesh = softkin_fea::MeshSettings::from_design(design, 3);
    if let Some(size) = a.fea_mesh_size {
        // The layers of an extruded mesh keep their aspect.
        mesh.axial_size *= size / mesh.size;
        mesh.size = size;
    }
    mesh.check(design).context("--fea-mesh-size")?;
    Ok(mesh)
}

/// The paper's two cases through CalculiX on a coarse mesh, compared with the built-in simulator.
fn fea_cases(
    a: &DemoArgs,
    design: &softkin_sim::Design,
    paper: &[(String, LoadCase)],
    labels: &[&str],
    (sim_fits, sim_tips): (&[(Model, Vec<SampleFit>)], &[softkin::Vector3]),
    outputs: &mut Vec<std::path::PathBuf>,
) -> Result<()> {
    let dir = a.output.join("fea-campaign");
    let cases: Vec<LoadCase> = paper.iter().map(|(_, c)| c.clone()).collect();
    let mesh = fea_mesh(a, design)?;
    let jobs = 2;
    let options = softkin_fea::FeaOptions {
        threads: softkin_fea::threads_per_job(jobs),
        // The design's increments (the built-in design's are its campaign's, 0.025 and 1e-4).
        step: softkin_fea::StepOptions::from_design(design),
        ..softkin_fea::FeaOptions::default()
    };
    let run = softkin_fea::RunOptions {
        jobs,
        threads: softkin_fea::threads_per_job(jobs),
        shard: softkin_fea::Shard::ALL,
        retry_failed: false,
        wait_for_locked: false,
    };
    outln!(
        "FEA: the paper's two cases with CalculiX, {:.2} mm elements (tens of minutes on the \
         design's own mesh; resumable in {})",
        mesh.size * 1e3,
        dir.display()
    );
    crate::fea::run_fea(&dir, design, &mesh, &options, &cases, &run, &[])?;
    let dataset = softkin_fea::collect(&dir)?;
    let path = a.output.join("fea-paper-cases.json");
    write_atomic(&path, &dataset.to_json_string())?;
    outputs.push(path);
    let mut rows = Vec::new();
    let mut fits = Vec::new();
    for (j, label) in labels.iter().enumerate() {
        let id = softkin_fea::case_id(j);
        let Some(s) = dataset.samples.iter().find(|s| s.id == id) else {
            let reason = dataset
                .failed
                .iter()
                .find(|f| f.id == id)
                .map_or("not finished".to_string(), |f| f.reason.clone());
            outln!("FEA {label}: failed — {reason}");
            continue;
        };
        let tip = backbone_tip(s);
        let sim_tip = sim_tips.get(j).copied().unwrap_or_default();
        outln!(
            "FEA {label}: backbone tip at ({:.2}, {:.2}, {:.2}) mm; built-in simulator ({:.2}, {:.2}, {:.2}) mm",
            tip.x * 1e3,
            tip.y * 1e3,
            tip.z * 1e3,
            sim_tip[0] * 1e3,
            sim_tip[1] * 1e3,
            sim_tip[2] * 1e3
        );
        for model in Model::ALL {
            let f = softkin::fit_sample(s, model, &FitOptions::default())
                .with_context(|| format!("fitting {model} to the FEA case {id}"))?;
            fits.push((format!("FEA {label}"), model.name().to_string(), f));
        }
        for (model, f) in sim_fits {
            fits.push((
                format!("sim {label}"),
                model.name().to_string(),
                f[j].clone(),
            ));
        }
    }
    for (case, model, f) in &fits {
        rows.push((case.clone(), model.clone(), f));
    }
    if !rows.is_empty() {
        outln!("\n{}", comparison_table(&rows));
    }
    Ok(())
}
