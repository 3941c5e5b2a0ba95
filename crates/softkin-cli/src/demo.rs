//! `softkin demo`: the main job end to end on the built-in simulator.

use crate::args::DemoArgs;
use crate::files::read_dataset;
use crate::files::{with_model, write_atomic};
use crate::learn::{evaluate_on, train_model};
use crate::output::outln;
use crate::plot::{error_series, loss_history, shape_plot};
use crate::simulate::run_cases;
use crate::table::{comparison_table, summary_table};
use anyhow::{bail, Context, Result};
use softkin::{fit_dataset, Dataset, FitOptions, LoadedDataset, Model, SampleFit};
use softkin_learn::TrainParams;
use softkin_plot::{render_errors, render_shape, render_training};
use softkin_sim::{default_design, LoadCase, Simulator, SolveOptions};
use std::path::Path;
use std::process::ExitCode;

/// Gravity across the actuator in the paper's second case `[m/s²]`.
const GRAVITY: [f64; 3] = [0.0, -9.81, 0.0];
/// Cases in the demo's sweep, its seed, and its pressure range per chamber `[Pa]`.
const SWEEP_CASES: usize = 200;
const SWEEP_SEED: u64 = 1;
const SWEEP_MAX: f64 = 25_000.0;
/// Held-out cases for judging the learned models, and their seed.
const HELD_OUT_CASES: usize = 50;
const HELD_OUT_SEED: u64 = 2;

pub fn run(a: &DemoArgs) -> Result<ExitCode> {
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create the output folder {}", a.output.display()))?;
    let design = default_design();
    let sim = Simulator::new(&design, &SolveOptions::default())?;
    let labels = [
        "paper-1: 230 mbar ch0, no gravity",
        "paper-2: 232 mbar ch0+1, gravity −y",
    ];
    let paper = vec![
        (
            "paper-1".to_string(),
            LoadCase::pressures(vec![23_000.0, 0.0, 0.0]),
        ),
        (
            "paper-2".to_string(),
            LoadCase::pressures(vec![23_200.0, 23_200.0, 0.0]).with_gravity(GRAVITY),
        ),
    ];
    let sweep: Vec<(String, LoadCase)> =
        softkin_sim::latin_hypercube(SWEEP_CASES, &[(0.0, SWEEP_MAX); 3], SWEEP_SEED)
            .into_iter()
            .enumerate()
            .map(|(i, p)| {
                (
                    format!("sweep-{:04}", i + 1),
                    LoadCase::pressures(p).with_gravity(GRAVITY),
                )
            })
            .collect();
    outln!(
        "softkin demo — design {:?} (built-in), simulator: static Cosserat rod\n",
        design.name
    );
    let source = |what: &str| {
        serde_json::json!({
            "kind": "simulate", "what": what, "design": design.to_toml_string(),
            "solver": "softkin-sim static Simo–Reissner rod (RK4 100 steps, LM shooting)",
            "sweep": { "kind": "latin_hypercube", "cases": SWEEP_CASES, "seed": SWEEP_SEED, "max_pressure": SWEEP_MAX },
        })
    };
    let mut outputs = Vec::new();
    let mut paper_fits: Vec<(Model, Vec<SampleFit>)> = Vec::new();
    // The simulator's own backbone tips of the paper's cases (not a model's fitted tip).
    let mut paper_tips: Vec<softkin::Vector3> = Vec::new();
    for (name, cases) in [("paper-cases", &paper), ("sweep", &sweep)] {
        let (samples, failed) = run_cases(&sim, cases);
        for f in &failed {
            eprintln!("failed: {}: {}", f.id, f.reason);
        }
        if name == "paper-cases" && !failed.is_empty() {
            bail!("the built-in simulator failed on the paper's cases (see above)");
        }
        let dataset = Dataset {
            source: source(name),
            samples,
            failed,
        };
        let path = a.output.join(format!("{name}.json"));
        write_atomic(&path, &dataset.to_json_string())?;
        outputs.push(path.clone());
        let record = serde_json::json!({ "file": path.display().to_string(), "samples": dataset.samples.len() });
        let loaded = LoadedDataset {
            dataset,
            rejected: Vec::new(),
        };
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
            let fits_path = with_model(&a.output.join(format!("fits-{name}.json")), model.name());
            write_atomic(&fits_path, &file.to_json_string())?;
            outputs.push(fits_path);
            if name == "paper-cases" {
                paper_fits.push((model, file.samples));
            } else {
                outln!("sweep of {} cases (seeded Latin hypercube, 0–250 mbar per chamber, gravity −y): {model}", loaded.dataset.samples.len());
                outln!("{}", summary_table(&file.samples));
            }
        }
        if name == "paper-cases" {
            for (s, label) in loaded.dataset.samples.iter().zip(labels) {
                let tip = s
                    .paths
                    .iter()
                    .filter_map(|p| p.last().copied().flatten())
                    .fold(softkin::Vector3::zeros(), |acc, p| acc + p.coords)
                    / s.paths.len() as f64;
                paper_tips.push(tip);
                outln!(
                    "{label}: backbone tip at ({:.2}, {:.2}, {:.2}) mm",
                    tip.x * 1e3,
                    tip.y * 1e3,
                    tip.z * 1e3
                );
            }
            let mut rows = Vec::new();
            for (j, label) in labels.iter().enumerate() {
                for (model, fits) in &paper_fits {
                    rows.push((label.to_string(), model.name().to_string(), &fits[j]));
                }
            }
            outln!("\n{}", comparison_table(&rows));
        }
    }
    if a.fea {
        fea_cases(
            a,
            &design,
            &paper,
            &labels,
            (&paper_fits, &paper_tips),
            &mut outputs,
        )?;
    }
    // Learning (paper Sec. VI): the map pressure → configuration under gravity, for PCC and the
    // spline, judged by the shape error of the predictions on held-out cases.
    let held_out: Vec<(String, LoadCase)> =
        softkin_sim::latin_hypercube(HELD_OUT_CASES, &[(0.0, SWEEP_MAX); 3], HELD_OUT_SEED)
            .into_iter()
            .enumerate()
            .map(|(i, p)| {
                (
                    format!("test-{:04}", i + 1),
                    LoadCase::pressures(p).with_gravity(GRAVITY),
                )
            })
            .collect();
    let (test_samples, test_failed) = run_cases(&sim, &held_out);
    let test = Dataset {
        source: source("held-out"),
        samples: test_samples,
        failed: test_failed,
    };
    let test_path = a.output.join("held-out.json");
    write_atomic(&test_path, &test.to_json_string())?;
    outputs.push(test_path);
    let sweep_data = read_dataset(&a.output.join("sweep.json"))?.dataset;
    let params = TrainParams {
        epochs: 600,
        patience: 100,
        seed: SWEEP_SEED,
        ..TrainParams::default()
    };
    let mut learned = Vec::new();
    let mut left_out = std::collections::HashSet::new();
    for model in [Model::Pcc, Model::Hermite] {
        let dir = a.output.join(format!("model-{model}"));
        let (trained, _) = train_model(&sweep_data, None, model, &params, &dir, &mut left_out)?;
        let e = evaluate_on(
            &trained,
            &test,
            None,
            &format!(
                "learned {model} (trained on the sweep, {} epochs)",
                trained.metadata().training.epochs_run
            ),
        )?;
        learned.push((model, e.summary.mean_deviation));
        let path = a.output.join(format!("training-{model}.png"));
        render_training(&loss_history(&dir)?, &path, (1000, 650))?;
        outputs.push(dir);
        outputs.push(path);
    }
    if let [(_, pcc), (_, hermite)] = learned.as_slice() {
        outln!(
            "learned models on held-out cases: mean deviation {:.4} mm (pcc) vs {:.4} mm (hermite)\n",
            pcc.mean * 1e3,
            hermite.mean * 1e3
        );
    }
    // Figures: the paper's two cases, and the sweep's error distributions.
    let fits_of = |name: &str| -> Vec<std::path::PathBuf> {
        Model::ALL
            .iter()
            .map(|m| with_model(&a.output.join(format!("fits-{name}.json")), m.name()))
            .collect()
    };
    for id in ["paper-1", "paper-2"] {
        let plot = shape_plot(
            &a.output.join("paper-cases.json"),
            &fits_of("paper-cases"),
            Some(id),
        )?;
        let path = a.output.join(format!("shape-{id}.png"));
        render_shape(&plot, &path, (1400, 1100))?;
        outputs.push(path);
    }
    let path = a.output.join("errors-sweep.png");
    render_errors(&error_series(&fits_of("sweep"))?, &path, (1200, 900))?;
    outputs.push(path);
    outln!("files:");
    for p in &outputs {
        outln!("  {}", display(p));
    }
    Ok(ExitCode::SUCCESS)
}

fn display(p: &Path) -> String {
    p.display().to_string()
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
    let cases: Vec<softkin_fea::LoadCase> = paper
        .iter()
        .map(|(_, c)| softkin_fea::LoadCase {
            pressure: c.pressure.clone(),
            gravity: c.gravity,
        })
        .collect();
    let mut mesh = softkin_fea::MeshSettings::from_design(design, 3);
    mesh.size = a.fea_mesh_size;
    let jobs = 2;
    let options = softkin_fea::FeaOptions {
        threads: softkin_fea::threads_per_job(jobs),
        ..softkin_fea::FeaOptions::default()
    };
    let run = softkin_fea::RunOptions {
        jobs,
        threads: softkin_fea::threads_per_job(jobs),
        shard: softkin_fea::Shard::ALL,
        retry_failed: false,
    };
    outln!(
        "FEA: the paper's two cases with CalculiX, {:.0} mm elements (minutes; resumable in {})",
        a.fea_mesh_size * 1e3,
        dir.display()
    );
    crate::fea::run_fea(&dir, design, &mesh, &options, &cases, &run)?;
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
        let tip = s
            .backbone
            .as_ref()
            .and_then(|b| b.last().copied())
            .or_else(|| softkin::Backbone::from_paths(&s.paths).tip())
            .unwrap_or_default();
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
