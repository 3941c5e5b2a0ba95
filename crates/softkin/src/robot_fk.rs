//! A robot's forward kinematics from its fitted segments: the chain rebuilt from a robot
//! sample's fits, and the `softkin-fk` record of a chain's poses along each segment.

use serde::{Deserialize, Serialize};

use crate::frames::{frame_from_column_major, frame_to_column_major};
use crate::{Chain, ChainError, Configuration, Frame, Model, RobotSampleFit, Station};

/// The `format` of forward-kinematics files.
pub const FK_FORMAT: &str = "softkin-fk";

/// One fitted segment as a chain needs it: its curve, its measured base and its mounting on
/// the segment before.
#[derive(Clone, Debug, PartialEq)]
pub struct FittedSegment {
    /// The representation the segment was fitted with.
    pub model: Model,
    /// The fitted curve.
    pub config: Configuration,
    /// The segment's measured base frame.
    pub base: Frame,
    /// Its mounting on the tip of the segment before (none for the first).
    pub mounting: Option<Frame>,
}

impl FittedSegment {
    /// Segment `k` of the robot sample `fit`, fitted with `model`; the error says what is
    /// wrong with it.
    pub fn from_fit(fit: &RobotSampleFit, k: usize, model: Model) -> Result<FittedSegment, String> {
        let seg = fit.segments.get(k).ok_or_else(|| {
            format!(
                "sample {:?} has {} segment(s), not {}",
                fit.id,
                fit.segments.len(),
                k + 1
            )
        })?;
        let at = |what: &str| format!("sample {:?}, segment {k}: {what}", fit.id);
        let config = seg
            .fit
            .params
            .configuration()
            .ok_or_else(|| at("its params do not make a curve (non-finite or out of range)"))?;
        let base = frame_from_column_major(&seg.base_frame)
            .ok_or_else(|| at("base_frame is not a rigid transform (16 numbers, column-major)"))?;
        let mounting =
            match &seg.mounting {
                Some(m) => Some(
                    frame_from_column_major(m)
                        .ok_or_else(|| at("mounting is not a rigid transform"))?,
                ),
                None if k > 0 => return Err(at(
                    "it has no `mounting` (a fits file of an older softkin): fit the dataset again",
                )),
                None => None,
            };
        Ok(FittedSegment {
            model,
            config,
            base,
            mounting,
        })
    }
}

/// The chain of fitted `segments`: each on the fitted tip of the one before through its
/// measured mounting, or (`measured_bases`) each on its own measured base.
pub fn chain_of_fits(
    segments: &[FittedSegment],
    measured_bases: bool,
) -> Result<Chain, ChainError> {
    let mountings = (1..segments.len())
        .map(|k| {
            if measured_bases {
                // The mounting that puts segment k on its measured base from the fitted tip
                // of segment k − 1 on its own.
                let tip =
                    crate::segment_frame(&segments[k - 1].config, 1.0, crate::CHAIN_FRAME_STEPS);
                (segments[k - 1].base * tip).inverse() * segments[k].base
            } else {
                segments[k].mounting.unwrap_or_else(Frame::identity)
            }
        })
        .collect();
    let configs = segments.iter().map(|p| p.config).collect();
    let base = segments.first().map_or_else(Frame::identity, |s| s.base);
    Chain::new(configs, mountings)?.with_base(base)
}

/// Where along each segment the poses are taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stations {
    /// At equal fractions of the segment's arc length.
    ArcLengthFraction,
    /// At equal steps of the curve parameter.
    CurveParameter,
}

impl Stations {
    /// The station at fraction `x` of the segment.
    pub fn at(self, x: f64) -> Station {
        match self {
            Stations::ArcLengthFraction => Station::LengthFraction(x),
            Stations::CurveParameter => Station::Parameter(x),
        }
    }
}

/// One segment's poses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FkSegment {
    /// Its representation.
    pub model: Model,
    /// Its base frame in the robot's base frame (column-major).
    pub base_frame: [f64; 16],
    /// The stations, from 0 to 1.
    pub stations: Vec<f64>,
    /// The backbone point at each station `[m]`.
    pub backbone: Vec<[f64; 3]>,
    /// The frame at each station (column-major).
    pub frames: Vec<[f64; 16]>,
}

/// The forward kinematics of one robot: its segments' poses and its end frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FkRecord {
    /// The sample's id (`prediction` for a prediction).
    pub id: String,
    /// Per segment, its poses.
    pub segments: Vec<FkSegment>,
    /// The end frame (column-major).
    pub end_frame: [f64; 16],
}

impl FkRecord {
    /// The poses of `chain` at `points` stations per segment (at least 2); `models` names
    /// each segment's representation.
    pub fn of_chain(
        id: &str,
        chain: &Chain,
        models: &[Model],
        points: usize,
        stations: Stations,
    ) -> Result<FkRecord, ChainError> {
        let n = points.max(2);
        let mut segments = Vec::with_capacity(models.len());
        for (k, model) in models.iter().enumerate() {
            let mut seg = FkSegment {
                model: *model,
                base_frame: frame_to_column_major(&chain.base_frame(k)?),
                stations: Vec::with_capacity(n),
                backbone: Vec::with_capacity(n),
                frames: Vec::with_capacity(n),
            };
            for i in 0..n {
                let x = i as f64 / (n - 1) as f64;
                let t = chain.pose(k, stations.at(x))?;
                let o = t.translation.vector;
                seg.backbone.push([o.x, o.y, o.z]);
                seg.frames.push(frame_to_column_major(&t));
                seg.stations.push(x);
            }
            segments.push(seg);
        }
        Ok(FkRecord {
            id: id.to_owned(),
            segments,
            end_frame: frame_to_column_major(&chain.end_pose()),
        })
    }
}

/// A `softkin-fk` file: the robots' forward kinematics and how they were rebuilt.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FkReport {
    /// `softkin-fk`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// The fits files the chains were rebuilt from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fits: Option<Vec<String>>,
    /// The prediction the chain was rebuilt from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prediction: Option<String>,
    /// `chained` (each segment on the fitted tip before it) or `measured` (on its measured base).
    pub bases: String,
    /// For a prediction: `model` (the mountings of its training data) or `robot` (a robot file's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mountings: Option<String>,
    /// Where along each segment the poses are.
    pub stations: Stations,
    /// One record per robot.
    pub samples: Vec<FkRecord>,
}

impl FkReport {
    /// The report as one line of JSON with sorted keys, ending in a newline.
    pub fn to_json_string(&self) -> String {
        let value = serde_json::to_value(self).expect("an FK report serialises to JSON");
        value.to_string() + "\n"
    }
}
