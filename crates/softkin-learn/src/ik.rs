//! Inverse kinematics on a learned model: the chamber pressures (or other actuation inputs)
//! that put the predicted tip — of one actuator, or the end of a robot — at a target position,
//! optionally with a target tangent and normal (the whole end frame).
//!
//! The forward map is the network composed with the representation's tip pose
//! ([`crate::tip_pose`], [`crate::tip_frame`]); for a robot, its networks, every segment's tip
//! frame and the chain on the model's mountings. All are differentiated exactly
//! ([`Predictor::predict_raw_with_jacobian`], forward-mode through the frames), so the solver
//! needs no finite differences. The
//! solver is a bounded Levenberg–Marquardt method in the box-scaled inputs u ∈ [0, 1]ⁿ
//! (`p = lo + u·(hi − lo)`): steps are projected onto the box, and an input at a bound whose
//! gradient pushes outward is held there, so a target outside the reachable set ends at the
//! closest reachable pose (a local minimum of the error) inside the box.
//!
//! **Redundancy.** A robot has more chambers than a pose has coordinates: many pressure sets
//! reach one target. The solver returns the one closest to a reference (the *rest*,
//! [`IkOptions::rest`]; by default the previous target's solution on a trajectory, zero for a
//! first or single target, both clamped into the box): once a target is reached, steps along
//! the null space of the pose's Jacobian move the inputs toward the rest while a Gauss–Newton
//! correction keeps the pose on the target (within the tolerance), until the distance to the
//! rest stops falling. Distances are measured in the box-scaled inputs (each input over its
//! range); the solution is a local minimum of that distance over the reached set.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use crate::ik_forward::{Forward, Pose, RobotForward, POSE_ROWS};
use crate::{LearnError, RobotModel, TrainedModel};
use softkin::Model;

/// Default weight of the tangent error against the position error `[m/rad]`: 1° of tangent
/// counts as 0.17 mm.
pub const DEFAULT_TANGENT_WEIGHT: f64 = 0.01;

/// Default weight of the normal error against the position error `[m/rad]`, as for the
/// tangent.
pub const DEFAULT_NORMAL_WEIGHT: f64 = 0.01;

/// The largest angle `[°]` by which a target normal may miss being perpendicular to the target
/// tangent (it is then made perpendicular); beyond it the target is refused.
pub const NORMAL_SLACK_DEG: f64 = 1.0;

/// The most starting points of one cold solve ([`IkOptions::starts`]).
pub const MAX_STARTS: usize = 10_000;
/// The most iterations of one solve ([`IkOptions::max_iterations`]).
pub const MAX_ITERATIONS: usize = 100_000;

/// Where the tip should be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkTarget {
    /// Tip position in the base frame `[m]`.
    pub position: [f64; 3],
    /// Tip tangent (any non-zero length; normalised), or none to leave it free.
    pub tangent: Option<[f64; 3]>,
    /// Weight of the tangent error `[m/rad]` (the residual is `w·(t − t*)`, about `w` times the
    /// angle between the tangents).
    pub tangent_weight: f64,
    /// Tip normal (with a tangent only: the whole tip frame; normalised and made perpendicular
    /// to the tangent), or none to leave the twist free.
    pub normal: Option<[f64; 3]>,
    /// Weight of the normal error `[m/rad]`, as for the tangent.
    pub normal_weight: f64,
}

impl IkTarget {
    /// A target tip position `[m]`, the tangent free.
    pub fn position(position: [f64; 3]) -> IkTarget {
        IkTarget {
            position,
            tangent: None,
            tangent_weight: DEFAULT_TANGENT_WEIGHT,
            normal: None,
            normal_weight: DEFAULT_NORMAL_WEIGHT,
        }
    }

    /// The target with a tip normal and its weight `[m/rad]` (needs a tangent: the two give
    /// the whole tip frame).
    pub fn with_normal(self, normal: [f64; 3], weight: f64) -> IkTarget {
        IkTarget {
            normal: Some(normal),
            normal_weight: weight,
            ..self
        }
    }

    /// The target with a tip tangent and its weight `[m/rad]`.
    pub fn with_tangent(self, tangent: [f64; 3], weight: f64) -> IkTarget {
        IkTarget {
            tangent: Some(tangent),
            tangent_weight: weight,
            ..self
        }
    }

    /// The target with the tangent normalised and the normal made a unit vector perpendicular
    /// to it; errors for a position, tangent or normal that is not finite, a position beyond
    /// [`softkin::MAX_COORDINATE`] of the base, a tangent or normal of zero length, a
    /// normal without a tangent or more than [`NORMAL_SLACK_DEG`] from perpendicular to it, or a
    /// weight that is not finite and positive.
    pub(crate) fn checked(&self) -> Result<IkTarget, LearnError> {
        let bad = |m: String| Err(LearnError::InvalidTarget(m));
        if !self.position.iter().all(|v| v.is_finite()) {
            return bad(format!(
                "the target position {:?} is not finite",
                self.position
            ));
        }
        if self
            .position
            .iter()
            .any(|v| v.abs() > softkin::MAX_COORDINATE)
        {
            return bad(format!(
                "the target position {:?} m lies beyond {} m of the base: no soft actuator or \
                 robot reaches there (is it in millimetres? give metres, or a unit: 95mm)",
                self.position,
                softkin::MAX_COORDINATE
            ));
        }
        let Some(t) = self.tangent else {
            if let Some(n) = self.normal {
                return bad(format!(
                    "the target normal {n:?} needs a target tangent (the two give the tip frame)"
                ));
            }
            return Ok(*self);
        };
        let norm = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
        if !(norm.is_finite() && norm > 1e-12) {
            return bad(format!(
                "the target tangent {t:?} has no direction (zero length or not finite)"
            ));
        }
        if !(self.tangent_weight.is_finite() && self.tangent_weight > 0.0) {
            return bad(format!(
                "the tangent weight {} must be a positive number of metres per radian",
                self.tangent_weight
            ));
        }
        let t = t.map(|v| v / norm);
        let normal = self
            .normal
            .map(|n| normal_for(n, t, self.normal_weight))
            .transpose()?;
        Ok(IkTarget {
            tangent: Some(t),
            normal,
            ..*self
        })
    }
}

/// The target normal `n` as a unit vector perpendicular to the unit tangent `t`.
fn normal_for(n: [f64; 3], t: [f64; 3], weight: f64) -> Result<[f64; 3], LearnError> {
    let bad = |m: String| Err(LearnError::InvalidTarget(m));
    let norm = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if !(norm.is_finite() && norm > 1e-12) {
        return bad(format!(
            "the target normal {n:?} has no direction (zero length or not finite)"
        ));
    }
    if !(weight.is_finite() && weight > 0.0) {
        return bad(format!(
            "the normal weight {weight} must be a positive number of metres per radian"
        ));
    }
    let along = (n[0] * t[0] + n[1] * t[1] + n[2] * t[2]) / norm;
    if along.abs() > NORMAL_SLACK_DEG.to_radians().sin() {
        return bad(format!(
            "the target normal {n:?} is {:.2}° from perpendicular to the tangent {t:?} (at \
             most {NORMAL_SLACK_DEG}°): a tip normal is perpendicular to the tip tangent",
            along.abs().asin().to_degrees()
        ));
    }
    let p = [0, 1, 2].map(|r| n[r] / norm - along * t[r]);
    let pn = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    Ok(p.map(|v| v / pn))
}

/// How the solver runs.
#[derive(Clone, Debug, PartialEq)]
pub struct IkOptions {
    /// A target counts as reached when the error (position error, and the weighted tangent
    /// error with a tangent target, combined as a Euclidean norm) is at most this `[m]`.
    pub tolerance: f64,
    /// Starting points of a cold solve: the box's centre, then points of a Halton sequence in
    /// the inner 10–90 % of the box. The first start that reaches the target ends a cold solve.
    pub starts: usize,
    /// Levenberg–Marquardt iterations per start.
    pub max_iterations: usize,
    /// The box per actuation input `(min, max)` (Pa for pressures); `None` for the model's
    /// training range. A box must lie inside the training range, widened by 2 % of its width
    /// at each end as for the out-of-range warnings (the model is not valid beyond); equal
    /// bounds fix an input.
    pub bounds: Option<Vec<(f64, f64)>>,
    /// Gravity in the base frame `[m/s²]` for a model that takes gravity as an input (needed
    /// then; ignored otherwise, the model being valid for its training gravity only).
    pub gravity: Option<[f64; 3]>,
    /// The reference actuation a redundant solve stays closest to (clamped into the box), for
    /// every target; `None`: the previous target's solution on a trajectory, zero for the first
    /// (see the module documentation).
    pub rest: Option<Vec<f64>>,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            tolerance: 1e-6,
            starts: 8,
            max_iterations: 100,
            bounds: None,
            gravity: None,
            rest: None,
        }
    }
}

/// What the solver found for one target.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct IkSolution {
    /// The actuation found: chamber pressures `[Pa]` (or the model's other inputs).
    pub actuation: Vec<f64>,
    /// The model's tip position at that actuation `[m]`.
    pub position: [f64; 3],
    /// The model's unit tip tangent there.
    pub tangent: [f64; 3],
    /// The model's unit tip normal there (of the frame a [`softkin::Chain`] gives).
    pub normal: [f64; 3],
    /// Distance from the target position `[m]`.
    pub position_error: f64,
    /// Angle between the tip tangent and the target tangent `[rad]`; `None` without a tangent
    /// target.
    pub tangent_error: Option<f64>,
    /// Angle between the tip normal and the target normal `[rad]`; `None` without a normal
    /// target.
    pub normal_error: Option<f64>,
    /// The error compared with the tolerance `[m]`: the position error, combined with
    /// `weight·|t − t*|` for a tangent target and `weight·|n − n*|` for a normal target.
    pub error: f64,
    /// Whether the error is within the tolerance. When not, the solution is the closest
    /// reachable pose found (inside the box).
    pub reached: bool,
    /// The inputs that end on a bound of the box, by index (an input whose bounds are equal
    /// is fixed and not listed).
    pub at_bound: Vec<usize>,
    /// Levenberg–Marquardt steps taken (accepted), summed over the starts tried.
    pub iterations: usize,
    /// Starting points tried.
    pub starts: usize,
}

/// The inverse-kinematics solver of a trained model or a robot model, with its buffers: build
/// once, solve many targets (see [`InverseKinematics::solve`] and
/// [`InverseKinematics::solve_path`]).
///
/// ```no_run
/// # fn main() -> Result<(), softkin_learn::LearnError> {
/// use softkin_learn::{IkOptions, IkTarget, InverseKinematics, TrainedModel};
/// let model = TrainedModel::load(std::path::Path::new("model-hermite"))?;
/// let mut ik = InverseKinematics::new(&model, &IkOptions::default())?;
/// let found = ik.solve(&IkTarget::position([0.002, 0.0, 0.1]), None)?;
/// println!("pressures {:?} Pa, reached: {}", found.actuation, found.reached);
/// # Ok(()) }
/// ```
#[derive(Clone, Debug)]
pub struct InverseKinematics {
    forward: Forward,
    model: Model,
    segments: Option<usize>,
    tolerance: f64,
    starts: usize,
    max_iterations: usize,
    lower: Vec<f64>,
    width: Vec<f64>,
    /// The reference actuation of [`IkOptions::rest`].
    rest: Option<Vec<f64>>,
    /// The full input vector: actuation, then gravity when the model takes it.
    inputs: Vec<f64>,
    /// The pose's Jacobian, [`POSE_ROWS`] × inputs.
    pose_jacobian: Vec<f64>,
}

/// The residual and its Jacobian with respect to the box-scaled inputs at one point.
struct Evaluation {
    residual: [f64; POSE_ROWS],
    rows: usize,
    /// `jacobian[r * n + j]`.
    jacobian: Vec<f64>,
    pose: Pose,
}

impl Evaluation {
    fn new(n: usize) -> Evaluation {
        Evaluation {
            residual: [0.0; POSE_ROWS],
            rows: 3,
            jacobian: vec![0.0; POSE_ROWS * n],
            pose: Pose::default(),
        }
    }

    fn cost(&self) -> f64 {
        self.residual[..self.rows].iter().map(|r| r * r).sum()
    }
}

/// The options' checks shared by both kinds of model.
fn check_options(options: &IkOptions) -> Result<(), LearnError> {
    let bad = |m: String| Err(LearnError::InvalidTarget(m));
    if !(options.tolerance.is_finite() && options.tolerance > 0.0) {
        return bad(format!(
            "the tolerance {} must be a positive length in metres",
            options.tolerance
        ));
    }
    if options.starts == 0 || options.max_iterations == 0 {
        return bad("at least one start and one iteration are needed".into());
    }
    if options.starts > MAX_STARTS || options.max_iterations > MAX_ITERATIONS {
        return bad(format!(
            "{} starts and {} iterations asked; at most {MAX_STARTS} starts and \
             {MAX_ITERATIONS} iterations (a target that needs more is out of reach)",
            options.starts, options.max_iterations
        ));
    }
    Ok(())
}

/// The full input vector of a model taking `spec`'s inputs: zeros, then gravity where the
/// model takes it (needed then).
fn input_vector(spec: &crate::InputSpec, options: &IkOptions) -> Result<Vec<f64>, LearnError> {
    let mut inputs = vec![0.0; spec.len()];
    if spec.gravity_input {
        let Some(g) = options.gravity else {
            return Err(LearnError::InvalidTarget(
                "the model takes gravity as an input: give the gravity".into(),
            ));
        };
        if !g.iter().all(|v| v.is_finite()) {
            return Err(LearnError::InvalidTarget(format!(
                "the gravity {g:?} is not finite"
            )));
        }
        inputs[spec.actuation..].copy_from_slice(&g);
    }
    Ok(inputs)
}

impl InverseKinematics {
    /// The solver of `model` under `options`. Errors for a plain-regression model, a model
    /// that records no training range (version 1) when no bounds are given, bounds of the wrong
    /// count, not finite, empty or outside the training range, a gravity-input model without
    /// gravity, a rest of the wrong count or not finite, and a tolerance that is not positive
    /// or no starts.
    pub fn new(model: &TrainedModel, options: &IkOptions) -> Result<InverseKinematics, LearnError> {
        let representation = model.representation().ok_or(LearnError::NoRepresentation)?;
        check_options(options)?;
        let spec = model.input_spec();
        let (lower, upper) = box_of(
            spec,
            &model.metadata().normalisation,
            options.bounds.as_deref(),
        )?;
        let inputs = input_vector(spec, options)?;
        let predictor = model.predictor();
        let net_jacobian = vec![0.0; predictor.input_len() * predictor.output_len()];
        let forward = Forward::Actuator {
            predictor: Box::new(predictor),
            model: representation,
            net_jacobian,
        };
        InverseKinematics::build(forward, representation, None, options, lower, upper, inputs)
    }

    /// The solver of a robot model: every chamber of every segment at once, the end pose
    /// through the chain of the predicted segments on the model's mean mountings (the base at
    /// the identity). Errors as [`InverseKinematics::new`].
    pub fn of_robot(
        model: &RobotModel,
        options: &IkOptions,
    ) -> Result<InverseKinematics, LearnError> {
        check_options(options)?;
        let spec = model.input_spec();
        let meta = model.metadata();
        let (lower, upper) = box_of(
            spec,
            &model.networks()[0].metadata().normalisation,
            options.bounds.as_deref(),
        )?;
        let inputs = input_vector(spec, options)?;
        let forward = Forward::Robot(Box::new(RobotForward::new(
            model.predictors(),
            meta.representation,
            meta.segments,
            model.mountings(),
        )));
        InverseKinematics::build(
            forward,
            meta.representation,
            Some(meta.segments),
            options,
            lower,
            upper,
            inputs,
        )
    }

    fn build(
        forward: Forward,
        model: Model,
        segments: Option<usize>,
        options: &IkOptions,
        lower: Vec<f64>,
        upper: Vec<f64>,
        inputs: Vec<f64>,
    ) -> Result<InverseKinematics, LearnError> {
        let n_in = forward.input_len();
        let mut ik = InverseKinematics {
            forward,
            model,
            segments,
            tolerance: options.tolerance,
            starts: options.starts,
            max_iterations: options.max_iterations,
            width: upper.iter().zip(&lower).map(|(h, l)| h - l).collect(),
            lower,
            rest: None,
            inputs,
            pose_jacobian: vec![0.0; POSE_ROWS * n_in],
        };
        if let Some(rest) = &options.rest {
            ik.scaled(rest).map_err(|_| {
                LearnError::InvalidTarget(format!(
                    "the rest {rest:?} is not {} finite numbers (one per actuation input)",
                    ik.lower.len()
                ))
            })?;
            ik.rest = Some(rest.clone());
        }
        Ok(ik)
    }

    /// The representation whose tip (or every segment's) is placed.
    pub fn representation(&self) -> Model {
        self.model
    }

    /// The number of segments of a robot model's solver; `None` for one actuator.
    pub fn segments(&self) -> Option<usize> {
        self.segments
    }

    /// The box per actuation input, `(min, max)`.
    pub fn bounds(&self) -> Vec<(f64, f64)> {
        self.lower
            .iter()
            .zip(&self.width)
            .map(|(&l, &w)| (l, l + w))
            .collect()
    }

    /// The model's tip (a robot's end) position and tangent at `actuation` (a forward
    /// evaluation).
    pub fn tip(&mut self, actuation: &[f64]) -> Result<([f64; 3], [f64; 3]), LearnError> {
        let pose = self.pose_at(actuation)?;
        Ok((pose.position, pose.tangent))
    }

    /// The model's tip (a robot's end) frame at `actuation`: columns normal, binormal, tangent
    /// and position, as a 4×4 column-major matrix (the layout of softkin's files).
    pub fn tip_frame(&mut self, actuation: &[f64]) -> Result<[f64; 16], LearnError> {
        let pose = self.pose_at(actuation)?;
        Ok(column_major(&pose))
    }

    fn pose_at(&mut self, actuation: &[f64]) -> Result<Pose, LearnError> {
        let n = self.lower.len();
        if actuation.len() != n {
            return Err(LearnError::InvalidTarget(format!(
                "{} actuation values given; the model takes {n}",
                actuation.len()
            )));
        }
        self.inputs[..n].copy_from_slice(actuation);
        self.forward.pose(&self.inputs)
    }

    /// Solve for one target. With `warm` (a previous solution's actuation, clamped into the box)
    /// one start from there; without, a cold solve over the starts of [`IkOptions::starts`],
    /// ending at the first that reaches the target (else the closest of them). A redundant
    /// solve then moves toward the rest ([`IkOptions::rest`], else `warm`, else zero).
    pub fn solve(
        &mut self,
        target: &IkTarget,
        warm: Option<&[f64]>,
    ) -> Result<IkSolution, LearnError> {
        let target = target.checked()?;
        let found = match warm {
            Some(w) => {
                let u = self.scaled(w)?;
                self.warm_run(&target, u)?
            }
            None => self.cold(&target, None)?,
        };
        let rest = self.rest_for(warm)?;
        self.toward_rest(&target, found, &rest)
    }

    /// Solve a trajectory: the first target cold, each next one warm-started from the previous
    /// solution; when the warm start does not reach its target, a cold solve follows and, of the
    /// starts that reach it, the one closest to the previous actuation is taken (the pressures
    /// change smoothly where the path does). A redundant solve then moves toward the rest
    /// ([`IkOptions::rest`], else the previous solution). A bad target gives its error in its
    /// place; the others are still solved (the next one warm-started from the last solution).
    pub fn solve_path(&mut self, targets: &[IkTarget]) -> Vec<Result<IkSolution, LearnError>> {
        let mut previous: Option<Vec<f64>> = None;
        let mut out = Vec::with_capacity(targets.len());
        for target in targets {
            let found = target.checked().and_then(|t| {
                let found = self.path_step(&t, previous.as_deref())?;
                let rest = self.rest_for(previous.as_deref())?;
                self.toward_rest(&t, found, &rest)
            });
            // A bad target leaves the previous solution as the next warm start.
            if let Ok(s) = &found {
                previous = Some(s.actuation.clone());
            }
            out.push(found);
        }
        out
    }

    /// One target of a trajectory, before the move toward the rest.
    fn path_step(
        &mut self,
        t: &IkTarget,
        previous: Option<&[f64]>,
    ) -> Result<IkSolution, LearnError> {
        let Some(p) = previous else {
            return self.cold(t, None);
        };
        let u = self.scaled(p)?;
        let warm = self.warm_run(t, u)?;
        if warm.reached {
            return Ok(warm);
        }
        let cold = self.cold(t, Some(p))?;
        let (iterations, starts) = (cold.iterations + warm.iterations, cold.starts + 1);
        let best = if cold.reached || cold.error < warm.error {
            cold
        } else {
            warm
        };
        Ok(IkSolution {
            iterations,
            starts,
            ..best
        })
    }

    /// The box-scaled rest of a solve: the options' rest, else `previous`, else zero.
    fn rest_for(&self, previous: Option<&[f64]>) -> Result<Vec<f64>, LearnError> {
        match (&self.rest, previous) {
            (Some(r), _) => self.scaled(r),
            (None, Some(p)) => self.scaled(p),
            (None, None) => self.scaled(&vec![0.0; self.lower.len()]),
        }
    }

    /// Box-scaled coordinates of an actuation, clamped into [0, 1].
    fn scaled(&self, actuation: &[f64]) -> Result<Vec<f64>, LearnError> {
        if actuation.len() != self.lower.len() || !actuation.iter().all(|v| v.is_finite()) {
            return Err(LearnError::InvalidTarget(format!(
                "the warm start {actuation:?} is not {} finite numbers",
                self.lower.len()
            )));
        }
        Ok(actuation
            .iter()
            .zip(self.lower.iter().zip(&self.width))
            .map(|(&p, (&l, &w))| {
                if w > 0.0 {
                    ((p - l) / w).clamp(0.0, 1.0)
                } else {
                    0.0
                }
            })
            .collect())
    }

    /// A cold solve from the starts; with `prefer`, every start is run and, of those reaching
    /// the target, the one closest (box-scaled) to `prefer` is taken.
    fn cold(
        &mut self,
        target: &IkTarget,
        prefer: Option<&[f64]>,
    ) -> Result<IkSolution, LearnError> {
        let n = self.lower.len();
        let prefer = prefer.map(|p| self.scaled(p)).transpose()?;
        let mut best: Option<(IkSolution, f64)> = None;
        let (mut iterations, mut starts) = (0, 0);
        let mut failed = None;
        for k in 0..self.starts {
            let u0: Vec<f64> = (0..n)
                .map(|j| {
                    if k == 0 {
                        0.5
                    } else {
                        0.1 + 0.8 * halton(k, nth_prime(j))
                    }
                })
                .collect();
            starts += 1;
            // A start where the model cannot be evaluated (its outputs do not decode) is
            // skipped; the others still run.
            let found = match self.run(target, u0, 0) {
                Ok(found) => found,
                Err(e) => {
                    failed = Some(e);
                    continue;
                }
            };
            iterations += found.iterations;
            // Rank: reached before not; among reached, closeness to `prefer`; else the error.
            let rank = match (&prefer, found.reached) {
                (Some(p), true) => self
                    .scaled(&found.actuation)?
                    .iter()
                    .zip(p)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum(),
                (None, true) => 0.0,
                (_, false) => f64::INFINITY,
            };
            let better = match &best {
                None => true,
                Some((b, r)) => {
                    rank < *r || (rank == *r && !found.reached && found.error < b.error)
                }
            };
            if better {
                best = Some((found, rank));
            }
            if prefer.is_none() && best.as_ref().is_some_and(|(b, _)| b.reached) {
                break;
            }
        }
        let Some((best, _)) = best else {
            return Err(failed.expect("a start either solves or fails"));
        };
        Ok(IkSolution {
            iterations,
            starts,
            ..best
        })
    }

    /// The residual and its Jacobian in the box-scaled inputs at `u`.
    fn evaluate(
        &mut self,
        target: &IkTarget,
        u: &[f64],
        e: &mut Evaluation,
    ) -> Result<(), LearnError> {
        let n = u.len();
        for j in 0..n {
            self.inputs[j] = self.lower[j] + u[j] * self.width[j];
        }
        let n_in = self.inputs.len();
        e.pose = self.forward.pose_with_jacobian(
            &self.inputs,
            target.normal.is_some(),
            &mut self.pose_jacobian,
        )?;
        let mut rows = 0;
        let mut row = |pose_row: usize, value: f64, goal: f64, weight: f64| {
            e.residual[rows] = weight * (value - goal);
            let d = &self.pose_jacobian[pose_row * n_in..pose_row * n_in + n_in];
            for j in 0..n {
                e.jacobian[rows * n + j] = weight * d[j] * self.width[j];
            }
            rows += 1;
        };
        for r in 0..3 {
            row(r, e.pose.position[r], target.position[r], 1.0);
        }
        if let Some(t) = target.tangent {
            for r in 0..3 {
                row(3 + r, e.pose.tangent[r], t[r], target.tangent_weight);
            }
        }
        if let Some(nt) = target.normal {
            for r in 0..3 {
                row(6 + r, e.pose.normal[r], nt[r], target.normal_weight);
            }
        }
        e.rows = rows;
        Ok(())
    }

    /// A warm start from `u` (box-scaled): for a redundant target, minimum-norm Gauss–Newton
    /// steps first (the least change of the inputs that reaches the target, to first order —
    /// what a trajectory warm-started from its previous solution wants); when they do not reach
    /// it, and for a target of as many rows as inputs, a Levenberg–Marquardt run.
    fn warm_run(&mut self, target: &IkTarget, u: Vec<f64>) -> Result<IkSolution, LearnError> {
        let rows = 3 + 3 * target.tangent.is_some() as usize + 3 * target.normal.is_some() as usize;
        let free_inputs = self.width.iter().filter(|&&w| w > 0.0).count();
        if free_inputs > rows {
            let mut moved = u.clone();
            let mut e = Evaluation::new(u.len());
            if let Some(steps) = self.project(target, &mut moved, &mut e) {
                return self.solution(target, &moved, &e, steps, 1);
            }
        }
        self.run(target, u, 1)
    }

    /// One bounded Levenberg–Marquardt run from `u` (box-scaled). `starts` is recorded in the
    /// solution (1 for a warm start, 0 when the cold solve counts).
    fn run(
        &mut self,
        target: &IkTarget,
        mut u: Vec<f64>,
        starts: usize,
    ) -> Result<IkSolution, LearnError> {
        let n = u.len();
        let (mut here, mut trial) = (Evaluation::new(n), Evaluation::new(n));
        self.evaluate(target, &u, &mut here)?;
        let mut cost = here.cost();
        let mut lambda = 1e-3;
        let mut iterations = 0;
        let mut normal = vec![0.0; n * n];
        let mut gradient = vec![0.0; n];
        let mut step = vec![0.0; n];
        let mut free = vec![true; n];
        let mut candidate = vec![0.0; n];
        let mut work = StepWork::new(n);
        let tol2 = self.tolerance * self.tolerance;
        while iterations < self.max_iterations && cost > tol2 {
            normal_equations(&here, n, &mut normal, &mut gradient);
            // Inputs at a bound whose descent direction leaves the box are held there.
            for j in 0..n {
                free[j] = self.width[j] > 0.0
                    && !((u[j] <= 0.0 && gradient[j] > 0.0) || (u[j] >= 1.0 && gradient[j] < 0.0));
            }
            let projected: f64 = (0..n)
                .filter(|&j| free[j])
                .map(|j| gradient[j].powi(2))
                .sum();
            // Stationary when the projected gradient is at rounding level of |J|·|r| (|J|² is
            // the trace of JᵀJ).
            let trace: f64 = (0..n).map(|j| normal[j * n + j]).sum();
            if projected.sqrt() <= 1e-13 * (trace * cost).sqrt() || !free.iter().any(|&f| f) {
                break; // stationary in the box: the closest reachable pose
            }
            let mut improved = false;
            while lambda < 1e16 {
                if !damped_step((&normal, &gradient), &free, lambda, &mut work, &mut step) {
                    lambda *= 10.0;
                    continue;
                }
                for j in 0..n {
                    candidate[j] = (u[j] + step[j]).clamp(0.0, 1.0);
                }
                // A trial point where the outputs do not decode is a rejected step.
                let c = match self.evaluate(target, &candidate, &mut trial) {
                    Ok(()) => trial.cost(),
                    Err(_) => f64::INFINITY,
                };
                if c < cost {
                    let moved: f64 = candidate.iter().zip(&u).map(|(a, b)| (a - b).abs()).sum();
                    std::mem::swap(&mut here, &mut trial);
                    u.copy_from_slice(&candidate);
                    let relative = (cost - c) / cost;
                    cost = c;
                    lambda = (lambda * 0.2).max(1e-12);
                    improved = relative > 1e-14 || moved > 1e-15;
                    iterations += 1;
                    break;
                }
                lambda *= 8.0;
            }
            if !improved {
                break;
            }
        }
        self.solution(target, &u, &here, iterations, starts)
    }

    fn solution(
        &mut self,
        target: &IkTarget,
        u: &[f64],
        e: &Evaluation,
        iterations: usize,
        starts: usize,
    ) -> Result<IkSolution, LearnError> {
        let position_error = e.residual[..3].iter().map(|r| r * r).sum::<f64>().sqrt();
        let angle = |a: [f64; 3], b: [f64; 3]| {
            softkin::angle_between(&softkin::Vector3::from(a), &softkin::Vector3::from(b))
        };
        let actuation: Vec<f64> = u
            .iter()
            .zip(self.lower.iter().zip(&self.width))
            .map(|(&u, (&l, &w))| l + u * w)
            .collect();
        // The evaluation has the normal only with a normal target.
        let normal = if target.normal.is_some() {
            e.pose.normal
        } else {
            self.pose_at(&actuation)?.normal
        };
        let error = e.cost().sqrt();
        Ok(IkSolution {
            actuation,
            position: e.pose.position,
            tangent: e.pose.tangent,
            normal,
            position_error,
            tangent_error: target.tangent.map(|t| angle(t, e.pose.tangent)),
            normal_error: target.normal.map(|n| angle(n, normal)),
            error,
            reached: error <= self.tolerance,
            at_bound: (0..u.len())
                .filter(|&j| self.width[j] > 0.0 && (u[j] <= 0.0 || u[j] >= 1.0))
                .collect(),
            iterations,
            starts,
        })
    }

    /// A reached solution moved toward the box-scaled `rest` along the reached set (module
    /// documentation, "Redundancy"): each step goes the null-space part of the way to the rest
    /// (`(I − J⁺J)(rest − u)`, inputs at a bound that it would push out held), then back onto
    /// the target by Gauss–Newton corrections `−J⁺r`; a step is halved until the target is
    /// reached again and the distance to the rest falls. Unchanged when the solution is not
    /// reached or there are no more free inputs than residual rows.
    fn toward_rest(
        &mut self,
        target: &IkTarget,
        found: IkSolution,
        rest: &[f64],
    ) -> Result<IkSolution, LearnError> {
        let n = self.lower.len();
        let free_inputs = self.width.iter().filter(|&&w| w > 0.0).count();
        let mut e = Evaluation::new(n);
        let mut u = self.scaled(&found.actuation)?;
        self.evaluate(target, &u, &mut e)?;
        if !found.reached || free_inputs <= e.rows {
            return Ok(found);
        }
        let distance =
            |u: &[f64]| -> f64 { u.iter().zip(rest).map(|(a, b)| (a - b).powi(2)).sum() };
        let mut here = distance(&u);
        let mut trial = Evaluation::new(n);
        let mut candidate = vec![0.0; n];
        let (mut step, mut null) = (vec![0.0; n], vec![0.0; n]);
        let (mut iterations, mut alpha) = (0, 1.0f64);
        for _ in 0..REST_ITERATIONS {
            if !null_step(&e, &u, rest, &self.width, (&mut step, &mut null)) {
                break;
            }
            // Stationary: the part of the way to the rest along the reached set is below
            // REST_STATIONARY of it (a full step would shorten the distance by its square,
            // 1e-4 of it), or below 1e-6 of the box.
            let along = null.iter().map(|v| v * v).sum::<f64>().sqrt();
            if along <= REST_STATIONARY * here.sqrt() || along < 1e-6 {
                break;
            }
            // No further than the first bound met (it is then held at the next step).
            let to_bound = (0..n)
                .filter(|&j| null[j] != 0.0)
                .map(|j| {
                    if null[j] > 0.0 {
                        (1.0 - u[j]) / null[j]
                    } else {
                        -u[j] / null[j]
                    }
                })
                .fold(1.0f64, f64::min);
            let mut accepted = false;
            let mut alpha_try = alpha.min(to_bound);
            while alpha_try > 1e-4 * to_bound.min(1.0) {
                for j in 0..n {
                    candidate[j] = (u[j] + alpha_try * null[j]).clamp(0.0, 1.0);
                }
                let d = self.project(target, &mut candidate, &mut trial).is_some()
                    && distance(&candidate) < here * (1.0 - 1e-12);
                if d {
                    std::mem::swap(&mut e, &mut trial);
                    u.copy_from_slice(&candidate);
                    here = distance(&u);
                    iterations += 1;
                    accepted = true;
                    // A step cut short by a bound says nothing of the step length that works.
                    if alpha_try < to_bound {
                        alpha = (2.0 * alpha_try).min(1.0);
                    }
                    break;
                }
                alpha_try *= 0.5;
            }
            if !accepted {
                break;
            }
        }
        if iterations == 0 {
            return Ok(found);
        }
        self.solution(target, &u, &e, found.iterations + iterations, found.starts)
    }

    /// `u` moved onto the target by up to [`PROJECTION_STEPS`] minimum-norm Gauss–Newton steps
    /// (`u ← u − J⁺r`, clamped into the box): the corrections taken when it ends within the
    /// tolerance, with its evaluation in `e`; `None` when it does not.
    fn project(&mut self, target: &IkTarget, u: &mut [f64], e: &mut Evaluation) -> Option<usize> {
        let n = u.len();
        // Onto the target well inside the tolerance, so that the distances compared are those
        // of points on the reached set, not of its tolerance band.
        let tol2 = self.tolerance * self.tolerance;
        let close = 1e-4 * tol2;
        let mut correction = vec![0.0; n];
        for k in 0..=PROJECTION_STEPS {
            if self.evaluate(target, u, e).is_err() {
                return None;
            }
            if e.cost() <= close || (k == PROJECTION_STEPS && e.cost() <= tol2) {
                return Some(k);
            }
            if k == PROJECTION_STEPS {
                break;
            }
            // Inputs at a bound the correction would push past are held, as for the step.
            let r = e.residual;
            let mut free: Vec<bool> = self.width.iter().map(|&w| w > 0.0).collect();
            loop {
                if !minimum_norm(e, &free, &r[..e.rows], &mut correction) {
                    return None;
                }
                let outward = (0..n).find(|&j| {
                    free[j]
                        && ((u[j] <= 0.0 && correction[j] > 0.0)
                            || (u[j] >= 1.0 && correction[j] < 0.0))
                });
                match outward {
                    Some(j) => free[j] = false,
                    None => break,
                }
            }
            for j in 0..n {
                u[j] = (u[j] - correction[j]).clamp(0.0, 1.0);
            }
        }
        None
    }
}

/// The null-space part of the way from `u` to `rest` (box-scaled) at the evaluation `e`,
/// `(I − J⁺J)(rest − u)`, into `null` (`step` is scratch): inputs fixed (`width` 0), or on a
/// bound (within [`BOUND_MARGIN`]: the corrections leave an input a hair inside) that it would
/// push past, are held, each one found adding to the held set and the step redone. False when
/// the minimum-norm solve fails.
fn null_step(
    e: &Evaluation,
    u: &[f64],
    rest: &[f64],
    width: &[f64],
    (step, null): (&mut [f64], &mut [f64]),
) -> bool {
    let n = u.len();
    let mut free: Vec<bool> = width.iter().map(|&w| w > 0.0).collect();
    for _ in 0..=n {
        let toward: Vec<f64> = (0..n)
            .map(|j| if free[j] { rest[j] - u[j] } else { 0.0 })
            .collect();
        let jg: Vec<f64> = (0..e.rows)
            .map(|r| (0..n).map(|j| e.jacobian[r * n + j] * toward[j]).sum())
            .collect();
        if !minimum_norm(e, &free, &jg, step) {
            return false;
        }
        for j in 0..n {
            null[j] = toward[j] - step[j];
        }
        let outward = (0..n).find(|&j| {
            free[j]
                && ((u[j] <= BOUND_MARGIN && null[j] < 0.0)
                    || (u[j] >= 1.0 - BOUND_MARGIN && null[j] > 0.0))
        });
        match outward {
            Some(j) => free[j] = false,
            None => return true,
        }
    }
    false
}

/// The most steps toward the rest after a redundant solve.
const REST_ITERATIONS: usize = 100;
/// How near a bound (box-scaled) an input counts as on it for the steps toward the rest.
const BOUND_MARGIN: f64 = 1e-6;
/// The part of the way to the rest that may lie along the reached set at a solution: the
/// distance is then within about its square (1e-4) of a local minimum's, which is finer than
/// the target's tolerance lets the steps resolve.
const REST_STATIONARY: f64 = 1e-2;
/// The most Gauss–Newton corrections back onto the target after a step toward the rest.
const PROJECTION_STEPS: usize = 4;

/// `out = J⁺ rhs` on the free columns of the evaluation's Jacobian J (rows × n), the
/// minimum-norm solution of `J δ = rhs`: `Jᵀ (J Jᵀ + ε·tr·I)⁻¹ rhs` (ε = 1e-12 against a
/// rank-deficient J), 0 on the held inputs. False when the Gram matrix cannot be factored.
fn minimum_norm(e: &Evaluation, free: &[bool], rhs: &[f64], out: &mut [f64]) -> bool {
    let (rows, n) = (e.rows, free.len());
    let jac = |r: usize, j: usize| if free[j] { e.jacobian[r * n + j] } else { 0.0 };
    let mut gram = [0.0; POSE_ROWS * POSE_ROWS];
    for a in 0..rows {
        for b in 0..=a {
            let v: f64 = (0..n).map(|j| jac(a, j) * jac(b, j)).sum();
            gram[a * rows + b] = v;
            gram[b * rows + a] = v;
        }
    }
    let trace: f64 = (0..rows).map(|a| gram[a * rows + a]).sum();
    for a in 0..rows {
        gram[a * rows + a] += 1e-12 * trace + f64::MIN_POSITIVE;
    }
    // Cholesky in place (lower triangle), then the two triangular solves.
    for a in 0..rows {
        for b in 0..=a {
            let mut v = gram[a * rows + b];
            for k in 0..b {
                v -= gram[a * rows + k] * gram[b * rows + k];
            }
            if a == b {
                if v.is_nan() || v <= 0.0 {
                    return false;
                }
                gram[a * rows + a] = v.sqrt();
            } else {
                gram[a * rows + b] = v / gram[b * rows + b];
            }
        }
    }
    let mut z = [0.0; POSE_ROWS];
    for a in 0..rows {
        let mut v = rhs[a];
        for k in 0..a {
            v -= gram[a * rows + k] * z[k];
        }
        z[a] = v / gram[a * rows + a];
    }
    for a in (0..rows).rev() {
        let mut v = z[a];
        for k in a + 1..rows {
            v -= gram[k * rows + a] * z[k];
        }
        z[a] = v / gram[a * rows + a];
    }
    for j in 0..n {
        out[j] = (0..rows).map(|r| jac(r, j) * z[r]).sum();
    }
    out.iter().all(|v| v.is_finite())
}

/// A pose as a 4×4 column-major frame: n, b = t × n, t, position.
fn column_major(p: &Pose) -> [f64; 16] {
    let (n, t) = (p.normal, p.tangent);
    let b = [
        t[1] * n[2] - t[2] * n[1],
        t[2] * n[0] - t[0] * n[2],
        t[0] * n[1] - t[1] * n[0],
    ];
    let mut m = [0.0; 16];
    m[..3].copy_from_slice(&n);
    m[4..7].copy_from_slice(&b);
    m[8..11].copy_from_slice(&t);
    m[12..15].copy_from_slice(&p.position);
    m[15] = 1.0;
    m
}

/// The j-th prime (j = 0: 2): the Halton base of input j.
fn nth_prime(j: usize) -> usize {
    (2..)
        .filter(|&p| (2..p).take_while(|d| d * d <= p).all(|d| p % d != 0))
        .nth(j)
        .expect("primes do not end")
}

/// The k-th element (k ≥ 1) of the van der Corput sequence in `base`: a point in (0, 1).
fn halton(mut k: usize, base: usize) -> f64 {
    let (mut f, mut x) = (1.0, 0.0);
    while k > 0 {
        f /= base as f64;
        x += f * (k % base) as f64;
        k /= base;
    }
    x
}

/// `JᵀJ` and `Jᵀr` of an evaluation.
fn normal_equations(e: &Evaluation, n: usize, normal: &mut [f64], gradient: &mut [f64]) {
    for i in 0..n {
        gradient[i] = (0..e.rows)
            .map(|r| e.jacobian[r * n + i] * e.residual[r])
            .sum();
        for j in 0..n {
            normal[i * n + j] = (0..e.rows)
                .map(|r| e.jacobian[r * n + i] * e.jacobian[r * n + j])
                .sum();
        }
    }
}

/// Scratch space of [`damped_step`] for `n` inputs, allocated once per solve.
struct StepWork {
    /// The Cholesky factor, row-major n × n (lower triangle used).
    factor: Vec<f64>,
    /// The free inputs' indices.
    index: Vec<usize>,
    /// The forward substitution's result.
    z: Vec<f64>,
}

impl StepWork {
    fn new(n: usize) -> StepWork {
        StepWork {
            factor: vec![0.0; n * n],
            index: Vec::with_capacity(n),
            z: vec![0.0; n],
        }
    }
}

/// The damped Gauss–Newton step on the free inputs: `(A + λ·diag(A) + λ·ε·tr A·I) δ = −g`,
/// δ = 0 on the held ones, solved by Cholesky in `work` (no allocation). False when the matrix
/// is not positive definite (λ then grows) or the step is not finite.
fn damped_step(
    (normal, gradient): (&[f64], &[f64]),
    free: &[bool],
    lambda: f64,
    work: &mut StepWork,
    step: &mut [f64],
) -> bool {
    let n = free.len();
    work.index.clear();
    work.index.extend((0..n).filter(|&j| free[j]));
    let (index, l, z) = (&work.index, &mut work.factor, &mut work.z);
    let m = index.len();
    let trace: f64 = index.iter().map(|&j| normal[j * n + j]).sum();
    for (a, &i) in index.iter().enumerate() {
        for (b, &j) in index.iter().enumerate().take(a + 1) {
            let mut v = normal[i * n + j];
            if a == b {
                v += lambda * (normal[i * n + i] + 1e-9 * trace + f64::MIN_POSITIVE);
            }
            for k in 0..b {
                v -= l[a * n + k] * l[b * n + k];
            }
            if a == b {
                if v.is_nan() || v <= 0.0 {
                    return false;
                }
                l[a * n + a] = v.sqrt();
            } else {
                l[a * n + b] = v / l[b * n + b];
            }
        }
    }
    for a in 0..m {
        let mut v = -gradient[index[a]];
        for k in 0..a {
            v -= l[a * n + k] * z[k];
        }
        z[a] = v / l[a * n + a];
    }
    step.iter_mut().for_each(|s| *s = 0.0);
    for a in (0..m).rev() {
        let mut v = z[a];
        for k in a + 1..m {
            v -= l[k * n + a] * step[index[k]];
        }
        step[index[a]] = v / l[a * n + a];
    }
    step.iter().all(|s| s.is_finite())
}

/// The solver's box: the given bounds (checked against the training range) or the training
/// range of the actuation inputs.
fn box_of(
    spec: &crate::InputSpec,
    norm: &crate::Normalisation,
    bounds: Option<&[(f64, f64)]>,
) -> Result<(Vec<f64>, Vec<f64>), LearnError> {
    let n = spec.actuation;
    let name = |j: usize| {
        spec.names
            .get(j)
            .cloned()
            .unwrap_or_else(|| format!("input {j}"))
    };
    let trained = (norm.input_min.len() >= n && norm.input_max.len() >= n)
        .then(|| (norm.input_min[..n].to_vec(), norm.input_max[..n].to_vec()));
    let bad = |m: String| Err(LearnError::InvalidTarget(m));
    let Some(bounds) = bounds else {
        return trained.ok_or_else(|| {
            LearnError::InvalidTarget(
                "the model records no training range (a version-1 model folder): give the \
                 bounds of each input, or retrain it"
                    .into(),
            )
        });
    };
    if bounds.len() != n {
        return bad(format!(
            "{} bounds given; the model has {n} actuation inputs ({})",
            bounds.len(),
            spec.names[..n.min(spec.names.len())].join(", ")
        ));
    }
    for (j, &(lo, hi)) in bounds.iter().enumerate() {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return bad(format!(
                "the bounds of {} ({lo}, {hi}) are not a range min ≤ max",
                name(j)
            ));
        }
        if let Some((tmin, tmax)) = &trained {
            let slack = 0.02 * (tmax[j] - tmin[j]) + 1e-9 * tmax[j].abs().max(tmin[j].abs());
            if lo < tmin[j] - slack || hi > tmax[j] + slack {
                return bad(format!(
                    "the bounds of {} [{lo}, {hi}] reach outside the training range [{}, {}]: \
                     the model is not valid there",
                    name(j),
                    tmin[j],
                    tmax[j]
                ));
            }
        }
    }
    Ok((
        bounds.iter().map(|b| b.0).collect(),
        bounds.iter().map(|b| b.1).collect(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_norm_is_the_pseudo_inverse_on_the_free_inputs() {
        // A 3 × 9 Jacobian (a robot's position rows), inputs 2 and 5 held.
        let (rows, n) = (3, 9);
        let mut e = Evaluation::new(n);
        e.rows = rows;
        for (k, v) in e.jacobian[..rows * n].iter_mut().enumerate() {
            *v = ((k * 7919 % 97) as f64 / 97.0 - 0.5) * 0.1;
        }
        let free: Vec<bool> = (0..n).map(|j| j != 2 && j != 5).collect();
        let rhs = [1e-3, -2e-3, 5e-4];
        let mut out = vec![0.0; n];
        assert!(minimum_norm(&e, &free, &rhs, &mut out));
        let j =
            nalgebra::DMatrix::from_fn(
                rows,
                n,
                |r, c| {
                    if free[c] {
                        e.jacobian[r * n + c]
                    } else {
                        0.0
                    }
                },
            );
        let want =
            j.clone().pseudo_inverse(1e-15).unwrap() * nalgebra::DVector::from_row_slice(&rhs);
        for c in 0..n {
            assert!(
                (out[c] - want[c]).abs() < 1e-9 * want.amax(),
                "{c}: {} vs {}",
                out[c],
                want[c]
            );
        }
        assert_eq!((out[2], out[5]), (0.0, 0.0));
        // It solves J δ = rhs.
        let jd = &j * nalgebra::DVector::from_column_slice(&out);
        for r in 0..rows {
            assert!((jd[r] - rhs[r]).abs() < 1e-12, "{r}: {}", jd[r]);
        }
    }

    #[test]
    fn damped_step_solves_the_damped_normal_equations_on_the_free_inputs() {
        // A = JᵀJ of a pseudo-random 20 × 15 J (positive definite), any size (robots have more
        // than a handful of chambers); inputs 3 and 7 held.
        let (rows, n) = (20, 15);
        let mut state = 3u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let j: Vec<f64> = (0..rows * n).map(|_| next()).collect();
        let g: Vec<f64> = (0..n).map(|_| next()).collect();
        let mut a = vec![0.0; n * n];
        for r in 0..n {
            for c in 0..n {
                a[r * n + c] = (0..rows).map(|k| j[k * n + r] * j[k * n + c]).sum();
            }
        }
        let free: Vec<bool> = (0..n).map(|k| k != 3 && k != 7).collect();
        let lambda = 0.3;
        let mut step = vec![1.0; n];
        assert!(damped_step(
            (&a, &g),
            &free,
            lambda,
            &mut StepWork::new(n),
            &mut step
        ));
        // The reference: nalgebra's LU on the free block.
        let idx: Vec<usize> = (0..n).filter(|&k| free[k]).collect();
        let trace: f64 = idx.iter().map(|&k| a[k * n + k]).sum();
        let m = nalgebra::DMatrix::from_fn(idx.len(), idx.len(), |r, c| {
            let v = a[idx[r] * n + idx[c]];
            if r == c {
                v + lambda * (v + 1e-9 * trace + f64::MIN_POSITIVE)
            } else {
                v
            }
        });
        let rhs = nalgebra::DVector::from_fn(idx.len(), |r, _| -g[idx[r]]);
        let x = m.lu().solve(&rhs).unwrap();
        for (r, &k) in idx.iter().enumerate() {
            assert!(
                (step[k] - x[r]).abs() < 1e-12 * x.amax(),
                "{k}: {} vs {}",
                step[k],
                x[r]
            );
        }
        assert_eq!((step[3], step[7]), (0.0, 0.0));
        // Not positive definite (a negative diagonal): refused, so λ grows.
        a[0] = -1e3;
        assert!(!damped_step(
            (&a, &g),
            &vec![true; n],
            0.0,
            &mut StepWork::new(n),
            &mut step
        ));
    }
}
