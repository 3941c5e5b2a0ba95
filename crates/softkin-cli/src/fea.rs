//! `softkin fea` and `softkin fea collect`.

use crate::args::{FeaArgs, FeaCommand, FeaRunArgs};
use crate::files::write_atomic;
use crate::simulate::{design_pressures, load_design, vec3};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use softkin_fea::{
    cases_from_csv, collect, latin_hypercube_cases, run_campaign, threads_per_job, CalculixRunner,
    Campaign, FeaOptions, LoadCase, MeshSettings, Progress, RunOptions, RunSummary, Shard, Tools,
};
use std::path::Path;
use std::process::ExitCode;

/// Default upper end of a campaign's pressure range `[Pa]` (200 mbar: below the limit point of
/// soft silicone designs).
const CAMPAIGN_MAX_PRESSURE: f64 = 20_000.0;

pub fn run(a: &FeaArgs) -> Result<ExitCode> {
    match &a.command {
        Some(FeaCommand::Collect(c)) => {
            let dataset = collect(&c.campaign)
                .with_context(|| format!("cannot collect the campaign {}", c.campaign.display()))?;
            write_atomic(&c.output, &dataset.to_json_string())?;
            println!(
                "collected {} sample(s) and {} failed case(s) from {} → {}",
                dataset.samples.len(),
                dataset.failed.len(),
                c.campaign.display(),
                c.output.display()
            );
            for f in &dataset.failed {
                eprintln!("failed: {}: {}", f.id, f.reason);
            }
            Ok(ExitCode::SUCCESS)
        }
        None => campaign(&a.run),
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
) -> Result<RunSummary> {
    let tools = Tools::locate()?;
    let campaign = Campaign::create_or_resume(dir, design, mesh, options, cases)
        .with_context(|| format!("campaign {}", dir.display()))?;
    let runner = CalculixRunner::new(tools);
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template(
            "fea {bar:30} {pos}/{len} cases, {elapsed} elapsed, ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let progress = |p: &Progress| match p {
        Progress::Started { total, to_run } => {
            bar.set_length(*to_run as u64);
            bar.println(format!(
                "{total} case(s) in this shard, {} already finished, {to_run} to run",
                total - to_run
            ));
        }
        Progress::CaseStarted { id } => bar.set_message(format!("solving {id}")),
        Progress::CaseFinished {
            id,
            state,
            seconds,
            reason,
            ..
        } => {
            bar.inc(1);
            bar.println(match reason {
                Some(r) => format!("{id}: {state:?} after {seconds:.0} s: {r}"),
                None => format!("{id}: {state:?} in {seconds:.0} s"),
            });
        }
    };
    let summary = run_campaign(&campaign, &runner, run, &progress)?;
    bar.finish_and_clear();
    Ok(summary)
}

fn campaign(a: &FeaRunArgs) -> Result<ExitCode> {
    let Some(dir) = &a.campaign else {
        bail!("give --campaign DIR (the campaign folder), or use `softkin fea collect`");
    };
    let design = load_design(a.design.as_deref())?;
    let chambers = design.chambers.len();
    let g = vec3(&a.gravity, "--gravity")?;
    let pressures = design_pressures(&a.pressure, &design)?;
    let cases: Vec<LoadCase> = match (a.cases, &a.cases_file) {
        (Some(n), _) => {
            let max = pressures.unwrap_or_else(|| vec![CAMPAIGN_MAX_PRESSURE; chambers]);
            let ranges: Vec<(f64, f64)> = max.iter().map(|&m| (0.0, m)).collect();
            latin_hypercube_cases(n, &ranges, g, a.seed)?
        }
        (None, Some(file)) => {
            let text = std::fs::read_to_string(file)
                .with_context(|| format!("cannot read {}", file.display()))?;
            cases_from_csv(&text, &file.display().to_string(), chambers, g)?
        }
        (None, None) => match pressures {
            Some(p) => vec![LoadCase {
                pressure: p,
                gravity: g,
            }],
            None => bail!(
                "give the load: --pressure P0,P1,P2, --cases N [--seed S], or --cases-file CSV"
            ),
        },
    };
    let mut mesh = MeshSettings::from_design(&design, 3);
    if let Some(size) = a.mesh_size {
        mesh.size = size;
    }
    let options = FeaOptions {
        points: a.points,
        solve_timeout_s: a.timeout,
        threads: threads_per_job(a.jobs),
        ..FeaOptions::default()
    };
    let run = RunOptions {
        jobs: a.jobs,
        threads: threads_per_job(a.jobs),
        shard: match &a.shard {
            Some(s) => Shard::parse(s)?,
            None => Shard::ALL,
        },
    };
    let summary = run_fea(dir, &design, &mesh, &options, &cases, &run)?;
    println!(
        "{}: {} done, {} failed, {} already finished (skipped), {:.0} s; merge with `softkin fea collect --campaign {} --output DATASET`",
        dir.display(),
        summary.done,
        summary.failed,
        summary.skipped,
        summary.seconds,
        dir.display()
    );
    Ok(ExitCode::SUCCESS)
}
