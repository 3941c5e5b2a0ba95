//! A run of inverse kinematics over a list of targets, and its `softkin-ik` report.
//!
//! [`solve_targets`] solves the usable targets as one warm-started trajectory and, with a
//! [`RodCheck`], re-simulates each pressure set found with the rod model; [`IkReport`] is the
//! `softkin-ik` JSON file of the results (`softkin ik --output`, the demo's `ik-circle.json`).

use serde::{Deserialize, Serialize};
use softkin::Vector3;
use softkin_sim::{Design, LoadCase, Robot, RobotSimulator, SimError, Simulator, SolveOptions};

use crate::{IkSolution, IkTarget, InputKind, InputSpec, InverseKinematics};

/// The `format` of IK reports.
pub const IK_FORMAT: &str = "softkin-ik";

/// One target of a run: where it came from (a CSV line, an id) and the target, or why the row
/// gives none.
#[derive(Clone, Debug, PartialEq)]
pub struct IkRequest {
    /// The 1-based line of a targets file.
    pub line: Option<usize>,
    /// The row's id.
    pub id: Option<String>,
    /// The target, or what is wrong with the row.
    pub target: Result<IkTarget, String>,
}

impl IkRequest {
    /// A target with an id and no file line.
    pub fn new(id: impl Into<String>, target: IkTarget) -> IkRequest {
        IkRequest {
            line: None,
            id: Some(id.into()),
            target: Ok(target),
        }
    }
}

/// The rod model's tip (a robot's end) at the pressures found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VerifiedTip {
    /// The rod's tip `[m]`.
    pub position: [f64; 3],
    /// Its distance from the target `[m]`.
    pub position_error: f64,
    /// The angle between its tangent and the target tangent, when there is one `[rad]`.
    pub tangent_error: Option<f64>,
    /// The angle between its normal and the target normal, when there is one `[rad]`.
    #[serde(default)]
    pub normal_error: Option<f64>,
    /// The rod's tip frame, 4×4 column-major (in the robot's base frame for a robot).
    #[serde(default)]
    pub frame: Option<[f64; 16]>,
}

/// The outcome of one request: the solution (or why there is none) and its re-simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct IkOutcome {
    /// The model's solution.
    pub solution: Result<IkSolution, String>,
    /// The rod model at the solution's pressures (with a [`RodCheck`]).
    pub verified: Option<Result<VerifiedTip, String>>,
}

/// The rod model and gravity that re-simulate the pressures found: of one actuator, or of a
/// whole robot.
pub struct RodCheck {
    sim: Rod,
    /// The gravity of the re-simulation `[m/s²]`.
    pub gravity: [f64; 3],
}

enum Rod {
    One(Box<Simulator>),
    Robot(Box<RobotSimulator>),
}

impl RodCheck {
    /// The rod model of `design` under `gravity`.
    pub fn new(design: &Design, gravity: [f64; 3]) -> Result<RodCheck, SimError> {
        Ok(RodCheck {
            sim: Rod::One(Box::new(Simulator::new(design, &SolveOptions::default())?)),
            gravity,
        })
    }

    /// The rod model of a whole `robot` under `gravity` (in the robot's base frame): the
    /// pressures found are every chamber of every segment.
    pub fn robot(robot: &Robot, gravity: [f64; 3]) -> Result<RodCheck, SimError> {
        Ok(RodCheck {
            sim: Rod::Robot(Box::new(RobotSimulator::new(
                robot,
                &SolveOptions::default(),
            )?)),
            gravity,
        })
    }

    /// The rod's tip (a robot's end) at the pressures of `s`, judged against `target`; an
    /// error when the rod does not solve or its solution leaves the strain range it holds for.
    pub fn tip(&self, s: &IkSolution, target: &IkTarget) -> Result<VerifiedTip, String> {
        let case = LoadCase::pressures(s.actuation.clone()).with_gravity(self.gravity);
        let failed = |e: SimError| format!("the re-simulation failed: {e}");
        // A solution the rod model does not hold for is no truth to measure the IK against.
        let invalid = |e: SimError| format!("the re-simulation is not valid: {e}");
        let (p, frame, with_frame) = match &self.sim {
            Rod::One(sim) => {
                let sol = sim.solve(&case).map_err(failed)?;
                sol.within_strain_range().map_err(invalid)?;
                (
                    *sol.backbone.last().expect("a solution has points"),
                    sol.tip_frame,
                    false,
                )
            }
            Rod::Robot(sim) => {
                let sol = sim.solve(&case).map_err(failed)?;
                for (k, seg) in sol.segments.iter().enumerate() {
                    seg.within_strain_range()
                        .map_err(|e| format!("segment {k}: {}", invalid(e)))?;
                }
                let end = sol.segments.last().expect("a robot has segments");
                (
                    *end.backbone.last().expect("a solution has points"),
                    end.tip_frame,
                    true,
                )
            }
        };
        let column = |c: usize| Vector3::new(frame[4 * c], frame[4 * c + 1], frame[4 * c + 2]);
        let angle = |a: &Vector3, b: [f64; 3]| softkin::angle_between(a, &Vector3::from(b));
        Ok(VerifiedTip {
            position: p,
            position_error: (Vector3::from(p) - Vector3::from(target.position)).norm(),
            tangent_error: target.tangent.map(|t| angle(&column(2), t)),
            normal_error: target.normal.map(|n| angle(&column(0), n)),
            frame: with_frame.then_some(frame),
        })
    }
}

/// Solve the usable requests as one trajectory (warm-started in order), then re-simulate each
/// solution with `check`; one outcome per request, in order.
pub fn solve_targets(
    ik: &mut InverseKinematics,
    requests: &[IkRequest],
    check: Option<&RodCheck>,
) -> Vec<IkOutcome> {
    let good: Vec<IkTarget> = requests
        .iter()
        .filter_map(|r| r.target.clone().ok())
        .collect();
    let mut solved = ik.solve_path(&good).into_iter();
    requests
        .iter()
        .map(|r| {
            let solution = match &r.target {
                Ok(_) => solved
                    .next()
                    .expect("one result per usable request")
                    .map_err(|e| e.to_string()),
                Err(e) => Err(e.clone()),
            };
            let verified = match (check, &solution, &r.target) {
                (Some(c), Ok(s), Ok(t)) => Some(c.tip(s, t)),
                _ => None,
            };
            IkOutcome { solution, verified }
        })
        .collect()
}

/// How a run was set up: what the report records beside the results.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSettings {
    /// The model's name (its folder).
    pub model: String,
    /// The IK tolerance.
    pub tolerance: f64,
    /// The tangent weight of the targets `[m/rad]`.
    pub tangent_weight: f64,
    /// The gravity given for the run, if any.
    pub gravity: Option<[f64; 3]>,
    /// The design the re-simulation used (its file; none for the built-in design).
    pub verify_design: Option<String>,
    /// The normal weight of the targets `[m/rad]` (recorded when a target has a normal).
    pub normal_weight: f64,
    /// The rest given for every target ([`crate::IkOptions::rest`]), if any.
    pub rest: Option<Vec<f64>>,
    /// For a robot model: the first actuation input of each segment (segment k's pressures
    /// are inputs `first[k] .. first[k + 1]`).
    pub segment_inputs: Option<Vec<usize>>,
    /// For a robot model's re-simulation: the robot file (none: the robot the model records).
    pub verify_robot: Option<String>,
}

impl Default for IkSettings {
    /// No model name, the default tolerance and weights, nothing else.
    fn default() -> Self {
        IkSettings {
            model: String::new(),
            tolerance: crate::IkOptions::default().tolerance,
            tangent_weight: crate::DEFAULT_TANGENT_WEIGHT,
            gravity: None,
            verify_design: None,
            normal_weight: crate::DEFAULT_NORMAL_WEIGHT,
            rest: None,
            segment_inputs: None,
            verify_robot: None,
        }
    }
}

/// The `verify` record: the rod model's design (or robot) and gravity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IkVerifyRecord {
    /// The design file (none: the built-in design, or a robot).
    pub design: Option<String>,
    /// A robot model's re-simulation: the robot file, or `recorded` for the robot the model's
    /// training data record.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<String>,
    /// The gravity of the re-simulation `[m/s²]`.
    pub gravity: [f64; 3],
}

/// How many targets were reached.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct IkSummary {
    /// Rows in the run.
    pub targets: usize,
    /// Targets the model reached within the tolerance.
    pub reached: usize,
    /// Targets solved but not reached.
    pub not_reached: usize,
    /// Rows with no usable target or no solution.
    pub bad_rows: usize,
}

/// The re-simulation of one result: the rod's tip, or why there is none.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IkVerified {
    /// The rod's tip `[m]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position: Option<[f64; 3]>,
    /// Its distance from the target `[m]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_error: Option<f64>,
    /// The angle between its tangent and the target's `[°]` (null without a target tangent).
    #[serde(default, skip_serializing_if = "is_absent")]
    pub tangent_error_deg: Option<Option<f64>>,
    /// The angle between its normal and the target's `[°]` (with a target normal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal_error_deg: Option<f64>,
    /// A robot's re-simulated end frame, 4×4 column-major in the robot's base frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<[f64; 16]>,
    /// Why the rod gives no tip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
}

/// One result of a report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IkResult {
    /// The 1-based line of the targets file.
    pub line: Option<usize>,
    /// The row's id.
    pub id: Option<String>,
    /// The target position `[m]`.
    pub target: Option<[f64; 3]>,
    /// The target tangent.
    pub target_tangent: Option<[f64; 3]>,
    /// The target normal (perpendicular to the tangent, unit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_normal: Option<[f64; 3]>,
    /// The chamber pressures found `[Pa]` (a pressure model).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pressure: Option<Vec<f64>>,
    /// The inputs found (a model of other inputs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inputs: Option<Vec<f64>>,
    /// A robot's pressures (or inputs) found, segment by segment.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segment_pressure: Option<Vec<Vec<f64>>>,
    /// The model's tip there `[m]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position: Option<[f64; 3]>,
    /// The model's tip tangent there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tangent: Option<[f64; 3]>,
    /// The model's tip normal there (a robot's end, or with a target normal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<[f64; 3]>,
    /// The model's tip distance from the target `[m]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_error: Option<f64>,
    /// The angle between the model's tangent and the target's `[°]`.
    #[serde(default, skip_serializing_if = "is_absent")]
    pub tangent_error_deg: Option<Option<f64>>,
    /// The angle between the model's normal and the target's `[°]` (with a target normal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal_error_deg: Option<f64>,
    /// The residual norm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<f64>,
    /// Whether the model reached the target within the tolerance.
    pub reached: bool,
    /// The inputs at a bound of the box.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_bound: Option<Vec<String>>,
    /// Solver iterations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations: Option<usize>,
    /// Starts tried.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub starts: Option<usize>,
    /// Why the row has no solution.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// The rod model at the pressures found (`--verify`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verified: Option<IkVerified>,
}

fn is_absent(v: &Option<Option<f64>>) -> bool {
    v.is_none()
}

/// A `softkin-ik` report: the run's settings, a summary and one result per target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IkReport {
    /// `softkin-ik`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// The model's folder.
    pub model: String,
    /// The model's representation.
    pub representation: softkin::Model,
    /// The names of the actuation inputs.
    pub input_names: Vec<String>,
    /// The box searched, per input.
    pub bounds: Vec<(f64, f64)>,
    /// The IK tolerance.
    pub tolerance: f64,
    /// The targets' tangent weight `[m/rad]`.
    pub tangent_weight: f64,
    /// The targets' normal weight `[m/rad]` (when a target has a normal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal_weight: Option<f64>,
    /// A robot model's segment count.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments: Option<usize>,
    /// The rest of every solve, when given (else each target's rest is the previous solution,
    /// or zero).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rest: Option<Vec<f64>>,
    /// The gravity the pressures are for: the training gravity, unless the model takes it.
    pub gravity: Option<[f64; 3]>,
    /// The re-simulation's design and gravity.
    pub verify: Option<IkVerifyRecord>,
    /// How many targets were reached.
    pub summary: IkSummary,
    /// One result per target, in order.
    pub results: Vec<IkResult>,
}

impl IkResult {
    fn new(
        r: &IkRequest,
        o: &IkOutcome,
        spec: &InputSpec,
        segment_inputs: Option<&[usize]>,
    ) -> IkResult {
        let target = r.target.as_ref().ok();
        let checked = target.and_then(|t| t.checked().ok());
        let mut v = IkResult {
            line: r.line,
            id: r.id.clone(),
            target: target.map(|t| t.position),
            target_tangent: target.and_then(|t| t.tangent),
            target_normal: checked.and_then(|t| t.normal),
            pressure: None,
            inputs: None,
            segment_pressure: None,
            position: None,
            tangent: None,
            normal: None,
            position_error: None,
            tangent_error_deg: None,
            normal_error_deg: None,
            error: None,
            reached: false,
            at_bound: None,
            iterations: None,
            starts: None,
            failure: None,
            verified: None,
        };
        match &o.solution {
            Ok(s) => {
                if spec.kind == InputKind::Pressure {
                    v.pressure = Some(s.actuation.clone());
                } else {
                    v.inputs = Some(s.actuation.clone());
                }
                v.segment_pressure =
                    segment_inputs.map(|first| segment_shares(&s.actuation, first));
                v.position = Some(s.position);
                v.tangent = Some(s.tangent);
                if segment_inputs.is_some() || s.normal_error.is_some() {
                    v.normal = Some(s.normal);
                }
                v.position_error = Some(s.position_error);
                v.tangent_error_deg = Some(s.tangent_error.map(f64::to_degrees));
                v.normal_error_deg = s.normal_error.map(f64::to_degrees);
                v.error = Some(s.error);
                v.reached = s.reached;
                v.at_bound = Some(s.at_bound.iter().map(|&j| spec.names[j].clone()).collect());
                v.iterations = Some(s.iterations);
                v.starts = Some(s.starts);
            }
            Err(e) => v.failure = Some(e.clone()),
        }
        v.verified = o.verified.as_ref().map(IkVerified::of);
        v
    }
}

impl IkVerified {
    /// The record of a re-simulation: the rod's tip (degrees for the angles), or why none.
    fn of(t: &Result<VerifiedTip, String>) -> IkVerified {
        match t {
            Ok(t) => IkVerified {
                position: Some(t.position),
                position_error: Some(t.position_error),
                tangent_error_deg: Some(t.tangent_error.map(f64::to_degrees)),
                normal_error_deg: t.normal_error.map(f64::to_degrees),
                frame: t.frame,
                failure: None,
            },
            Err(e) => IkVerified {
                position: None,
                position_error: None,
                tangent_error_deg: None,
                normal_error_deg: None,
                frame: None,
                failure: Some(e.clone()),
            },
        }
    }
}

/// A robot's actuation split segment by segment: `first[k]` is segment k's first input, the
/// last segment's run to the end.
///
/// ```
/// let shares = softkin_learn::segment_shares(&[1.0, 2.0, 3.0, 4.0, 5.0], &[0, 2]);
/// assert_eq!(shares, vec![vec![1.0, 2.0], vec![3.0, 4.0, 5.0]]);
/// ```
pub fn segment_shares(actuation: &[f64], first: &[usize]) -> Vec<Vec<f64>> {
    first
        .iter()
        .enumerate()
        .map(|(k, &a)| {
            let b = first
                .get(k + 1)
                .copied()
                .unwrap_or(actuation.len())
                .min(actuation.len());
            actuation[a.min(b)..b].to_vec()
        })
        .collect()
}

impl IkReport {
    /// The report of a run: `requests` and their `outcomes` (from [`solve_targets`]).
    pub fn new(
        settings: &IkSettings,
        ik: &InverseKinematics,
        spec: &InputSpec,
        requests: &[IkRequest],
        outcomes: &[IkOutcome],
        check: Option<&RodCheck>,
    ) -> IkReport {
        let results: Vec<IkResult> = requests
            .iter()
            .zip(outcomes)
            .map(|(r, o)| IkResult::new(r, o, spec, settings.segment_inputs.as_deref()))
            .collect();
        let reached = outcomes
            .iter()
            .filter(|o| o.solution.as_ref().is_ok_and(|s| s.reached))
            .count();
        let bad = outcomes.iter().filter(|o| o.solution.is_err()).count();
        IkReport {
            format: IK_FORMAT.into(),
            version: 1,
            model: settings.model.clone(),
            representation: ik.representation(),
            input_names: spec.names[..spec.actuation].to_vec(),
            bounds: ik.bounds(),
            tolerance: settings.tolerance,
            tangent_weight: settings.tangent_weight,
            normal_weight: requests
                .iter()
                .any(|r| r.target.as_ref().is_ok_and(|t| t.normal.is_some()))
                .then_some(settings.normal_weight),
            segments: ik.segments(),
            rest: settings.rest.clone(),
            gravity: if spec.gravity_input {
                settings.gravity
            } else {
                spec.gravity
            },
            verify: check.map(|c| IkVerifyRecord {
                design: settings.verify_design.clone(),
                robot: settings.verify_robot.clone(),
                gravity: c.gravity,
            }),
            summary: IkSummary {
                targets: requests.len(),
                reached,
                not_reached: requests.len() - reached - bad,
                bad_rows: bad,
            },
            results,
        }
    }

    /// The report as pretty JSON text with sorted keys, ending in a newline.
    pub fn to_json_string(&self) -> String {
        let value = serde_json::to_value(self).expect("a report serialises to JSON");
        serde_json::to_string_pretty(&value).expect("JSON values print") + "\n"
    }

    /// A report read from its JSON text; an error names what is wrong.
    pub fn from_json_str(text: &str) -> Result<IkReport, String> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
        if value.get("format").and_then(|f| f.as_str()) != Some(IK_FORMAT) {
            return Err(format!(
                "not a {IK_FORMAT} file (its format field must be \"{IK_FORMAT}\")"
            ));
        }
        serde_json::from_value(value).map_err(|e| e.to_string())
    }
}
