//! Fitting a robot sample: every segment in its own measured base frame, and the chain rebuilt from
//! the fitted tip frames (`docs/robot.md`, "Fitting a robot sample": the *per segment* and the
//! *chained* judgement).

use crate::frames::frame_from_nt;
use crate::robot::frame_is_finite;
use crate::{
    angle_between, fit_sample, frame_from_column_major, frame_to_column_major, BackboneError,
    Configuration, Curve, FitError, FitOptions, Frame, Model, Point3, ReferenceFrame, Sample,
    SampleFit, TipErrors, Vector3,
};

/// One segment's fit: the one-actuator fit in its own base frame, and that frame.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SegmentFit {
    /// The fit of the segment's points mapped into its base frame (its own judgement).
    #[serde(flatten)]
    pub fit: SampleFit,
    /// The segment's measured base frame in the robot's base frame, 4×4 column-major.
    pub base_frame: [f64; 16],
    /// The measured mounting below the segment, M_k = T_tip,ref(k−1)⁻¹ · T_base(k) (the data's
    /// tip frame of the segment before, to this one's base), 4×4 column-major; absent for
    /// segment 0. With it the chain can be rebuilt from the fits file alone: segment k's base
    /// = segment k − 1's fitted tip frame · M_k.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mounting: Option<[f64; 16]>,
}

/// The chained judgement: the robot rebuilt from the segments' fitted tip frames and the
/// measured mountings, against the data (SI: metres; angles in degrees).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChainJudgement {
    /// Distance of the chained model's end from the robot's measured end `[m]`.
    pub tip_position_error: f64,
    /// Angles between the chained end frame's t, n, b and the measured ones `[deg]`.
    pub tip_error_deg: TipErrors,
    /// Mean distance of every backbone point of every segment from its segment's chained model
    /// curve `[m]`.
    pub mean_deviation: f64,
    /// The largest of those distances `[m]`.
    pub max_deviation: f64,
}

/// A robot sample's fits with one model.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobotFit {
    /// Per segment, base first.
    pub segments: Vec<SegmentFit>,
    /// The chain rebuilt from the fits.
    pub chain: ChainJudgement,
}

/// Why a robot sample could not be fitted.
#[derive(Debug, thiserror::Error)]
pub enum RobotFitError {
    /// No segments.
    #[error("a robot sample needs at least one segment")]
    Empty,
    /// One segment's fit failed.
    #[error("segment {segment}: {source}")]
    Fit {
        /// The segment.
        segment: usize,
        /// Why.
        source: FitError,
    },
    /// A segment's base or tip frame cannot be measured from its data.
    #[error("segment {segment}: {message}")]
    Frame {
        /// The segment.
        segment: usize,
        /// What is missing and what would do.
        message: String,
    },
    /// Configurations given for another number of segments than the sample has.
    #[error("{configurations} configurations for a robot sample of {segments} segments")]
    Count {
        /// Configurations given.
        configurations: usize,
        /// The sample's segments.
        segments: usize,
    },
    /// A segment's base section does not meet the previous segment's end: the mounting between
    /// them is not a rotation about the axis and an axial offset.
    #[error(
        "segment {segment}: its base section does not meet segment {prev}'s end: the mounting \
         between them is off the axis by {:.3} mm and tilted by {tilt_deg:.2}° (a mounting is a \
         rotation about the axis and an axial offset; accepted are {:.3} mm ({:.0} % of segment \
         {prev}'s backbone length) and {MOUNTING_TILT_TOLERANCE_DEG}°): are the segments in \
         order, base first, and in one frame?",
        lateral * 1e3, tolerance * 1e3, MOUNTING_LATERAL_TOLERANCE * 100.0,
        prev = segment - 1
    )]
    Mounting {
        /// The segment whose base is off.
        segment: usize,
        /// Distance of its base origin from the previous segment's tip axis `[m]`.
        lateral: f64,
        /// Angle between its base tangent and the previous segment's tip tangent `[deg]`.
        tilt_deg: f64,
        /// The lateral distance accepted `[m]`.
        tolerance: f64,
    },
}

/// The largest lateral offset of a measured mounting accepted, as a fraction of the previous
/// segment's backbone length: a connector is concentric, and markers a few per cent off are
/// noise, not a robot.
pub const MOUNTING_LATERAL_TOLERANCE: f64 = 0.02;
/// The largest tilt of a measured mounting accepted `[deg]`.
pub const MOUNTING_TILT_TOLERANCE_DEG: f64 = 3.0;

/// Fits `model` to every segment of a robot sample (`sample.segments`) with [`fit_chain`], the
/// segments' `base_frame` keys standing in for the measured base frames where given.
///
/// # Errors
/// [`RobotFitError::Empty`] for a one-actuator sample; otherwise as [`fit_chain`].
pub fn fit_robot_sample(
    sample: &Sample,
    model: Model,
    options: &FitOptions,
) -> Result<RobotFit, RobotFitError> {
    let segments: Vec<Sample> = (0..sample.segments.len())
        .filter_map(|k| sample.segment_sample(k))
        .collect();
    let bases: Vec<Option<Frame>> = sample.segments.iter().map(|s| s.base_frame).collect();
    fit_chain(&segments, &bases, model, options)
}

/// The measured base frame of a segment from its paths (robot frame): the frame of its first
/// section by eqs. 14–16 applied to the first point of each path (t normal to the section, n
/// from path 0 toward the backbone, b = t × n), at the paths' mean first point.
///
/// # Errors
/// Why it cannot be measured: fewer than 3 paths, a missing first marker, a degenerate section.
pub fn segment_base_frame(sample: &Sample) -> Result<Frame, String> {
    if sample.paths.len() < 3 {
        return Err(format!(
            "{} surface paths: measuring a segment's base frame takes 3 or more (or give its \
             base_frame)",
            sample.paths.len()
        ));
    }
    let firsts: Vec<Point3> = sample
        .paths
        .iter()
        .enumerate()
        .map(|(j, p)| {
            p.first()
                .copied()
                .flatten()
                .ok_or_else(|| format!("path {j} has no first point: its base marker is missing"))
        })
        .collect::<Result<_, _>>()?;
    let centre =
        Point3::from(firsts.iter().map(|p| p.coords).sum::<Vector3>() / firsts.len() as f64);
    let r = ReferenceFrame::from_tip_points(&firsts, &centre)
        .map_err(|e: BackboneError| format!("its base section: {e}"))?;
    frame_of(&r, &centre).ok_or_else(|| "its base section defines no normal".into())
}

/// The tip frame of a measured backbone (in its segment's base frame: the base at the identity)
/// carried from the base by the double reflection method: the frame a segment without twist
/// has at its tip, where its data give no normal there (a backbone without paths or
/// `tip_frame`). Tangents by second-order differences with chord-length parameters (so uneven
/// spacing, e.g. from missing markers, keeps the order): central inside, and at the two ends
/// the end derivative of [`ReferenceFrame::from_backbone`]; `None` for fewer than 2 distinct
/// points.
pub fn backbone_tip_frame(points: &[Point3]) -> Option<Frame> {
    let m = points.len();
    if m < 2 {
        return None;
    }
    let reversed: Vec<Point3> = points.iter().rev().copied().collect();
    let first = -ReferenceFrame::from_backbone(&reversed)
        .ok()?
        .t
        .into_inner();
    let last = ReferenceFrame::from_backbone(points).ok()?.t.into_inner();
    let mut tangents = Vec::with_capacity(m);
    tangents.push(first);
    for i in 1..m - 1 {
        let (a, b) = (points[i] - points[i - 1], points[i + 1] - points[i]);
        let (h0, h1) = (a.norm(), b.norm());
        if !(h0 > 0.0 && h1 > 0.0) {
            return None;
        }
        // The derivative at the middle point of the quadratic through the three.
        let d = a * (h1 / (h0 * (h0 + h1))) + b * (h0 / (h1 * (h0 + h1)));
        tangents.push(d.try_normalize(0.0)?);
    }
    tangents.push(last);
    let base = Frame::from_parts(points[0].coords.into(), Frame::identity().rotation);
    crate::double_reflection(points, &tangents, &base).pop()
}

/// Base frames from a robot description's mountings for the segments of a robot sample that
/// carry neither paths nor a `base_frame` (backbone-only data, where the mounting cannot be
/// measured): segment k's base is segment k − 1's base composed with its tip frame (the data's
/// `tip_frame` or reference frame where it has a normal, else [`backbone_tip_frame`] of its
/// backbone) and the mounting `mountings[k]` (its transform in the previous segment's tip frame;
/// `mountings[0]` is not used). The other segments keep what they have; `sample` is changed in
/// place.
///
/// # Errors
/// A segment count other than the mountings', or a segment whose tip frame cannot be
/// determined, naming the segment.
pub fn apply_mountings(sample: &mut Sample, mountings: &[Frame]) -> Result<(), String> {
    if sample.segments.len() != mountings.len() {
        return Err(format!(
            "{} segments, but the robot description has {}",
            sample.segments.len(),
            mountings.len()
        ));
    }
    let mut base = sample.segments[0]
        .base_frame
        .unwrap_or_else(Frame::identity);
    for (k, mounting) in mountings.iter().enumerate().skip(1) {
        let seg = &sample.segments[k];
        let measured = if let Some(b) = seg.base_frame {
            Some(b)
        } else if seg.paths.len() >= 3 {
            Some(
                segment_base_frame(&sample.segment_sample(k).expect("segment"))
                    .map_err(|e| format!("segment {k}: {e}"))?,
            )
        } else {
            None
        };
        base = match measured {
            Some(b) => b,
            None => {
                let previous = into_frame(&sample.segment_sample(k - 1).expect("segment"), &base);
                let tip = local_tip_frame(&previous)
                    .map_err(|e| format!("segment {}: its tip frame: {e}", k - 1))?;
                let b = base * tip * mounting;
                sample.segments[k].base_frame = Some(b);
                b
            }
        };
    }
    Ok(())
}

/// A segment's tip frame in its own base frame from its data: the reference frame at the
/// backbone's tip where it has a normal, else the backbone carried by double reflection.
fn local_tip_frame(local: &Sample) -> Result<Frame, String> {
    let (backbone, reference) = local.condense().map_err(|e| e.to_string())?;
    let tip = *backbone.points.last().ok_or("no backbone")?;
    frame_of(&reference, &tip)
        .or_else(|| backbone_tip_frame(&backbone.points))
        .ok_or_else(|| "the backbone has fewer than 2 distinct points".into())
}

/// The frame [n, t × n, t] at `origin` of a reference frame with a normal.
fn frame_of(r: &ReferenceFrame, origin: &Point3) -> Option<Frame> {
    Some(frame_from_nt(origin, &r.n?.into_inner(), &r.t.into_inner()))
}

/// `sample` with every point and frame mapped by `frame`⁻¹ (into the segment's base frame).
fn into_frame(sample: &Sample, frame: &Frame) -> Sample {
    let inv = frame.inverse();
    let mut local = sample.clone();
    for path in &mut local.paths {
        for p in path.iter_mut().flatten() {
            *p = inv * *p;
        }
    }
    if let Some(b) = &mut local.backbone {
        for p in b.iter_mut() {
            *p = inv * *p;
        }
    }
    if let Some(t) = &mut local.tip_frame {
        *t = inv * *t;
    }
    local.gravity = inv.rotation * sample.gravity;
    local
}

/// A segment as its data give it: its base frame in the robot frame, its data mapped into that
/// frame, condensed, and the data's tip point there.
struct MeasuredSegment {
    base: Frame,
    local: Sample,
    backbone: crate::Backbone,
    reference: ReferenceFrame,
    tip: Point3,
}

/// The segments' base frames (`bases[k]` where given, else measured; segment 0's defaults to
/// the identity) and their data in those frames, condensed.
fn measure(
    segments: &[Sample],
    bases: &[Option<Frame>],
) -> Result<Vec<MeasuredSegment>, RobotFitError> {
    if segments.is_empty() {
        return Err(RobotFitError::Empty);
    }
    let mut measured = Vec::with_capacity(segments.len());
    for (k, s) in segments.iter().enumerate() {
        let base = match bases.get(k).copied().flatten() {
            Some(b) if !frame_is_finite(&b) => {
                return Err(RobotFitError::Frame {
                    segment: k,
                    message: "the given base frame is not finite".into(),
                })
            }
            Some(b) => b,
            None if k == 0 => Frame::identity(),
            None => segment_base_frame(s).map_err(|message| RobotFitError::Frame {
                segment: k,
                message,
            })?,
        };
        let local = into_frame(s, &base);
        let (backbone, reference) = local.condense().map_err(|e| RobotFitError::Fit {
            segment: k,
            source: e.into(),
        })?;
        let tip = *backbone.points.last().ok_or_else(|| RobotFitError::Fit {
            segment: k,
            source: FitError::Degenerate("the backbone is not usable".into()),
        })?;
        measured.push(MeasuredSegment {
            base,
            local,
            backbone,
            reference,
            tip,
        });
    }
    Ok(measured)
}

/// The measured mountings M_k = T_tip,ref(k−1)⁻¹ · T_base(k) (k = 1, …), each checked to be a
/// rotation about the axis and an axial offset within the tolerances.
fn measured_mountings(measured: &[MeasuredSegment]) -> Result<Vec<Frame>, RobotFitError> {
    let mut mountings = Vec::with_capacity(measured.len().saturating_sub(1));
    for k in 1..measured.len() {
        let prev = &measured[k - 1];
        // Backbone-only data: the tip frame of the untwisted backbone (double reflection).
        let reference_tip = frame_of(&prev.reference, &prev.tip)
            .or_else(|| backbone_tip_frame(&prev.backbone.points))
            .ok_or_else(|| RobotFitError::Frame {
                segment: k - 1,
                message: "its backbone has fewer than 2 distinct points: its tip frame is \
                          undetermined"
                    .into(),
            })?;
        let mounting = (prev.base * reference_tip).inverse() * measured[k].base;
        let lateral = mounting.translation.vector.xy().norm();
        let tilt_deg =
            angle_between(&(mounting.rotation * Vector3::z()), &Vector3::z()).to_degrees();
        let tolerance = MOUNTING_LATERAL_TOLERANCE * prev.backbone.length();
        if !(lateral <= tolerance && tilt_deg <= MOUNTING_TILT_TOLERANCE_DEG) {
            return Err(RobotFitError::Mounting {
                segment: k,
                lateral,
                tilt_deg,
                tolerance,
            });
        }
        mountings.push(mounting);
    }
    Ok(mountings)
}

/// The chained judgement of `configs` (one per segment, in its own base frame) with tip frames
/// `tips`, chained on the measured `mountings`, against the measured segments.
fn chained_judgement(
    measured: &[MeasuredSegment],
    mountings: &[Frame],
    configs: &[Configuration],
    tips: &[Frame],
    options: &FitOptions,
) -> ChainJudgement {
    let mut chained = measured[0].base;
    let (mut sum, mut count, mut max) = (0.0, 0usize, 0.0f64);
    for (k, (m, config)) in measured.iter().zip(configs).enumerate() {
        if k > 0 {
            chained = chained * tips[k - 1] * mountings[k - 1];
        }
        let accuracy = options.relative_accuracy * m.backbone.length();
        // The data's backbone in the robot frame, against the chained curve.
        let to_chained = chained.inverse() * m.base;
        for p in &m.backbone.points {
            let d = config.nearest(&(to_chained * *p), accuracy).distance;
            sum += d;
            max = max.max(d);
            count += 1;
        }
    }
    let last = measured.len() - 1;
    let end = &measured[last];
    let model_end = chained * tips[last];
    let data_tip = end.base * end.tip;
    let r_model = model_end.rotation.to_rotation_matrix();
    let col = |j: usize| r_model.matrix().column(j).into_owned();
    let rot = end.base.rotation;
    let reference_end = &end.reference;
    let tip_error_deg = TipErrors {
        tangent: angle_between(&col(2), &(rot * reference_end.t.into_inner())).to_degrees(),
        normal: reference_end
            .n
            .map(|n| angle_between(&col(0), &(rot * n.into_inner())).to_degrees()),
        binormal: reference_end
            .b
            .map(|b| angle_between(&col(1), &(rot * b.into_inner())).to_degrees()),
    };
    ChainJudgement {
        tip_position_error: (model_end.translation.vector - data_tip.coords).norm(),
        tip_error_deg,
        mean_deviation: sum / count as f64,
        max_deviation: max,
    }
}

/// Fits `model` to every segment of a robot sample (`segments`, base first, all in the robot's
/// base frame) in its own base frame, and judges the chain rebuilt from the fits.
///
/// Segment k's base frame is `bases[k]` when given (`Some`), else measured from its paths
/// ([`segment_base_frame`]); segment 0's defaults to the identity. The chain: segment k's base
/// is segment k − 1's *fitted* tip frame composed with the measured mounting
/// M_k = T_tip,ref(k−1)⁻¹ · T_base(k) (T_tip,ref the data's tip frame: the backbone's tip with
/// the reference t, n of eqs. 14–16); its end is compared with the data's end frame, and every
/// backbone point with its segment's chained model curve.
///
/// # Errors
/// [`RobotFitError`], naming the segment.
pub fn fit_chain(
    segments: &[Sample],
    bases: &[Option<Frame>],
    model: Model,
    options: &FitOptions,
) -> Result<RobotFit, RobotFitError> {
    let measured = measure(segments, bases)?;
    let mut fits = Vec::with_capacity(segments.len());
    let mut configs = Vec::with_capacity(segments.len());
    let mut tips = Vec::with_capacity(segments.len());
    for (k, m) in measured.iter().enumerate() {
        let fit = fit_sample(&m.local, model, options)
            .map_err(|source| RobotFitError::Fit { segment: k, source })?;
        let unusable = |what: &str| RobotFitError::Fit {
            segment: k,
            source: FitError::Degenerate(format!("the fit's {what} is not usable")),
        };
        configs.push(
            fit.params
                .configuration()
                .ok_or_else(|| unusable("configuration"))?,
        );
        tips.push(frame_from_column_major(&fit.tip_frame).ok_or_else(|| unusable("tip frame"))?);
        fits.push(SegmentFit {
            fit,
            base_frame: frame_to_column_major(&m.base),
            mounting: None,
        });
    }
    let mountings = measured_mountings(&measured)?;
    for (k, mounting) in mountings.iter().enumerate() {
        fits[k + 1].mounting = Some(frame_to_column_major(mounting));
    }
    Ok(RobotFit {
        segments: fits,
        chain: chained_judgement(&measured, &mountings, &configs, &tips, options),
    })
}

/// Given configurations (one per segment, each in its own base frame — a prediction, say)
/// judged against a robot sample's data as [`fit_chain`] judges the fitted ones: per segment
/// (its own shape, in its measured base frame) and chained on the measured mountings.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainedEvaluation {
    /// Per segment, base first: its configuration against its own data.
    pub segments: Vec<crate::Evaluation>,
    /// The chain rebuilt from the configurations' tip frames and the measured mountings.
    pub chain: ChainJudgement,
    /// The measured mountings M_k (k = 1, …).
    pub mountings: Vec<Frame>,
}

/// Judges `configs` (one per segment of the robot sample `sample`, each in the segment's own
/// base frame) against the sample's data: every segment on its measured base, and the chain
/// rebuilt from the configurations' tip frames (the spline's by double reflection with
/// `options.frame_steps`) on the measured mountings, as [`fit_chain`] judges fits.
///
/// # Errors
/// Options out of range, a configuration count other than the segment count
/// ([`RobotFitError::Count`]), or what [`fit_chain`] reports for the data.
pub fn judge_chain(
    sample: &Sample,
    configs: &[Configuration],
    options: &FitOptions,
) -> Result<ChainedEvaluation, RobotFitError> {
    let segments: Vec<Sample> = (0..sample.segments.len())
        .filter_map(|k| sample.segment_sample(k))
        .collect();
    let bases: Vec<Option<Frame>> = sample.segments.iter().map(|s| s.base_frame).collect();
    options
        .check()
        .map_err(|source| RobotFitError::Fit { segment: 0, source })?;
    if configs.len() != sample.segments.len() {
        return Err(RobotFitError::Count {
            configurations: configs.len(),
            segments: sample.segments.len(),
        });
    }
    let measured = measure(&segments, &bases)?;
    let tips: Vec<Frame> = configs
        .iter()
        .map(|c| c.frames(&[1.0], options.frame_steps)[0])
        .collect();
    let mountings = measured_mountings(&measured)?;
    let per_segment = measured
        .iter()
        .zip(configs.iter().zip(&tips))
        .map(|(m, (c, tip))| {
            crate::evaluate(
                c,
                tip,
                &m.backbone,
                &m.reference,
                options.relative_accuracy * m.backbone.length(),
            )
        })
        .collect();
    Ok(ChainedEvaluation {
        segments: per_segment,
        chain: chained_judgement(&measured, &mountings, configs, &tips, options),
        mountings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{surface_paths, CcArc, Chain, Configuration, Mounting};
    use std::f64::consts::PI;

    /// Three PCC segments chained with twists and connectors, as robot-frame surface paths.
    fn arc_robot() -> (Vec<CcArc>, Vec<Frame>, Vec<Sample>) {
        let arcs = vec![
            CcArc {
                kappa: 9.0,
                phi: 0.3,
                length: 0.1,
            },
            CcArc {
                kappa: 14.0,
                phi: -1.0,
                length: 0.1,
            },
            CcArc {
                kappa: 6.0,
                phi: 2.0,
                length: 0.1,
            },
        ];
        let m = Mounting {
            twist: PI / 3.0,
            offset: 0.01,
        }
        .frame();
        let chain = Chain::new(
            arcs.iter().map(|a| Configuration::Pcc(*a)).collect(),
            vec![m; 2],
        )
        .unwrap();
        let bases = chain.base_frames();
        let samples = arcs
            .iter()
            .zip(&bases)
            .enumerate()
            .map(|(k, (a, base))| {
                let paths = surface_paths(a, 0.0175, 3, 30, 256)
                    .into_iter()
                    .map(|p| p.into_iter().map(|x| base * x).collect())
                    .collect();
                Sample::from_paths(format!("segment-{k}"), paths)
            })
            .collect();
        (arcs, bases, samples)
    }

    #[test]
    fn exact_arcs_chain_back_exactly_with_pcc() {
        let (arcs, bases, samples) = arc_robot();
        // The measured base frames are the chain's.
        for (k, s) in samples.iter().enumerate().skip(1) {
            let b = segment_base_frame(s).unwrap();
            assert!((b.translation.vector - bases[k].translation.vector).norm() < 1e-15);
            assert!(
                b.rotation.angle_to(&bases[k].rotation) < 1e-13,
                "segment {k}"
            );
        }
        let fit = fit_chain(&samples, &[], Model::Pcc, &FitOptions::default()).unwrap();
        for (k, s) in fit.segments.iter().enumerate() {
            let crate::Params::Pcc { kappa, .. } = s.fit.params else {
                panic!()
            };
            assert!((kappa - arcs[k].kappa).abs() < 1e-9 * arcs[k].kappa);
            assert!(s.fit.mean_deviation < 1e-12);
        }
        let c = &fit.chain;
        assert!(c.tip_position_error < 1e-12, "{:e}", c.tip_position_error);
        assert!(c.tip_error_deg.tangent < 1e-9);
        assert!(c.tip_error_deg.normal.unwrap() < 1e-9);
        assert!(c.mean_deviation < 1e-12 && c.max_deviation < 1e-12);
    }

    /// A robot sample of the arc robot's segments.
    fn arc_robot_sample() -> (Vec<CcArc>, Sample) {
        let (arcs, _, samples) = arc_robot();
        let mut robot = Sample::from_paths("robot", Vec::new());
        robot.segments = samples
            .into_iter()
            .map(|s| crate::Segment {
                paths: s.paths,
                ..Default::default()
            })
            .collect();
        (arcs, robot)
    }

    #[test]
    fn given_configurations_are_judged_as_fits_are_and_their_errors_propagate() {
        let (arcs, robot) = arc_robot_sample();
        let options = FitOptions::default();
        let exact: Vec<Configuration> = arcs.iter().map(|a| Configuration::Pcc(*a)).collect();
        let e = judge_chain(&robot, &exact, &options).unwrap();
        let m = Mounting {
            twist: PI / 3.0,
            offset: 0.01,
        }
        .frame();
        assert_eq!(e.mountings.len(), 2);
        for got in &e.mountings {
            assert!((got.translation.vector - m.translation.vector).norm() < 1e-14);
            assert!(got.rotation.angle_to(&m.rotation) < 1e-12);
        }
        assert!(
            e.chain.tip_position_error < 1e-12,
            "{:e}",
            e.chain.tip_position_error
        );
        assert!(e.chain.mean_deviation < 1e-12);
        assert!(e.segments.iter().all(|s| s.mean_deviation < 1e-12));
        // The fits' chained judgement, from their configurations.
        let fit = fit_robot_sample(&robot, Model::Pcc, &options).unwrap();
        let fitted: Vec<Configuration> = fit
            .segments
            .iter()
            .map(|s| s.fit.params.configuration().unwrap())
            .collect();
        let again = judge_chain(&robot, &fitted, &options).unwrap();
        assert_eq!(again.chain, fit.chain);
        // Segment 0 bent 1° too little: its own error is small, the end's grows by the lever.
        let mut off = exact.clone();
        let a0 = arcs[0];
        off[0] = Configuration::Pcc(CcArc {
            kappa: a0.kappa - 1f64.to_radians() / a0.length,
            ..a0
        });
        let e = judge_chain(&robot, &off, &options).unwrap();
        assert!(e.segments[1].mean_deviation < 1e-12 && e.segments[2].mean_deviation < 1e-12);
        let own = e.segments[0].tip_position_error;
        assert!(own > 1e-4, "{own:e}");
        assert!(
            e.chain.tip_position_error > 2.0 * own,
            "{:e} vs {own:e}",
            e.chain.tip_position_error
        );
        // The rest of the robot turned by 1° about segment 0's bending axis: its end tangent by
        // at most that.
        let t = e.chain.tip_error_deg.tangent;
        assert!(t > 0.1 && t <= 1.0 + 1e-9, "{t}");
        // A configuration count other than the segments' is refused.
        let err = judge_chain(&robot, &exact[..2], &options)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("2 configurations for a robot sample of 3 segments"),
            "{err}"
        );
    }

    /// The arcs' backbones (robot frame, `n` points each) without paths, and the mounting.
    fn backbone_robot(n: usize) -> (Vec<CcArc>, Vec<Frame>, Sample, Frame) {
        let (arcs, bases, _) = arc_robot();
        let segments = arcs
            .iter()
            .zip(&bases)
            .map(|(a, base)| crate::Segment {
                paths: Vec::new(),
                backbone: Some(
                    (0..n)
                        .map(|i| base * a.eval(i as f64 / (n - 1) as f64))
                        .collect(),
                ),
                tip_frame: None,
                base_frame: None,
            })
            .collect();
        let m = Mounting {
            twist: PI / 3.0,
            offset: 0.01,
        }
        .frame();
        (arcs, bases, Sample::from_segments("robot", segments), m)
    }

    #[test]
    fn a_backbone_carried_by_double_reflection_ends_in_the_arc_frame_at_second_order() {
        let (_, bases, _, m) = backbone_robot(2);
        // The arc's exact tip frame in its base frame: the next base with the mounting undone.
        let exact = bases[0].inverse() * bases[1] * m.inverse();
        let mut errors = Vec::new();
        for n in [25, 50, 100] {
            let (_, _, sample, _) = backbone_robot(n);
            let local: Vec<Point3> = sample.segments[0].backbone.clone().unwrap();
            let tip = backbone_tip_frame(&local).unwrap();
            assert!((tip.translation.vector - exact.translation.vector).norm() < 1e-15);
            errors.push(tip.rotation.angle_to(&exact.rotation));
        }
        // Observed: 1.3e-5, 1.5e-6, 1.9e-7 rad (third order).
        assert!(errors[2] < 1e-4, "{errors:?}");
        // Second order: the observed order between 24, 49 and 99 steps.
        let steps = [24.0_f64, 49.0, 99.0];
        for i in 0..2 {
            let order = (errors[i] / errors[i + 1]).ln() / (steps[i + 1] / steps[i]).ln();
            assert!(order > 1.8, "order {order} from {errors:?}");
        }
        assert!(backbone_tip_frame(&[Point3::origin()]).is_none());
        assert!(backbone_tip_frame(&[Point3::origin(); 3]).is_none());
    }

    #[test]
    fn backbone_only_robots_take_their_mountings_from_the_description() {
        let (arcs, bases, mut sample, m) = backbone_robot(100);
        // Without the mountings there is nothing to measure the base frames from.
        let e = fit_robot_sample(&sample, Model::Pcc, &FitOptions::default()).unwrap_err();
        assert!(e.to_string().contains("segment 1"), "{e}");
        // Segment count checked against the description.
        let mut short = sample.clone();
        assert!(apply_mountings(&mut short, &[Frame::identity(), m])
            .unwrap_err()
            .contains("3 segments, but the robot description has 2"));
        apply_mountings(&mut sample, &[Frame::identity(), m, m]).unwrap();
        for (k, base) in bases.iter().enumerate().skip(1) {
            let b = sample.segments[k].base_frame.unwrap();
            let (moved, turned) = (
                (b.translation.vector - base.translation.vector).norm(),
                b.rotation.angle_to(&base.rotation),
            );
            assert!(
                moved < 1e-6 && turned < 1e-4,
                "segment {k}: {moved:e} m, {turned:e} rad"
            );
        }
        let fit = fit_robot_sample(&sample, Model::Pcc, &FitOptions::default()).unwrap();
        for (k, s) in fit.segments.iter().enumerate() {
            let crate::Params::Pcc { kappa, .. } = s.fit.params else {
                panic!()
            };
            assert!(
                (kappa - arcs[k].kappa).abs() < 1e-3 * arcs[k].kappa,
                "{kappa}"
            );
        }
        // The chain rebuilt from the fits meets the data's end; no normal was measured there.
        let c = &fit.chain;
        assert!(c.tip_position_error < 1e-5, "{:e}", c.tip_position_error);
        assert!(
            c.tip_error_deg.tangent < 0.01,
            "{}",
            c.tip_error_deg.tangent
        );
        assert!(c.tip_error_deg.normal.is_none());
        // The measured mountings are the description's.
        for s in &fit.segments[1..] {
            let got = frame_from_column_major(&s.mounting.unwrap()).unwrap();
            assert!(got.rotation.angle_to(&m.rotation) < 1e-9);
        }
    }

    #[test]
    fn the_spline_on_arcs_is_judged_per_segment_and_chained() {
        let (_, _, samples) = arc_robot();
        let fit = fit_chain(&samples, &[], Model::Hermite, &FitOptions::default()).unwrap();
        // A cubic is close to an arc but not on it: small per-segment errors that the chain
        // carries to the end, where they cannot cancel to zero.
        let per: Vec<f64> = fit.segments.iter().map(|s| s.fit.mean_deviation).collect();
        assert!(per.iter().all(|&d| d > 1e-8 && d < 1e-4), "{per:?}");
        let c = &fit.chain;
        assert!(c.mean_deviation >= per.iter().cloned().fold(0.0, f64::min));
        assert!(c.tip_position_error > 0.0 && c.tip_position_error < 5e-3);
        // The last segment's own tip error is part of the chain's, not all of it.
        assert!(c.tip_error_deg.tangent > 0.0);
    }

    #[test]
    fn a_base_section_off_the_previous_end_is_refused() {
        let (_, bases, mut samples) = arc_robot();
        // Segment 1 moved 5 mm sideways (across its base axis): no concentric connector does that.
        let sideways = bases[1].rotation * Vector3::x() * 5e-3;
        for p in samples[1].paths.iter_mut().flatten().flatten() {
            *p += sideways;
        }
        let e = fit_chain(&samples, &[], Model::Pcc, &FitOptions::default()).unwrap_err();
        let RobotFitError::Mounting {
            segment, lateral, ..
        } = e
        else {
            panic!("{e}")
        };
        assert_eq!(segment, 1);
        assert!((lateral - 5e-3).abs() < 1e-9, "{lateral:e}");
        assert!(e.to_string().starts_with(
            "segment 1: its base section does not meet segment 0's end: the mounting between \
             them is off the axis by 5.000 mm"
        ));
        // A robot sample with segments in the wrong order is refused the same way.
        let (_, _, samples) = arc_robot();
        let mut robot = Sample::from_segments(
            "r",
            samples
                .iter()
                .rev()
                .map(|s| crate::Segment {
                    paths: s.paths.clone(),
                    ..Default::default()
                })
                .collect(),
        );
        assert!(matches!(
            fit_robot_sample(&robot, Model::Pcc, &FitOptions::default()),
            Err(RobotFitError::Mounting { .. })
        ));
        robot.segments.reverse();
        let fit = fit_robot_sample(&robot, Model::Pcc, &FitOptions::default()).unwrap();
        assert!(fit.chain.tip_position_error < 1e-12);
    }

    #[test]
    fn bad_robot_samples_name_the_segment() {
        let (_, _, mut samples) = arc_robot();
        assert!(matches!(
            fit_chain(&[], &[], Model::Pcc, &FitOptions::default()),
            Err(RobotFitError::Empty)
        ));
        samples[2].paths[1][0] = None;
        let e = fit_chain(&samples, &[], Model::Pcc, &FitOptions::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "segment 2: path 1 has no first point: its base marker is missing"
        );
        // A given base frame stands in for the measured one.
        let b = segment_base_frame(&arc_robot().2[2]).unwrap();
        let fit = fit_chain(
            &samples,
            &[None, None, Some(b)],
            Model::Pcc,
            &FitOptions::default(),
        );
        assert!(fit.is_ok());
        samples[1].paths.truncate(2);
        let e = fit_chain(&samples, &[], Model::Pcc, &FitOptions::default()).unwrap_err();
        assert!(
            e.to_string().starts_with("segment 1: 2 surface paths"),
            "{e}"
        );
    }
}
