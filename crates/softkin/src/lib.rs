//! # softkin
//!
//! Kinematic models of soft pneumatic continuum actuators, after Wiese, Rüstmann and Raatz,
//! "Kinematic Modeling of a Soft Pneumatic Actuator Using Cubic Hermite Splines" (IROS 2019).
//!
//! The pipeline this crate implements (the paper's Section III):
//!
//! 1. a deformation sample — k ≥ 3 surface paths, or a measured backbone — is condensed to a
//!    [`Backbone`] (paper eq. 1) and a [`ReferenceFrame`] at the tip (eqs. 14–16);
//! 2. a configuration is fitted to it: conventional PCC ([`CcArc`]), extended PCC
//!    ([`ExtendedArc`]) or the cubic Hermite spline ([`HermiteSpline`], eqs. 2–8);
//! 3. every configuration is a [`Curve`] with frames along it — closed-form torsion-free frames for
//!    the arcs, rotation-minimising frames by [`double_reflection`] for the spline (eqs. 9–13);
//! 4. every configuration is evaluated the same way ([`evaluate`]): the distance of each backbone
//!    point to the model curve (mean and max deviation) and the tip angle errors of t, n and b.
//!
//! Conventions (see `docs/architecture.md`): SI units everywhere (m, rad, Pa); the actuator is
//! clamped at the origin with its undeformed axis along +z and the base frame equal to the identity
//! (n₀ = +x, b₀ = +y, t₀ = +z); frames are `R = [n b t]`.
//!
//! The library prints nothing. Its kinematics read no files: datasets are parsed from text
//! ([`Dataset::from_json_str`], and with the `io` feature `Dataset::from_csv_str`) and fits
//! are plain values. Files are touched in two places only: [`files`], the write helper every
//! softkin tool shares, and (with the default feature `io`, which brings the CSV and NPZ
//! forms) `io`, the one reader and writer of datasets by path.
//!
//! ```
//! use softkin::{fit_sample, FitOptions, Model, Point3, Sample};
//!
//! // A backbone sampled from an exact arc of curvature 5 /m bending toward +x.
//! let kappa = 5.0_f64;
//! let backbone: Vec<Point3> = (0..20)
//!     .map(|i| {
//!         let s = 0.1 * i as f64 / 19.0;
//!         Point3::new((1.0 - (kappa * s).cos()) / kappa, 0.0, (kappa * s).sin() / kappa)
//!     })
//!     .collect();
//! let sample = Sample::from_backbone("arc", backbone);
//! let fit = fit_sample(&sample, Model::Pcc, &FitOptions::default()).unwrap();
//! assert!(fit.mean_deviation < 1e-12);
//! ```

#![warn(missing_docs, clippy::print_stdout, clippy::print_stderr)]

pub use nalgebra;

mod backbone;
mod curve;
mod dataset;
mod epcc;
mod evaluate;
pub mod files;
mod fit;
mod frames;
pub mod hermite;
#[cfg(feature = "io")]
pub mod io;
mod pcc;
#[cfg(test)]
mod proptest_config;
mod robot;
mod robot_fit;
mod robot_fk;
mod synth;

pub use backbone::{Backbone, BackboneError, ReferenceFrame, TangentSource};
pub use curve::{Curve, Nearest, DEFAULT_ACCURACY};
pub use dataset::{
    backbone_from_array, implausible_pressure, paths_from_array, Dataset, DatasetError, FailedCase,
    FeaCase, FeaCorrupt, FeaCounts, FeaLimit, FeaMesh, FeaSource, LoadedDataset, MeasuredSource,
    RejectedSample, Sample, Segment, SimulatedSegment, SimulatedSource, Source, SourceError,
    ATMOSPHERE, DATASET_FORMAT, MAX_COORDINATE, MAX_GRAVITY, MAX_PRESSURE, MAX_SEGMENTS,
};
pub use epcc::ExtendedArc;
pub use evaluate::{angle_between, distance_to_polyline, evaluate, Evaluation, Summary, TipErrors};
pub use fit::{
    fit_backbone, fit_dataset, fit_sample, Configuration, FitError, FitOptions, FitsFile, Model,
    Params, RobotSampleFit, SampleFit, TerminationReason, DEFAULT_RELATIVE_ACCURACY, FITS_FORMAT,
};
pub use frames::{
    double_reflection, frame_from_column_major, frame_to_column_major, rmf, rmf_at,
    rmf_at_extrapolated, DEFAULT_FRAME_STEPS,
};
pub use hermite::{HermiteSpline, Objective, ScaleFitReport};
pub use pcc::CcArc;
pub use robot::{
    parameter_at_length, segment_frame, Chain, ChainError, Mounting, Station, CHAIN_FRAME_STEPS,
};
pub use robot_fit::{
    apply_mountings, backbone_tip_frame, fit_chain, fit_robot_sample, judge_chain,
    segment_base_frame, ChainJudgement, ChainedEvaluation, RobotFit, RobotFitError, SegmentFit,
    MOUNTING_LATERAL_TOLERANCE, MOUNTING_TILT_TOLERANCE_DEG,
};
pub use robot_fk::{
    chain_of_fits, FittedSegment, FkRecord, FkReport, FkSegment, Stations, FK_FORMAT,
};
pub use synth::{integrate_profile, path_angle, surface_paths, surface_paths_along};

/// A point in the base frame `[m]`.
pub type Point3 = nalgebra::Point3<f64>;
/// A vector in the base frame (displacement `[m]` or direction).
pub type Vector3 = nalgebra::Vector3<f64>;
/// A unit direction in the base frame.
pub type UnitVector3 = nalgebra::Unit<nalgebra::Vector3<f64>>;
/// A rigid frame: rotation `R = [n b t]` and origin `x` `[m]`, i.e. the transform `T = [[R, x], [0, 1]]`.
pub type Frame = nalgebra::Isometry3<f64>;
