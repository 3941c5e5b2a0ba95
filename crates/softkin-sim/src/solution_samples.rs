//! Solutions as softkin datasets: the adapter from the simulator's output onto the core's
//! [`Sample`] and [`FailedCase`], so that every front end (the CLI's `simulate` and `demo`, the
//! calibration, scripts) makes the same samples from the same solves.

use rayon::prelude::*;
use softkin::{FailedCase, Point3, Sample, Segment, Vector3};

use crate::robot::{RobotSimulator, RobotSolution};
use crate::rod::{LoadCase, SimError, Simulator, Solution};

impl Solution {
    /// This solution as the dataset sample `id` of load case `case`: the pressures and gravity
    /// of the case, the surface paths (no missing points) and the rod's centre line as the
    /// backbone (for equally spaced paths it equals their mean, paper eq. 1). No tip frame: that
    /// key is for measured poses.
    ///
    /// ```
    /// use softkin_sim::{default_design, solve, LoadCase, SolveOptions};
    /// let case = LoadCase::pressures(vec![23e3, 0.0, 0.0]);
    /// let sol = solve(&default_design(), &case, &SolveOptions::default())?;
    /// let sample = sol.to_sample("paper-1", &case);
    /// assert_eq!(sample.paths.len(), 3);
    /// assert_eq!(sample.backbone.as_ref().unwrap().last().unwrap().coords,
    ///            softkin::Vector3::from(sol.tip_position()));
    /// # Ok::<(), softkin_sim::SimError>(())
    /// ```
    pub fn to_sample(&self, id: impl Into<String>, case: &LoadCase) -> Sample {
        Sample {
            id: id.into(),
            pressure: case.pressure.clone(),
            inputs: Vec::new(),
            gravity: Vector3::from(case.gravity),
            paths: self
                .paths
                .iter()
                .map(|p| p.iter().map(|q| Some(Point3::from(*q))).collect())
                .collect(),
            backbone: Some(self.backbone.iter().map(|p| Point3::from(*p)).collect()),
            tip_frame: None,
            segments: Vec::new(),
        }
    }
}

impl RobotSolution {
    /// This solution as the robot sample `id` of load case `case` (`docs/robot.md`,
    /// robot samples): every chamber's pressure, gravity, and per segment its surface paths and centre
    /// line in the robot's base frame. No `base_frame` keys: the paths carry each segment's base
    /// section, from which the fit measures it.
    pub fn to_sample(&self, id: impl Into<String>, case: &LoadCase) -> Sample {
        let mut sample = Sample::from_segments(
            id,
            self.segments
                .iter()
                .map(|sol| {
                    let one = sol.to_sample("", case);
                    Segment {
                        paths: one.paths,
                        backbone: one.backbone,
                        tip_frame: None,
                        base_frame: None,
                    }
                })
                .collect(),
        );
        sample.pressure = case.pressure.clone();
        sample.gravity = Vector3::from(case.gravity);
        sample
    }
}

/// What a sweep of the simulator gave ([`Simulator::simulate_with`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Simulated {
    /// The samples of the solved cases, in the order of the cases.
    pub samples: Vec<Sample>,
    /// The cases not solved, or refused, with their reason, in the order of the cases.
    pub failed: Vec<FailedCase>,
    /// The samples kept although their fibres strain beyond [`crate::FIBRE_STRAIN_RANGE`]
    /// (only when allowed): id and `[min, max]` strain (over all segments of a robot).
    pub beyond_range: Vec<(String, [f64; 2])>,
}

/// One case solved into its sample, its `[min, max]` fibre strain and the strain range check.
type SolveOne<'a> = dyn Fn(&str, &LoadCase) -> Solved + Sync + 'a;

/// Solves every case with `solve` (in parallel when there is more than one) into samples, each
/// with its solution's fibre strain range `[min, max]` and its check against
/// [`crate::FIBRE_STRAIN_RANGE`]; a case beyond it is refused (listed as failed) unless
/// `allow_beyond_range`. `done` ticks once per case.
fn solve_all(
    cases: &[(String, LoadCase)],
    solve: &SolveOne<'_>,
    allow_beyond_range: bool,
    done: &(dyn Fn() + Sync),
) -> Simulated {
    let one = |(id, case): &(String, LoadCase)| -> One {
        let result = solve(id, case);
        done();
        judge(id, case, result, allow_beyond_range)
    };
    let results: Vec<One> = if cases.len() == 1 {
        cases.iter().map(one).collect()
    } else {
        cases.par_iter().map(one).collect()
    };
    gather(results)
}

/// One case's outcome: its sample (with its strain range when kept beyond the strain range), or
/// its failure.
type One = Result<(Sample, Option<[f64; 2]>), FailedCase>;

/// A solved case before it is judged: its sample, its fibre strain range and whether that lies
/// within [`crate::FIBRE_STRAIN_RANGE`]; or why it was not solved.
type Solved = Result<(Sample, [f64; 2], Result<(), SimError>), SimError>;

/// The outcome of a case solved into `result` (see [`solve_all`]).
fn judge(id: &str, case: &LoadCase, result: Solved, allow_beyond_range: bool) -> One {
    match result {
        Ok((sample, _, Ok(()))) => Ok((sample, None)),
        Ok((sample, strain, Err(_))) if allow_beyond_range => Ok((sample, Some(strain))),
        Ok((_, _, Err(e))) | Err(e) => Err(failed_case(id, case, &e)),
    }
}

/// The samples and failures of `results`, in their order.
fn gather(results: Vec<One>) -> Simulated {
    let mut out = Simulated {
        samples: Vec::with_capacity(results.len()),
        ..Simulated::default()
    };
    for r in results {
        match r {
            Ok((s, beyond)) => {
                if let Some(strain) = beyond {
                    out.beyond_range.push((s.id.clone(), strain));
                }
                out.samples.push(s);
            }
            Err(f) => out.failed.push(f),
        }
    }
    out
}

impl RobotSolution {
    /// The smallest and largest fibre strain over all segments, and `Ok` when every segment is
    /// within [`crate::FIBRE_STRAIN_RANGE`] (else the first segment beyond it, as
    /// [`SimError::Segment`]).
    fn strain_check(&self) -> ([f64; 2], Result<(), SimError>) {
        let mut range = [f64::INFINITY, f64::NEG_INFINITY];
        let mut check = Ok(());
        for (segment, sol) in self.segments.iter().enumerate() {
            range[0] = range[0].min(sol.fibre_strain[0]);
            range[1] = range[1].max(sol.fibre_strain[1]);
            if let (Ok(()), Err(e)) = (&check, sol.within_strain_range()) {
                check = Err(SimError::Segment {
                    segment,
                    source: Box::new(e),
                });
            }
        }
        (range, check)
    }
}

impl RobotSimulator {
    /// Solves every `(id, case)` as [`Simulator::simulate`] does, into robot samples (a case is
    /// refused when any segment strains beyond [`crate::FIBRE_STRAIN_RANGE`]).
    pub fn simulate(
        &self,
        cases: &[(String, LoadCase)],
        done: &(dyn Fn() + Sync),
    ) -> (Vec<Sample>, Vec<FailedCase>) {
        let out = self.simulate_with(cases, false, done);
        (out.samples, out.failed)
    }

    /// [`RobotSimulator::simulate`], keeping the cases beyond the strain range when
    /// `allow_beyond_range` (listed in [`Simulated::beyond_range`]).
    pub fn simulate_with(
        &self,
        cases: &[(String, LoadCase)],
        allow_beyond_range: bool,
        done: &(dyn Fn() + Sync),
    ) -> Simulated {
        solve_all(
            cases,
            &|id, case| {
                let sol = self.solve(case)?;
                let (strain, check) = sol.strain_check();
                Ok((sol.to_sample(id, case), strain, check))
            },
            allow_beyond_range,
            done,
        )
    }

    /// The `source` record of a robot dataset this simulator made: `kind: "simulate"`, the
    /// solver, the robot's name, and per segment its design (TOML), name and `design_hash`, the
    /// mounting (`twist_deg`, `offset` `[m]`, connector `mass` `[kg]`) and its first chamber's
    /// number across the robot; `sweep` as given.
    pub fn dataset_source(&self, sweep: serde_json::Value) -> softkin::Source {
        let robot = self.robot();
        let offsets = robot.chamber_offsets();
        let segments = robot
            .segments
            .iter()
            .zip(offsets)
            .map(|(seg, first)| softkin::SimulatedSegment {
                design_name: Some(seg.design.name.clone()),
                design_file: seg.design_file.clone(),
                design_hash: Some(seg.design.physics_hash()),
                design: Some(seg.design.to_toml_string()),
                first_chamber: Some(first as u64),
                mounting: Some(serde_json::json!({
                    "twist_deg": seg.mounting.twist.to_degrees(),
                    "offset": seg.mounting.offset,
                    "mass": seg.connector_mass,
                })),
                extra: serde_json::Map::new(),
            })
            .collect();
        softkin::Source::Simulated(softkin::SimulatedSource {
            solver: Some(format!(
                "softkin-sim {}: static Simo–Reissner rods chained by block iteration, each RK4 \
                 shooting to residual {:e}",
                env!("CARGO_PKG_VERSION"),
                self.tolerance()
            )),
            robot: Some(robot.name.clone()),
            segments: Some(segments),
            sweep: Some(sweep),
            ..softkin::SimulatedSource::default()
        })
    }
}

/// The dataset's record of case `id` that the simulator could not solve, with the reason in a
/// line (`not converged: residual 3.2e-4 after 50 iterations`, or the error's own words).
pub fn failed_case(id: impl Into<String>, case: &LoadCase, error: &SimError) -> FailedCase {
    FailedCase {
        id: id.into(),
        pressure: case.pressure.clone(),
        gravity: case.gravity,
        reason: match error {
            SimError::NotConverged {
                residual,
                iterations,
            } => format!("not converged: residual {residual:.3e} after {iterations} iterations"),
            other => other.to_string(),
        },
    }
}

impl Simulator {
    /// Solves every `(id, case)` and returns the samples of the solved cases and the failures,
    /// each in the order of `cases`, by [`Simulator::solve_sweep`]: nearby cases start from
    /// each other's solutions, and runs of cases are solved in parallel (rayon's pool) when
    /// there is more than one case (a single case runs on the calling thread, since starting a
    /// pool costs more than a solve). `done` is called once per finished case, from any thread (a progress bar's
    /// tick; `&|| {}` for none). A solution whose fibres strain beyond
    /// [`crate::FIBRE_STRAIN_RANGE`] is refused: listed as failed with
    /// [`SimError::BeyondStrainRange`]'s reason ([`Simulator::simulate_with`] can keep it).
    pub fn simulate(
        &self,
        cases: &[(String, LoadCase)],
        done: &(dyn Fn() + Sync),
    ) -> (Vec<Sample>, Vec<FailedCase>) {
        let out = self.simulate_with(cases, false, done);
        (out.samples, out.failed)
    }

    /// [`Simulator::simulate`], keeping the solutions beyond the strain range when
    /// `allow_beyond_range` (listed in [`Simulated::beyond_range`] with their strains).
    pub fn simulate_with(
        &self,
        cases: &[(String, LoadCase)],
        allow_beyond_range: bool,
        done: &(dyn Fn() + Sync),
    ) -> Simulated {
        let loads: Vec<LoadCase> = cases.iter().map(|(_, c)| c.clone()).collect();
        let solved = self.solve_sweep_with(&loads, cases.len() > 1, done);
        gather(
            cases
                .iter()
                .zip(solved)
                .map(|((id, case), sol)| {
                    let result = sol.map(|sol| {
                        let check = sol.within_strain_range();
                        (sol.to_sample(id.as_str(), case), sol.fibre_strain, check)
                    });
                    judge(id, case, result, allow_beyond_range)
                })
                .collect(),
        )
    }
}

impl Simulator {
    /// The `source` record of a dataset this simulator made (docs/formats.md): `kind: "simulate"`, the
    /// solver and its settings in words, the design (TOML), its name and `design_hash` (what
    /// `softkin calibrate` checks), and `sweep` as given (how the cases were drawn). Callers add
    /// their own keys (tip loads, what the file is for).
    pub fn dataset_source(&self, sweep: serde_json::Value) -> softkin::Source {
        let (design, options) = (self.design(), self.options());
        softkin::Source::Simulated(softkin::SimulatedSource {
            solver: Some(format!(
                "softkin-sim {}: static Simo–Reissner rod, RK4 {} steps, LM shooting to residual {:e}",
                env!("CARGO_PKG_VERSION"),
                options.steps,
                options.tolerance
            )),
            design: Some(design.to_toml_string()),
            design_name: Some(design.name.clone()),
            design_hash: Some(design.physics_hash()),
            sweep: Some(sweep),
            ..softkin::SimulatedSource::default()
        })
    }
}

/// Load cases named `prefix-0001`, `prefix-0002`, … in order (at least four digits, more when
/// there are 10 000 cases or more, so that the names sort as the cases do), one per pressure
/// set, each made into a case by `make` (gravity, tip loads).
///
/// ```
/// let cases = softkin_sim::numbered_cases("sweep", vec![vec![0.0; 3], vec![1e4; 3]],
///                                         softkin_sim::LoadCase::pressures);
/// assert_eq!(cases[1].0, "sweep-0002");
/// assert_eq!(cases[1].1.pressure, vec![1e4; 3]);
/// ```
pub fn numbered_cases(
    prefix: &str,
    pressures: Vec<Vec<f64>>,
    make: impl Fn(Vec<f64>) -> LoadCase,
) -> Vec<(String, LoadCase)> {
    let width = pressures.len().to_string().len().max(4);
    pressures
        .into_iter()
        .enumerate()
        .map(|(i, p)| (format!("{prefix}-{:0width$}", i + 1), make(p)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{default_design, SolveOptions};
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn simulate_keeps_order_and_records_failures() {
        let design = default_design();
        let opts = SolveOptions {
            max_iterations: 1,
            ..SolveOptions::default()
        };
        let sim = Simulator::new(&design, &opts).unwrap();
        // Zero load is exact from the initial (straight) guess; 250 mbar under gravity is not
        // solved in one iteration.
        let bent = LoadCase::pressures(vec![25e3, 0.0, 0.0]).with_gravity([0.0, -9.81, 0.0]);
        let cases = vec![
            ("a".to_string(), LoadCase::pressures(vec![0.0; 3])),
            ("b".to_string(), bent.clone()),
            ("c".to_string(), LoadCase::pressures(vec![0.0; 3])),
        ];
        let ticks = AtomicUsize::new(0);
        let (samples, failed) = sim.simulate(&cases, &|| {
            ticks.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(ticks.load(Ordering::Relaxed), 3);
        let ids: Vec<&str> = samples.iter().map(|s| s.id.as_str()).collect();
        assert_eq!(ids, ["a", "c"]);
        assert_eq!(failed.len(), 1);
        assert_eq!(failed[0].id, "b");
        assert_eq!(failed[0].pressure, bent.pressure);
        assert_eq!(failed[0].gravity, bent.gravity);
        assert!(
            failed[0].reason.starts_with("not converged: residual ")
                && failed[0].reason.ends_with(" iterations"),
            "{}",
            failed[0].reason
        );
    }

    #[test]
    fn a_sample_carries_the_case_and_the_solution() {
        let design = default_design();
        let sim = Simulator::new(&design, &SolveOptions::default()).unwrap();
        let case = LoadCase::pressures(vec![2e4, 1e4, 0.0]).with_gravity([0.0, -9.81, 0.0]);
        let sol = sim.solve(&case).unwrap();
        let (samples, failed) = sim.simulate(&[("one".to_string(), case.clone())], &|| {});
        assert!(failed.is_empty());
        let s = &samples[0];
        assert_eq!(s, &sol.to_sample("one", &case));
        assert_eq!(s.pressure, case.pressure);
        assert_eq!(s.gravity, Vector3::new(0.0, -9.81, 0.0));
        assert_eq!(s.paths.len(), sol.paths.len());
        for (p, q) in s.paths.iter().zip(&sol.paths) {
            assert!(p
                .iter()
                .zip(q)
                .all(|(a, b)| a.unwrap().coords == Vector3::from(*b)));
        }
        let backbone = s.backbone.as_ref().unwrap();
        assert_eq!(backbone.len(), sol.backbone.len());
        assert_eq!(backbone[0], Point3::origin());
    }

    #[test]
    fn numbered_cases_widen_past_9999() {
        let cases = numbered_cases("s", vec![Vec::new(); 10_000], LoadCase::pressures);
        assert_eq!(cases[0].0, "s-00001");
        assert_eq!(cases[9_999].0, "s-10000");
        let few = numbered_cases("s", vec![Vec::new(); 3], LoadCase::pressures);
        assert_eq!(few[2].0, "s-0003");
    }
}
