//! Condensing surface paths to a backbone and a reference tip frame (paper eqs. 1, 14–16).

use crate::{Frame, Point3, UnitVector3, Vector3};
use nalgebra::{Matrix3, SymmetricEigen, Unit};

/// Why a sample cannot be condensed to a backbone and reference frame.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BackboneError {
    /// A path's tip point is a missing marker.
    #[error("path {path}'s tip point (point {point}) is missing: the reference tip frame needs every path's tip point")]
    MissingTip {
        /// Path number.
        path: usize,
        /// Index of the tip point.
        point: usize,
    },
    /// The tip points do not span a plane (they coincide or are collinear).
    #[error("the paths' tip points are collinear or coincide, so their plane (the reference tip tangent) is undefined")]
    DegenerateTip,
    /// Too few points to estimate a tangent.
    #[error("the backbone has {0} point(s); at least 2 are needed")]
    TooFewPoints(usize),
    /// Every point of the backbone is the same point: it has no length.
    #[error(
        "all {0} backbone points coincide: the backbone has no length (a stuck marker, or a \
             sample written with one point repeated)"
    )]
    ZeroLength(usize),
    /// The backbone's last points coincide, so they give no tip tangent.
    #[error("the backbone's last points coincide, so they give no tip tangent; remove repeated tip points or give `tip_frame`")]
    ZeroTangent,
    /// The sample is a robot's: it has no one-actuator geometry of its own.
    #[error("the sample is a robot of {0} segment(s): its geometry is in `segments`, each fitted in its own base frame (a robot fit), not as one actuator")]
    RobotSample(usize),
}

/// A backbone curve: points base → tip `[m]` (paper eq. 1).
#[derive(Clone, Debug, PartialEq)]
pub struct Backbone {
    /// The points, base first. Indices where every path's marker is missing are left out.
    pub points: Vec<Point3>,
}

/// Where the reference tip tangent came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TangentSource {
    /// The normal of the plane through the paths' tip points (paper eq. 14).
    Paths,
    /// A measured 6-DoF tip pose (`tip_frame`).
    TipFrame,
    /// Estimated from the backbone's last three points (see [`ReferenceFrame::from_backbone`]).
    Backbone,
}

/// The reference frame at the tip that the models' tip frames are compared with (eqs. 14–16).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceFrame {
    /// Reference tip tangent t_ref.
    pub t: UnitVector3,
    /// Reference tip normal n_ref, when the data defines one.
    pub n: Option<UnitVector3>,
    /// Reference tip binormal b_ref = t_ref × n_ref, when n_ref exists.
    pub b: Option<UnitVector3>,
    /// Where t_ref came from.
    pub source: TangentSource,
}

impl Backbone {
    /// The length of the polyline through the points `[m]` (the backbone's arc length, to the
    /// sampling's chord error).
    pub fn length(&self) -> f64 {
        crate::fit::polyline_length(&self.points)
    }

    /// The backbone of k ≥ 1 surface paths of equal length: pᵢ = mean over paths of pᵏᵢ
    /// (paper eq. 1). `None` entries are missing markers.
    ///
    /// A missing marker is left out of the mean at its index. Because the paths surround the
    /// backbone, the plain mean of the remaining markers would be pulled toward them (by up to
    /// half the actuator's radius for one of three missing); so each remaining marker is first
    /// corrected by its path's offset from the backbone, interpolated linearly (in the point
    /// index) between the nearest indices where every marker is present. With no such index the
    /// plain mean is used. An index with every marker missing is dropped from the backbone.
    pub fn from_paths(paths: &[Vec<Option<Point3>>]) -> Backbone {
        let n = paths.iter().map(Vec::len).max().unwrap_or(0);
        let at = |k: usize, i: usize| paths[k].get(i).copied().flatten();
        let complete: Vec<bool> = (0..n)
            .map(|i| (0..paths.len()).all(|k| at(k, i).is_some()))
            .collect();
        let mean_of = |i: usize| {
            let sum: Vector3 = (0..paths.len())
                .filter_map(|k| at(k, i))
                .map(|p| p.coords)
                .sum();
            Point3::from(sum / paths.len() as f64)
        };
        // Offsets of each path from the backbone at the complete indices.
        let offset = |k: usize, i: usize| at(k, i).map(|p| p - mean_of(i)).unwrap_or_default();
        let mut points = Vec::with_capacity(n);
        for i in 0..n {
            if complete[i] {
                points.push(mean_of(i));
                continue;
            }
            let present: Vec<usize> = (0..paths.len()).filter(|&k| at(k, i).is_some()).collect();
            if present.is_empty() {
                continue;
            }
            let before = (0..i).rev().find(|&j| complete[j]);
            let after = (i + 1..n).find(|&j| complete[j]);
            let mut sum = Vector3::zeros();
            for &k in &present {
                let p = at(k, i).unwrap_or_default();
                let o = match (before, after) {
                    (Some(a), Some(b)) => {
                        let w = (i - a) as f64 / (b - a) as f64;
                        offset(k, a) * (1.0 - w) + offset(k, b) * w
                    }
                    (Some(a), None) => offset(k, a),
                    (None, Some(b)) => offset(k, b),
                    (None, None) => Vector3::zeros(),
                };
                sum += p.coords - o;
            }
            points.push(Point3::from(sum / present.len() as f64));
        }
        Backbone { points }
    }

    /// The tip point, if the backbone has any point.
    pub fn tip(&self) -> Option<Point3> {
        self.points.last().copied()
    }
}

impl ReferenceFrame {
    /// The reference tip frame from the paths' tip points and the backbone tip (eqs. 14–16).
    ///
    /// `t_ref = unit((p⁰ₙ − p¹ₙ) × (p⁰ₙ − p²ₙ))` for three paths; for k > 3 paths the normal of the
    /// least-squares plane through the k tip points, oriented like the three-path formula (along
    /// the Newell normal of the counter-clockwise tip polygon). `n_ref = unit(pₙ − p⁰ₙ)` made
    /// orthogonal to `t_ref`; `b_ref = t_ref × n_ref`.
    pub fn from_tip_points(tips: &[Point3], backbone_tip: &Point3) -> Result<Self, BackboneError> {
        if tips.len() < 3 {
            return Err(BackboneError::DegenerateTip);
        }
        let scale = tips
            .iter()
            .map(|p| (p - tips[0]).norm())
            .fold(0.0, f64::max);
        let t = if tips.len() == 3 {
            (tips[0] - tips[1]).cross(&(tips[0] - tips[2]))
        } else {
            let mut newell = Vector3::zeros();
            for (j, p) in tips.iter().enumerate() {
                newell += p.coords.cross(&tips[(j + 1) % tips.len()].coords);
            }
            let centre: Vector3 =
                tips.iter().map(|p| p.coords).sum::<Vector3>() / tips.len() as f64;
            let mut cov = Matrix3::zeros();
            for p in tips {
                let d = p.coords - centre;
                cov += d * d.transpose();
            }
            let eig = SymmetricEigen::new(cov);
            let k = eig.eigenvalues.imin();
            let normal: Vector3 = eig.eigenvectors.column(k).into_owned();
            if normal.dot(&newell) < 0.0 {
                -normal * newell.norm()
            } else {
                normal * newell.norm()
            }
        };
        if t.norm().is_nan() || t.norm() <= 1e-12 * scale * scale {
            return Err(BackboneError::DegenerateTip);
        }
        let t = Unit::new_normalize(t);
        let radial = backbone_tip - tips[0];
        let radial = radial - t.into_inner() * t.dot(&radial);
        let (n, b) = if radial.norm() > 1e-12 * scale.max(f64::MIN_POSITIVE) {
            let n = Unit::new_normalize(radial);
            (Some(n), Some(Unit::new_normalize(t.cross(&n))))
        } else {
            (None, None)
        };
        Ok(ReferenceFrame {
            t,
            n,
            b,
            source: TangentSource::Paths,
        })
    }

    /// The reference frame of a measured tip pose: t, n, b are the frame's third, first and
    /// second columns.
    pub fn from_tip_frame(frame: &Frame) -> Self {
        let r = frame.rotation.to_rotation_matrix();
        let col = |j: usize| Unit::new_normalize(r.matrix().column(j).into_owned());
        ReferenceFrame {
            t: col(2),
            n: Some(col(0)),
            b: Some(col(1)),
            source: TangentSource::TipFrame,
        }
    }

    /// The reference tangent estimated from a backbone alone; no normal or binormal.
    ///
    /// The tangent is the end derivative of the quadratic that interpolates the last three
    /// points with chord-length parameters. Measured on a 52° arc of 0.1 m its angle error is
    /// 2.5e-4 rad with 10 points, 2.7e-5 with 20 and 3.1e-6 with 40: order 3 on an arc (equal
    /// chords), O(h²) for a general shape (asserted in the tests).
    /// With two points, the last chord.
    pub fn from_backbone(points: &[Point3]) -> Result<Self, BackboneError> {
        let n = points.len();
        if n < 2 {
            return Err(BackboneError::TooFewPoints(n));
        }
        if points.iter().all(|p| *p == points[0]) {
            return Err(BackboneError::ZeroLength(n));
        }
        let chord = points[n - 1] - points[n - 2];
        let mut t = chord;
        if n >= 3 {
            let (p0, p1, p2) = (points[n - 3], points[n - 2], points[n - 1]);
            let (h0, h1) = ((p1 - p0).norm(), (p2 - p1).norm());
            if h0 > 0.0 && h1 > 0.0 {
                let h = h0 + h1;
                t = p0.coords * (h1 / (h0 * h)) - p1.coords * (h / (h0 * h1))
                    + p2.coords * ((h0 + 2.0 * h1) / (h * h1));
            }
        }
        if t.norm().is_nan() || t.norm() <= 0.0 {
            return Err(BackboneError::ZeroTangent);
        }
        Ok(ReferenceFrame {
            t: Unit::new_normalize(t),
            n: None,
            b: None,
            source: TangentSource::Backbone,
        })
    }
}
