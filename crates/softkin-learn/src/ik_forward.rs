//! The forward maps that inverse kinematics inverts, with their exact Jacobians: one actuator
//! (the network, then the representation's tip) and a robot (the networks, every segment's tip
//! frame, chained on the model's mountings).

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use crate::{tip_frame, tip_pose, LearnError, Predictor, TipFrame};
use nalgebra::{Matrix3, Vector3};
use softkin::{Frame, Model};

/// Rows of a pose's Jacobian: position (0–2), tangent (3–5), normal (6–8).
pub(crate) const POSE_ROWS: usize = 9;

/// A tip or end pose: position `[m]`, unit tangent and unit normal.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Pose {
    pub position: [f64; 3],
    pub tangent: [f64; 3],
    pub normal: [f64; 3],
}

/// What is differentiated: the inputs to the pose.
#[derive(Clone, Debug)]
pub(crate) enum Forward {
    /// One actuator's model.
    Actuator {
        predictor: Box<Predictor>,
        model: Model,
        /// The network's Jacobian, outputs × inputs.
        net_jacobian: Vec<f64>,
    },
    /// A robot model: its networks and the mean mountings.
    Robot(Box<RobotForward>),
}

/// A robot model's forward map and its buffers.
#[derive(Clone, Debug)]
pub(crate) struct RobotForward {
    pub predictors: Vec<Predictor>,
    pub model: Model,
    pub segments: usize,
    /// `mountings[k]` between segment k and k + 1.
    pub mountings: Vec<(Matrix3<f64>, Vector3<f64>)>,
    /// Every segment's encoded outputs side by side.
    outputs: Vec<f64>,
    /// ∂outputs/∂inputs, row-major (outputs × inputs).
    jacobian: Vec<f64>,
    /// One network's Jacobian.
    scratch: Vec<f64>,
    /// Every segment's tip frame.
    frames: Vec<TipFrame>,
    /// The transform after each segment's tip frame.
    suffix: Vec<Rigid>,
}

impl RobotForward {
    pub fn new(
        predictors: Vec<Predictor>,
        model: Model,
        segments: usize,
        mountings: &[Frame],
    ) -> RobotForward {
        let outputs: usize = predictors.iter().map(Predictor::output_len).sum();
        let n_in = predictors[0].input_len();
        let widest = predictors
            .iter()
            .map(Predictor::output_len)
            .max()
            .unwrap_or(0);
        RobotForward {
            predictors,
            model,
            segments,
            mountings: mountings.iter().map(rigid).collect(),
            outputs: vec![0.0; outputs],
            jacobian: vec![0.0; outputs * n_in],
            scratch: vec![0.0; widest * n_in],
            frames: vec![
                TipFrame {
                    columns: [[0.0; 3]; 4],
                    derivative: [[[0.0; 3]; 4]; 8],
                };
                segments
            ],
            suffix: vec![(Matrix3::identity(), Vector3::zeros()); segments],
        }
    }
}

/// The tip frame of the configuration that `y` decodes to, as a chain takes it.
fn frame_of(model: Model, y: &[f64]) -> Result<Frame, LearnError> {
    let config = crate::encoding::decode(model, y)?
        .configuration()
        .ok_or_else(|| LearnError::Decode {
            model,
            reason: "the parameters make no curve".into(),
        })?;
    Ok(softkin::segment_frame(
        &config,
        1.0,
        softkin::CHAIN_FRAME_STEPS,
    ))
}

/// A frame as rotation matrix and translation.
fn rigid(f: &Frame) -> (Matrix3<f64>, Vector3<f64>) {
    (
        f.rotation.to_rotation_matrix().into_inner(),
        f.translation.vector,
    )
}

/// `a ∘ b` of rigid transforms.
fn compose(a: &(Matrix3<f64>, Vector3<f64>), b: &(Matrix3<f64>, Vector3<f64>)) -> Rigid {
    (a.0 * b.0, a.0 * b.1 + a.1)
}

type Rigid = (Matrix3<f64>, Vector3<f64>);

fn of_tip(f: &TipFrame) -> Rigid {
    let [n, b, t, x] = f.columns;
    (
        Matrix3::from_columns(&[n.into(), b.into(), t.into()]),
        x.into(),
    )
}

impl Forward {
    /// The inputs the map takes (actuation, then gravity where the model takes it).
    pub fn input_len(&self) -> usize {
        match self {
            Forward::Actuator { predictor, .. } => predictor.input_len(),
            Forward::Robot(r) => r.predictors[0].input_len(),
        }
    }

    /// The pose at `inputs`, without derivatives (the chain's own frames, in f64).
    pub fn pose(&mut self, inputs: &[f64]) -> Result<Pose, LearnError> {
        match self {
            Forward::Actuator {
                predictor, model, ..
            } => {
                let y = predictor.predict_raw(inputs)?;
                Ok(pose_of(&rigid(&frame_of(*model, y)?)))
            }
            Forward::Robot(r) => {
                let mut at = 0;
                for p in r.predictors.iter_mut() {
                    let y = p.predict_raw(inputs)?;
                    r.outputs[at..at + y.len()].copy_from_slice(y);
                    at += y.len();
                }
                let n = crate::encoding::encoded_len(r.model);
                let mut end: Rigid = (Matrix3::identity(), Vector3::zeros());
                for k in 0..r.segments {
                    if k > 0 {
                        end = compose(&end, &r.mountings[k - 1]);
                    }
                    let f = frame_of(r.model, &r.outputs[k * n..(k + 1) * n])?;
                    end = compose(&end, &rigid(&f));
                }
                Ok(pose_of(&end))
            }
        }
    }

    /// The pose at `inputs` and its Jacobian `d[r * inputs + i]` (r < [`POSE_ROWS`]); the
    /// normal's rows only when `normal` (else left as they are, and the normal is not set).
    pub fn pose_with_jacobian(
        &mut self,
        inputs: &[f64],
        normal: bool,
        d: &mut [f64],
    ) -> Result<Pose, LearnError> {
        let n_in = inputs.len();
        match self {
            Forward::Actuator {
                predictor,
                model,
                net_jacobian,
            } => {
                let y = predictor.predict_raw_with_jacobian(inputs, net_jacobian)?;
                let outputs = y.len();
                let mut pose = Pose::default();
                if normal {
                    let f = tip_frame(*model, y, softkin::CHAIN_FRAME_STEPS)?;
                    pose.position = f.columns[3];
                    pose.tangent = f.columns[2];
                    pose.normal = f.columns[0];
                    for r in 0..POSE_ROWS {
                        // Position, tangent and normal: columns 3, 2 and 0 of the frame.
                        let (c, k) = match r {
                            0..=2 => (3, r),
                            3..=5 => (2, r - 3),
                            _ => (0, r - 6),
                        };
                        for i in 0..n_in {
                            let mut v = 0.0;
                            for o in 0..outputs {
                                v += f.derivative[o][c][k] * net_jacobian[o * n_in + i];
                            }
                            d[r * n_in + i] = v;
                        }
                    }
                } else {
                    let tip = tip_pose(*model, y)?;
                    pose.position = tip.position;
                    pose.tangent = tip.tangent;
                    for r in 0..6 {
                        for i in 0..n_in {
                            let mut v = 0.0;
                            for (o, &dpose) in tip.jacobian[r][..outputs].iter().enumerate() {
                                v += dpose * net_jacobian[o * n_in + i];
                            }
                            d[r * n_in + i] = v;
                        }
                    }
                }
                Ok(pose)
            }
            Forward::Robot(r) => robot_pose_with_jacobian(r, inputs, d),
        }
    }
}

fn pose_of(end: &Rigid) -> Pose {
    let c = |j: usize| [end.0[(0, j)], end.0[(1, j)], end.0[(2, j)]];
    Pose {
        position: [end.1.x, end.1.y, end.1.z],
        tangent: c(2),
        normal: c(0),
    }
}

/// The robot's end pose and its Jacobian: the networks' Jacobians composed with every
/// segment's tip-frame derivatives carried through the chain. With P_k the transform before
/// segment k's tip frame T_k and S_k the one after it (end = P_k T_k S_k), ∂end/∂y = P_k ·
/// ∂T_k/∂y · S_k for segment k's outputs y.
fn robot_pose_with_jacobian(
    r: &mut RobotForward,
    inputs: &[f64],
    d: &mut [f64],
) -> Result<Pose, LearnError> {
    let n_in = inputs.len();
    let mut at = 0;
    for p in r.predictors.iter_mut() {
        let len = p.output_len();
        let jac = &mut r.scratch[..len * n_in];
        let y = p.predict_raw_with_jacobian(inputs, jac)?;
        r.outputs[at..at + len].copy_from_slice(y);
        r.jacobian[at * n_in..(at + len) * n_in].copy_from_slice(jac);
        at += len;
    }
    let n = crate::encoding::encoded_len(r.model);
    let segments = r.segments;
    let frames = &mut r.frames;
    for k in 0..segments {
        frames[k] = tip_frame(
            r.model,
            &r.outputs[k * n..(k + 1) * n],
            softkin::CHAIN_FRAME_STEPS,
        )?;
    }
    let identity: Rigid = (Matrix3::identity(), Vector3::zeros());
    // Suffixes S_k, from the end.
    let suffix = &mut r.suffix;
    suffix[segments - 1] = identity;
    for k in (0..segments.saturating_sub(1)).rev() {
        suffix[k] = compose(
            &compose(&r.mountings[k], &of_tip(&frames[k + 1])),
            &suffix[k + 1],
        );
    }
    d[..POSE_ROWS * n_in].iter_mut().for_each(|v| *v = 0.0);
    let mut prefix = identity;
    let mut end = identity;
    for k in 0..segments {
        let s = &suffix[k];
        let (s_t, s_n) = (s.0.column(2).into_owned(), s.0.column(0).into_owned());
        for j in 0..n {
            let dd = &frames[k].derivative[j];
            let dr = Matrix3::from_columns(&[dd[0].into(), dd[1].into(), dd[2].into()]);
            let dx = Vector3::from(dd[3]);
            let dpos = prefix.0 * (dr * s.1 + dx);
            let dt = prefix.0 * (dr * s_t);
            let dn = prefix.0 * (dr * s_n);
            let row = (k * n + j) * n_in;
            let dy = &r.jacobian[row..row + n_in];
            for c in 0..3 {
                let (p, t, nn) = (dpos[c], dt[c], dn[c]);
                for i in 0..n_in {
                    d[c * n_in + i] += p * dy[i];
                    d[(3 + c) * n_in + i] += t * dy[i];
                    d[(6 + c) * n_in + i] += nn * dy[i];
                }
            }
        }
        let t = of_tip(&frames[k]);
        if k + 1 < segments {
            prefix = compose(&compose(&prefix, &t), &r.mountings[k]);
        } else {
            end = compose(&prefix, &t);
        }
    }
    Ok(pose_of(&end))
}
