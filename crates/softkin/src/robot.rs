//! Multi-segment robots: chains of segments mounted tip to base, and their forward kinematics
//! (`docs/robot.md`).
//!
//! Segment k has its own configuration (any mix of PCC, EPCC and spline), defined in its own
//! base frame as for one actuator. The chain composes them: the base of segment 0 is the robot's
//! base frame, and segment k + 1's base is segment k's tip frame composed with the mounting
//! between the two, T_base(k+1) = T_base(k) · T_k(1) · M_k; a pose along segment k is
//! T_base(k) · T_k(u). T_k(u) is the closed-form frame for the arcs and the rotation-minimising
//! frame by double reflection for the spline.
//!
//! A pose is asked for either at a segment's **curve parameter** u ∈ [0, 1] ([`Station::Parameter`];
//! for the arcs that is also the arc-length fraction, for the spline it is not) or at an
//! **arc-length fraction** f ∈ [0, 1] of the segment ([`Station::LengthFraction`], found by
//! inverting the arc length to [`DEFAULT_ACCURACY`](crate::DEFAULT_ACCURACY)).

use crate::curve::arclen_between;
use crate::frames::hermite_rmf_at_extrapolated;
#[cfg(doc)]
use crate::rmf_at_extrapolated;
use crate::{Configuration, Curve, Frame, Vector3};
use nalgebra::{Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

/// Coarse double-reflection steps per unit parameter for a spline segment's frames in a chain
/// (walked also with two and four times as many, and extrapolated: [`rmf_at_extrapolated`], 16
/// curve points per segment): the end frame of a three-segment spline robot bent 80–110° per
/// segment is then within 2e-10 rad of a 4 096-step plain reference, and the error falls as
/// steps⁻⁸ (asserted in the tests; 8 steps give 1e-12 rad, see [`Chain::with_frame_steps`]).
pub const CHAIN_FRAME_STEPS: usize = 4;

/// How a segment sits on the one before it: a rigid connector `offset` long along the previous
/// segment's tip tangent, then a turn by `twist` about that axis. Its frame is
/// M = Trans(0, 0, offset) · Rot_z(twist) in the previous segment's tip frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mounting {
    /// Rotation about the axis `[rad]` (the next segment's path 0 turned by it).
    #[serde(default)]
    pub twist: f64,
    /// Axial length of the connector `[m]`.
    #[serde(default)]
    pub offset: f64,
}

impl Mounting {
    /// The mounting's transform in the previous segment's tip frame.
    pub fn frame(&self) -> Frame {
        Frame::from_parts(
            Translation3::new(0.0, 0.0, self.offset),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.twist),
        )
    }
}

/// Where along a segment a pose is asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Station {
    /// The segment's curve parameter u ∈ [0, 1] (base to tip).
    Parameter(f64),
    /// The fraction f ∈ [0, 1] of the segment's arc length from its base.
    LengthFraction(f64),
}

/// Why a chain cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChainError {
    /// No segments.
    #[error("a robot needs at least one segment")]
    Empty,
    /// The mountings do not go between the segments.
    #[error("{segments} segments need {} mountings (one between each two), not {mountings}", segments - 1)]
    Mountings {
        /// Number of segments.
        segments: usize,
        /// Number of mountings given.
        mountings: usize,
    },
    /// A mounting or the base frame has a number that is not finite.
    #[error("{0} is not finite")]
    NotFinite(String),
    /// A segment index past the chain.
    #[error("segment {index} does not exist: the robot has {segments} (0 to {})", segments - 1)]
    NoSegment {
        /// The index asked for.
        index: usize,
        /// Number of segments.
        segments: usize,
    },
}

/// A robot's forward kinematics: its segments' configurations, the mountings between them and
/// the robot's base frame.
///
/// ```
/// use softkin::{CcArc, Chain, Configuration, Frame, Mounting, Station};
/// // Two quarter circles in one plane make a half circle of radius 0.1 m.
/// let quarter = CcArc { kappa: 10.0, phi: 0.0, length: std::f64::consts::FRAC_PI_2 * 0.1 };
/// let chain = Chain::new(
///     vec![Configuration::Pcc(quarter); 2],
///     vec![Mounting::default().frame()],
/// )?;
/// let end = chain.end_pose();
/// assert!((end.translation.vector - softkin::Vector3::new(0.2, 0.0, 0.0)).norm() < 1e-12);
/// let middle = chain.pose(1, Station::Parameter(0.0))?;
/// assert!((middle.translation.vector - softkin::Vector3::new(0.1, 0.0, 0.1)).norm() < 1e-12);
/// # Ok::<(), softkin::ChainError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    segments: Vec<Configuration>,
    mountings: Vec<Frame>,
    base: Frame,
    frame_steps: usize,
}

impl Chain {
    /// The chain of `segments` (base first) with `mountings[k]` between segment k and k + 1,
    /// on the identity base frame, with [`CHAIN_FRAME_STEPS`] for the spline's frames.
    ///
    /// # Errors
    /// [`ChainError::Empty`], [`ChainError::Mountings`] when there are not one fewer mountings
    /// than segments, [`ChainError::NotFinite`] for a mounting that is not finite.
    pub fn new(segments: Vec<Configuration>, mountings: Vec<Frame>) -> Result<Chain, ChainError> {
        if segments.is_empty() {
            return Err(ChainError::Empty);
        }
        if mountings.len() + 1 != segments.len() {
            return Err(ChainError::Mountings {
                segments: segments.len(),
                mountings: mountings.len(),
            });
        }
        for (k, m) in mountings.iter().enumerate() {
            if !frame_is_finite(m) {
                return Err(ChainError::NotFinite(format!(
                    "the mounting between segments {k} and {}",
                    k + 1
                )));
            }
        }
        Ok(Chain {
            segments,
            mountings,
            base: Frame::identity(),
            frame_steps: CHAIN_FRAME_STEPS,
        })
    }

    /// The same chain on the base frame `base` (in the world).
    ///
    /// # Errors
    /// [`ChainError::NotFinite`] when `base` is not finite.
    pub fn with_base(mut self, base: Frame) -> Result<Chain, ChainError> {
        if !frame_is_finite(&base) {
            return Err(ChainError::NotFinite("the base frame".into()));
        }
        self.base = base;
        Ok(self)
    }

    /// The same chain with `steps` (1 to 2²⁰) coarse double-reflection steps per unit
    /// parameter for the spline segments' frames, as [`rmf_at_extrapolated`] takes them; the
    /// default is [`CHAIN_FRAME_STEPS`].
    pub fn with_frame_steps(mut self, steps: usize) -> Chain {
        self.frame_steps = steps.clamp(1, 1 << 20);
        self
    }

    /// The segments' configurations, base first.
    pub fn segments(&self) -> &[Configuration] {
        &self.segments
    }

    /// The mountings: `mountings()[k]` lies between segments k and k + 1.
    pub fn mountings(&self) -> &[Frame] {
        &self.mountings
    }

    /// The robot's base frame.
    pub fn base(&self) -> Frame {
        self.base
    }

    /// Replaces segment `index`'s configuration (for a control loop: nothing is allocated).
    ///
    /// # Errors
    /// [`ChainError::NoSegment`] past the chain.
    pub fn set_segment(&mut self, index: usize, config: Configuration) -> Result<(), ChainError> {
        let segments = self.segments.len();
        let slot = self
            .segments
            .get_mut(index)
            .ok_or(ChainError::NoSegment { index, segments })?;
        *slot = config;
        Ok(())
    }

    /// Segment `index`'s own transform at `station`, in its base frame.
    fn local(&self, index: usize, station: Station) -> Frame {
        let c = &self.segments[index];
        let u = match station {
            // Clamped as for every model (an arc would run on past its tip), NaN as the base.
            Station::Parameter(u) if u.is_nan() => 0.0,
            Station::Parameter(u) => u.clamp(0.0, 1.0),
            Station::LengthFraction(f) => parameter_at_length(c, f),
        };
        segment_frame(c, u, self.frame_steps)
    }

    /// The pose of the robot's end (the last segment's tip frame) in the world. Allocates
    /// nothing.
    pub fn end_pose(&self) -> Frame {
        let mut t = self.base;
        for (k, c) in self.segments.iter().enumerate() {
            if k > 0 {
                t *= self.mountings[k - 1];
            }
            t *= segment_frame(c, 1.0, self.frame_steps);
        }
        t
    }

    /// Segment `index`'s base frame in the world.
    ///
    /// # Errors
    /// [`ChainError::NoSegment`] past the chain.
    pub fn base_frame(&self, index: usize) -> Result<Frame, ChainError> {
        self.check(index)?;
        let mut t = self.base;
        for k in 0..index {
            t *= segment_frame(&self.segments[k], 1.0, self.frame_steps) * self.mountings[k];
        }
        Ok(t)
    }

    /// Every segment's base frame in the world, base first.
    pub fn base_frames(&self) -> Vec<Frame> {
        let mut out = Vec::with_capacity(self.segments.len());
        let mut t = self.base;
        for (k, c) in self.segments.iter().enumerate() {
            out.push(t);
            if k + 1 < self.segments.len() {
                t *= segment_frame(c, 1.0, self.frame_steps) * self.mountings[k];
            }
        }
        out
    }

    /// The pose at `station` of segment `index`, in the world.
    ///
    /// # Errors
    /// [`ChainError::NoSegment`] past the chain.
    pub fn pose(&self, index: usize, station: Station) -> Result<Frame, ChainError> {
        Ok(self.base_frame(index)? * self.local(index, station))
    }

    /// Frames along the whole robot: `per_segment` (at least 2) stations per segment at equal
    /// arc-length fractions from its base to its tip, base first, as (segment, fraction,
    /// frame). A segment's tip and the next one's base are both listed (they differ by the
    /// mounting).
    pub fn frames_along(&self, per_segment: usize) -> Vec<(usize, f64, Frame)> {
        let per_segment = per_segment.max(2);
        let bases = self.base_frames();
        let mut out = Vec::with_capacity(per_segment * self.segments.len());
        for (k, base) in bases.iter().enumerate() {
            let c = &self.segments[k];
            for i in 0..per_segment {
                let f = i as f64 / (per_segment - 1) as f64;
                let local = segment_frame(c, parameter_at_length(c, f), self.frame_steps);
                out.push((k, f, base * local));
            }
        }
        out
    }

    fn check(&self, index: usize) -> Result<(), ChainError> {
        if index < self.segments.len() {
            Ok(())
        } else {
            Err(ChainError::NoSegment {
                index,
                segments: self.segments.len(),
            })
        }
    }
}

/// A configuration's frame at parameter `u` in its base frame: closed form for the arcs, the
/// extrapolated double-reflection frame with `steps` coarse steps per unit parameter for the
/// spline ([`rmf_at_extrapolated`]). Allocates nothing.
pub fn segment_frame(c: &Configuration, u: f64, steps: usize) -> Frame {
    match c {
        Configuration::Hermite(h) => hermite_rmf_at_extrapolated(h, u, steps),
        other => other.frame(u),
    }
}

/// The curve parameter at arc-length fraction `fraction` (clamped to [0, 1]) of `c`: the
/// fraction itself for the arcs (their parameter is uniform in arc length); for the spline,
/// the arc length inverted by safeguarded Newton steps to 1e-12 of the length.
pub fn parameter_at_length(c: &Configuration, fraction: f64) -> f64 {
    let f = if fraction.is_nan() {
        0.0
    } else {
        fraction.clamp(0.0, 1.0)
    };
    let Configuration::Hermite(h) = c else {
        return f;
    };
    if f == 0.0 || f == 1.0 {
        return f;
    }
    let accuracy = 1e-13 * h.tip().coords.norm().max(f64::MIN_POSITIVE);
    let total = h.arclen(accuracy);
    let want = f * total;
    let (mut lo, mut hi) = (0.0, 1.0);
    let mut u = f;
    for _ in 0..60 {
        let s = arclen_between(h, 0.0, u, accuracy) - want;
        if s.abs() <= 1e-12 * total {
            break;
        }
        if s > 0.0 {
            hi = u;
        } else {
            lo = u;
        }
        let speed = h.deriv(u).norm();
        let newton = u - s / speed;
        u = if speed > 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
    }
    u
}

/// Whether every number of `f` is finite.
pub(crate) fn frame_is_finite(f: &Frame) -> bool {
    f.translation.vector.iter().all(|v| v.is_finite())
        && f.rotation.coords.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::{rmf_at, rmf_at_extrapolated};
    use crate::{CcArc, ExtendedArc, HermiteSpline, Point3, UnitVector3};
    use std::f64::consts::{FRAC_PI_2, PI};

    fn spline(tip: [f64; 3], tangent: [f64; 3], m0: f64, m1: f64) -> Configuration {
        Configuration::Hermite(HermiteSpline::new(
            Point3::from(tip),
            UnitVector3::new_normalize(Vector3::from(tangent)),
            m0,
            m1,
        ))
    }

    /// Three strongly bent, twisted spline segments turned 60° to each other.
    fn three_splines() -> (Vec<Configuration>, Vec<Frame>) {
        let segments = vec![
            spline([0.045, 0.02, 0.07], [0.9, 0.3, 0.2], 0.11, 0.09),
            spline([0.06, -0.03, 0.05], [0.7, -0.6, -0.3], 0.1, 0.12),
            spline([-0.02, 0.065, 0.06], [-0.4, 0.9, -0.1], 0.12, 0.08),
        ];
        let m = Mounting {
            twist: PI / 3.0,
            offset: 0.01,
        };
        (segments, vec![m.frame(); 2])
    }

    #[test]
    fn arcs_in_one_plane_chain_into_one_arc() {
        // Three arcs of κ = 8 /m turned by 0 about the axis, with no connector, are one arc of
        // three times the length; EPCC and PCC mixed.
        let l = 0.1;
        let one = CcArc {
            kappa: 8.0,
            phi: 0.7,
            length: l,
        };
        let e = ExtendedArc {
            kappa: 8.0,
            phi: 0.7,
            arc_length: l,
            base_length: 0.0,
            tip_length: 0.0,
        };
        let chain = Chain::new(
            vec![
                Configuration::Pcc(one),
                Configuration::Epcc(e),
                Configuration::Pcc(one),
            ],
            vec![Frame::identity(); 2],
        )
        .unwrap();
        let whole = CcArc {
            kappa: 8.0,
            phi: 0.7,
            length: 3.0 * l,
        };
        let want = whole.tip_frame();
        let got = chain.end_pose();
        assert!((got.translation.vector - want.translation.vector).norm() < 1e-15);
        assert!(got.rotation.angle_to(&want.rotation) < 1e-14);
        // Along the robot: segment 1 at fraction 0.5 is the whole arc at 1.5 l.
        let mid = chain.pose(1, Station::LengthFraction(0.5)).unwrap();
        let want = whole.frame(0.5);
        assert!((mid.translation.vector - want.translation.vector).norm() < 1e-15);
        assert!(mid.rotation.angle_to(&want.rotation) < 1e-14);
    }

    #[test]
    fn a_connector_and_a_twist_move_the_next_segment() {
        // Segment 0 bends 90° in x–z; the connector carries on 20 mm along +x; the next
        // segment, turned by 180° about the axis, bends back: its tip is at x = r + 0.02 + r,
        // z = r + r, pointing along +z again, with n turned by 180°.
        let r = 0.05;
        let quarter = CcArc {
            kappa: 1.0 / r,
            phi: 0.0,
            length: FRAC_PI_2 * r,
        };
        let m = Mounting {
            twist: PI,
            offset: 0.02,
        };
        let chain = Chain::new(vec![Configuration::Pcc(quarter); 2], vec![m.frame()]).unwrap();
        let end = chain.end_pose();
        let want = Vector3::new(2.0 * r + 0.02, 0.0, 2.0 * r);
        assert!(
            (end.translation.vector - want).norm() < 1e-15,
            "{}",
            end.translation.vector
        );
        let r_end = end.rotation.to_rotation_matrix();
        assert!((r_end.matrix().column(2) - Vector3::z()).norm() < 1e-15);
        // The end's rotation is Ry(90°)·Rz(180°)·Ry(90°): the tangent +z, the normal −x.
        let q = quarter.tip_frame();
        let want = q * m.frame() * q;
        assert!(end.rotation.angle_to(&want.rotation) < 1e-15);
        assert!((r_end.matrix().column(0) - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-15);
        // The base frame of segment 1 sits at the connector's end.
        let b = chain.base_frame(1).unwrap();
        assert!((b.translation.vector - Vector3::new(r + 0.02, 0.0, r)).norm() < 1e-15);
    }

    #[test]
    fn spline_chain_end_frames_converge_as_steps_to_the_eighth() {
        let (segments, mountings) = three_splines();
        let chain = Chain::new(segments.clone(), mountings.clone()).unwrap();
        // The reference: plain double reflection, 4 096 steps per segment.
        let mut reference = Frame::identity();
        for (k, c) in segments.iter().enumerate() {
            if k > 0 {
                reference *= mountings[k - 1];
            }
            let Configuration::Hermite(h) = c else {
                unreachable!()
            };
            reference *= rmf_at(h, 1.0, 4096);
        }
        let err = |steps: usize| {
            let end = chain.clone().with_frame_steps(steps).end_pose();
            // The positions differ only through the earlier segments' frame errors (rad)
            // times the lever arms beyond them (< 0.3 m).
            let angle = end.rotation.angle_to(&reference.rotation);
            let moved = (end.translation.vector - reference.translation.vector).norm();
            assert!(moved <= 0.3 * angle + 1e-15, "{moved:e} m at {angle:e} rad");
            angle
        };
        let (e4, e8, e16) = (err(4), err(8), err(16));
        // Eighth order: halving the step divides the error by 256 (within 25 %), down to
        // round-off (1e-15 rad of the 16-step walk).
        let ratio = e4 / e8;
        assert!(
            (192.0..320.0).contains(&ratio),
            "ratio {ratio}: {e4:e}, {e8:e}"
        );
        assert!(e16 < 1e-14, "{e16:e}");
        assert!(
            err(CHAIN_FRAME_STEPS) < 5e-10,
            "{:e}",
            err(CHAIN_FRAME_STEPS)
        );
        assert_eq!(
            chain.end_pose(),
            chain.clone().with_frame_steps(CHAIN_FRAME_STEPS).end_pose()
        );
        // Along a segment the extrapolated frame matches the plain one's limit too.
        let Configuration::Hermite(h) = segments[1] else {
            unreachable!()
        };
        for u in [0.0, 0.3, 0.77, 1.0] {
            // The spline's forward-difference walk is the generic one to round-off.
            let fast = hermite_rmf_at_extrapolated(&h, u, CHAIN_FRAME_STEPS);
            let a = rmf_at_extrapolated(&h, u, CHAIN_FRAME_STEPS);
            assert!(fast.rotation.angle_to(&a.rotation) < 1e-14, "u {u}");
            assert!((fast.translation.vector - a.translation.vector).norm() < 1e-17);
            let b = rmf_at(&h, u, 4096);
            assert!(a.rotation.angle_to(&b.rotation) < 2e-10, "u {u}");
        }
    }

    #[test]
    fn poses_along_the_chain_compose_base_frames() {
        let (segments, mountings) = three_splines();
        let chain = Chain::new(segments.clone(), mountings.clone()).unwrap();
        let bases = chain.base_frames();
        for (k, b) in bases.iter().enumerate() {
            assert_eq!(*b, chain.base_frame(k).unwrap());
        }
        // The end of segment k composed with its mounting is the base of segment k + 1.
        for k in 0..2 {
            let tip = chain.pose(k, Station::Parameter(1.0)).unwrap();
            let next = tip * mountings[k];
            assert!((next.translation.vector - bases[k + 1].translation.vector).norm() < 1e-15);
            assert!(next.rotation.angle_to(&bases[k + 1].rotation) < 1e-15);
        }
        let end = chain.pose(2, Station::LengthFraction(1.0)).unwrap();
        assert!(end.rotation.angle_to(&chain.end_pose().rotation) < 1e-15);
        // Frames along: fractions of the arc length, positions on the curves.
        let along = chain.frames_along(11);
        assert_eq!(along.len(), 33);
        for (k, f, frame) in &along {
            let c = &segments[*k];
            let u = parameter_at_length(c, *f);
            let local = bases[*k].inverse_transform_point(&Point3::from(frame.translation.vector));
            assert!((local - c.eval(u)).norm() < 1e-15, "segment {k} at {f}");
        }
        // Their rotations are the poses' (the same extrapolated walk), and a segment's last
        // frame composed with the mounting is the next one's first.
        for (k, f, frame) in &along {
            let pose = chain.pose(*k, Station::LengthFraction(*f)).unwrap();
            assert!(
                frame.rotation.angle_to(&pose.rotation) < 1e-15,
                "segment {k} at {f}"
            );
        }
        for k in 0..2 {
            let joined = along[11 * k + 10].2 * mountings[k];
            assert!(joined.rotation.angle_to(&along[11 * (k + 1)].2.rotation) < 1e-14);
        }
        // A parameter outside [0, 1] is clamped for every model.
        assert_eq!(
            chain.pose(0, Station::Parameter(1.5)).unwrap(),
            chain.pose(0, Station::Parameter(1.0)).unwrap()
        );
        assert_eq!(
            chain.pose(1, Station::Parameter(f64::NAN)).unwrap(),
            chain.base_frame(1).unwrap()
        );
        // A base frame moves the whole robot.
        let base = Frame::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.3, -1.0, 2.0),
        );
        let moved = chain.clone().with_base(base).unwrap();
        let want = base * chain.end_pose();
        let got = moved.end_pose();
        assert!((got.translation.vector - want.translation.vector).norm() < 1e-15);
        assert!(got.rotation.angle_to(&want.rotation) < 1e-15);
    }

    #[test]
    fn length_fractions_invert_the_arc_length() {
        let c = spline([0.045, 0.02, 0.07], [0.9, 0.3, 0.2], 0.11, 0.09);
        let total = c.arclen(1e-14);
        for &f in &[0.0, 1e-6, 0.1, 0.37, 0.5, 0.9, 1.0] {
            let u = parameter_at_length(&c, f);
            let s = arclen_between(&c, 0.0, u, 1e-14);
            assert!(
                (s - f * total).abs() < 2e-12 * total,
                "f {f}: {s} vs {}",
                f * total
            );
        }
        assert_eq!(parameter_at_length(&c, -1.0), 0.0);
        assert_eq!(parameter_at_length(&c, 2.0), 1.0);
        assert_eq!(parameter_at_length(&c, f64::NAN), 0.0);
        let arc = Configuration::Pcc(CcArc {
            kappa: 5.0,
            phi: 0.0,
            length: 0.1,
        });
        assert_eq!(parameter_at_length(&arc, 0.3), 0.3);
    }

    #[test]
    fn bad_chains_are_refused() {
        let (segments, mountings) = three_splines();
        assert_eq!(Chain::new(vec![], vec![]), Err(ChainError::Empty));
        let e = Chain::new(segments.clone(), vec![]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "3 segments need 2 mountings (one between each two), not 0"
        );
        let mut bad = mountings.clone();
        bad[1] = Mounting {
            twist: f64::NAN,
            offset: 0.0,
        }
        .frame();
        let e = Chain::new(segments.clone(), bad).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the mounting between segments 1 and 2 is not finite"
        );
        let mut chain = Chain::new(segments.clone(), mountings).unwrap();
        let e = chain.pose(3, Station::Parameter(0.5)).unwrap_err();
        assert_eq!(
            e.to_string(),
            "segment 3 does not exist: the robot has 3 (0 to 2)"
        );
        assert!(chain.set_segment(5, segments[0]).is_err());
        chain.set_segment(2, segments[0]).unwrap();
        assert_eq!(chain.segments()[2], segments[0]);
    }
}
