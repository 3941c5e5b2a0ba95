//! `softkin demo`: the main job end to end.

use crate::args::DemoArgs;
use crate::files::write_atomic;
use crate::table::comparison_table;
use anyhow::{Context, Result};
use softkin::{
    fit_sample, integrate_profile, surface_paths_along, Dataset, FitOptions, Model, Sample, Vector3,
};
use std::process::ExitCode;

/// Actuator radius of the demo shapes `[m]`.
const RADIUS: f64 = 0.0175;

/// A curvature profile: arc length `[m]` → (κ `[1/m]`, bending direction `[rad]`).
type Profile = Box<dyn Fn(f64) -> (f64, f64)>;

pub fn run(a: &DemoArgs) -> Result<ExitCode> {
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create the output folder {}", a.output.display()))?;
    // Until the built-in simulator lands, the demo uses two analytic shapes that stand for the
    // paper's cases: constant curvature between straight ends (pressure alone) and a curvature
    // that falls toward the tip in a turning bending plane (pressure plus gravity across it).
    let length = 0.1;
    let cases: Vec<(&str, Vector3, Profile)> = vec![
        (
            "constant curvature, straight ends",
            Vector3::zeros(),
            Box::new(move |s: f64| {
                let bending = s > 0.005 && s < 0.09;
                (if bending { 6.0 } else { 0.0 }, std::f64::consts::PI)
            }),
        ),
        (
            "sagging across the bending plane",
            Vector3::new(0.0, -9.81, 0.0),
            Box::new(move |s: f64| (9.0 * (1.0 - 6.0 * s), 2.6 - 9.0 * s)),
        ),
    ];
    let mut dataset = Dataset {
        source: serde_json::json!({ "kind": "synthetic", "generator": "softkin demo" }),
        ..Dataset::default()
    };
    for (j, (_, gravity, profile)) in cases.iter().enumerate() {
        let (pts, tans) = integrate_profile(length, 50, profile);
        let mut s = Sample::from_paths(
            format!("case-{}", j + 1),
            surface_paths_along(&pts, &tans, RADIUS, 3),
        );
        s.gravity = *gravity;
        dataset.samples.push(s);
    }
    let dataset_path = a.output.join("dataset.json");
    write_atomic(&dataset_path, &dataset.to_json_string())?;
    let mut rows = Vec::new();
    let mut fits = Vec::new();
    for (s, (name, _, _)) in dataset.samples.iter().zip(&cases) {
        for model in Model::ALL {
            let f = fit_sample(s, model, &FitOptions::default())
                .with_context(|| format!("fitting {model} to {}", s.id))?;
            fits.push((name.to_string(), model.name().to_string(), f));
        }
    }
    for (case, model, f) in &fits {
        rows.push((case.clone(), model.clone(), f));
    }
    println!("softkin demo — wrote {}", dataset_path.display());
    println!("{}", comparison_table(&rows));
    Ok(ExitCode::SUCCESS)
}
