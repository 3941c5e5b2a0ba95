//! Write → read → equal, under property tests, for the three dataset forms: JSON
//! (`to_json_string` / `from_json_str`), NPZ (`to_npz_bytes` / `from_npz_bytes`) and the CSV pair
//! (`to_csv_strings` / `from_csv_str` and `from_csv_readers`); and for the fits file
//! (`FitsFile::to_json_string` / its `Deserialize`, what `softkin plot` and `fk` read).
//!
//! Every number comes back bit for bit (the writers print shortest-exact, NPZ stores the bytes);
//! a tip or base frame comes back to rounding, since it is stored as its matrix and read back as
//! a quaternion. Each form gets the datasets it can hold: JSON any mix of samples; NPZ samples of
//! one shape; CSV samples of one shape without inputs or frames. Ids include commas, quotes,
//! spaces and non-ASCII letters, markers go missing anywhere, samples may be robots.

use proptest::prelude::*;
use softkin::nalgebra::{Translation3, Unit, UnitQuaternion};
use softkin::{
    fit_dataset, surface_paths, CcArc, Dataset, FailedCase, FitOptions, FitsFile, Frame,
    LoadedDataset, Model, Point3, Sample, Segment, Vector3,
};

#[path = "../src/proptest_config.rs"]
mod proptest_config;

/// What every sample of a dataset has: the counts a one-shape form (NPZ, CSV) needs equal.
#[derive(Clone, Debug)]
struct Shape {
    /// Robot segments; 0 for one actuator.
    segments: usize,
    /// Surface paths per sample or segment: 0 (a backbone alone) or 3 to 5.
    paths: usize,
    /// Points per path.
    points: usize,
    /// Points of the sample's own backbone, if it has one (always, when it has no paths).
    backbone: Option<usize>,
    /// Whether samples (or segments) carry tip frames and segments base frames.
    frames: bool,
    /// Chamber pressures per sample.
    pressures: usize,
    /// Other inputs per sample.
    inputs: usize,
}

fn shape(frames: bool, inputs: bool) -> impl Strategy<Value = Shape> {
    (
        prop_oneof![Just(0usize), 1usize..=3],
        prop_oneof![Just(0usize), 3usize..=5],
        2usize..=6,
        prop::option::of(2usize..=6),
        any::<bool>(),
        0usize..=4,
        0usize..=2,
    )
        .prop_map(
            move |(segments, paths, points, backbone, f, pressures, n)| Shape {
                segments,
                paths,
                points,
                backbone: if paths == 0 {
                    backbone.or(Some(2))
                } else {
                    backbone
                },
                frames: frames && f,
                pressures,
                inputs: if inputs { n } else { 0 },
            },
        )
}

/// A coordinate `[m]`: any double in ±1 m (every mantissa bit in play).
fn coordinate() -> impl Strategy<Value = f64> {
    -1.0f64..1.0
}

fn point() -> impl Strategy<Value = Point3> {
    (coordinate(), coordinate(), coordinate()).prop_map(|(x, y, z)| Point3::new(x, y, z))
}

/// A rigid frame: any rotation (axis and angle), the origin `offset` plus up to 5 mm.
fn frame_near(offset: Point3) -> impl Strategy<Value = Frame> {
    (
        point(),
        -3.1f64..3.1,
        (-5e-3f64..5e-3, -5e-3f64..5e-3, -5e-3f64..5e-3),
    )
        .prop_map(move |(axis, angle, (dx, dy, dz))| {
            let axis = Unit::try_new(axis.coords, 1e-9).unwrap_or(Vector3::z_axis());
            Frame::from_parts(
                Translation3::new(offset.x + dx, offset.y + dy, offset.z + dz),
                UnitQuaternion::from_axis_angle(&axis, angle),
            )
        })
}

/// The geometry of one actuator or one robot segment: paths with ~10 % of markers missing,
/// the backbone, and a tip frame near the geometry's tip (a reader refuses one far from it).
fn geometry(s: &Shape) -> impl Strategy<Value = Segment> {
    let paths = prop::collection::vec(
        prop::collection::vec(prop::option::weighted(0.9, point()), s.points),
        s.paths,
    );
    let backbone = match s.backbone {
        Some(n) => prop::collection::vec(point(), n).prop_map(Some).boxed(),
        None => Just(None).boxed(),
    };
    let frames = s.frames;
    (paths, backbone).prop_flat_map(move |(paths, backbone)| {
        let tip = backbone
            .as_ref()
            .and_then(|b| b.last().copied())
            .or_else(|| {
                let ends: Vec<Point3> = paths.iter().filter_map(|p| *p.last()?).collect();
                (!ends.is_empty()).then(|| {
                    Point3::from(ends.iter().map(|p| p.coords).sum::<Vector3>() / ends.len() as f64)
                })
            })
            .unwrap_or_else(Point3::origin);
        let tip_frame = if frames {
            frame_near(tip).prop_map(Some).boxed()
        } else {
            Just(None).boxed()
        };
        let base_frame = if frames {
            frame_near(Point3::origin()).prop_map(Some).boxed()
        } else {
            Just(None).boxed()
        };
        (
            Just(paths.clone()),
            Just(backbone.clone()),
            tip_frame,
            base_frame,
        )
            .prop_map(|(paths, backbone, tip_frame, base_frame)| Segment {
                paths,
                backbone,
                tip_frame,
                base_frame,
            })
    })
}

/// A gravity component `[m/s²]`: the readers take at most 10 in magnitude.
fn gravity() -> impl Strategy<Value = f64> {
    -10.0f64..=10.0
}

/// An id: letters, digits, commas, quotes, spaces (leading and trailing too) and non-ASCII.
fn id() -> impl Strategy<Value = String> {
    "[a-z0-9 ,\"é✓_-]{1,6}"
}

fn sample(s: &Shape) -> impl Strategy<Value = Sample> {
    let robot = s.segments > 0;
    let geometry = prop::collection::vec(geometry(s), s.segments.max(1));
    (
        id(),
        prop::collection::vec(-1e5f64..1e6, s.pressures),
        prop::collection::vec(-100.0f64..100.0, s.inputs),
        (gravity(), gravity(), gravity()),
        geometry,
    )
        .prop_map(move |(id, pressure, inputs, (gx, gy, gz), mut geometry)| {
            let mut sample = if robot {
                Sample::from_segments(id, geometry)
            } else {
                let g = geometry.remove(0);
                Sample {
                    paths: g.paths,
                    backbone: g.backbone,
                    tip_frame: g.tip_frame,
                    ..Sample::from_paths(id, Vec::new())
                }
            };
            sample.pressure = pressure;
            sample.inputs = inputs;
            sample.gravity = Vector3::new(gx, gy, gz);
            sample
        })
}

/// Up to four samples of `shape`, their ids made unique (a reader drops a repeated id).
fn samples(shape: Shape) -> impl Strategy<Value = Vec<Sample>> {
    prop::collection::vec(sample(&shape), 1..=4).prop_map(|mut v| {
        for (i, s) in v.iter_mut().enumerate() {
            s.id = format!("{}{i}", s.id);
        }
        v
    })
}

fn failed() -> impl Strategy<Value = Vec<FailedCase>> {
    prop::collection::vec(
        (
            id(),
            prop::collection::vec(-1e5f64..1e6, 0..=3),
            (-20.0f64..20.0, -20.0f64..20.0, -20.0f64..20.0),
            "[a-z ]{0,12}",
        )
            .prop_map(|(id, pressure, (gx, gy, gz), reason)| FailedCase {
                id,
                pressure,
                gravity: [gx, gy, gz],
                reason,
            }),
        0..=2,
    )
}

fn dataset(samples: Vec<Sample>, failed: Vec<FailedCase>) -> Dataset {
    Dataset {
        source: serde_json::json!({ "kind": "measured", "rig": "ünïcode ✓", "n": 1.5 }).into(),
        samples,
        failed,
    }
}

/// Whether two frames agree: the same origin bit for bit, rotations within 1e-12 rad.
fn same_frame(a: &Option<Frame>, b: &Option<Frame>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => {
            a.translation == b.translation && a.rotation.angle_to(&b.rotation) < 1e-12
        }
        _ => false,
    }
}

/// The samples with their frames taken out, and whether the frames of `a` and `b` agree.
fn split_frames(a: &[Sample], b: &[Sample]) -> (Vec<Sample>, Vec<Sample>, bool) {
    let strip = |v: &[Sample]| -> Vec<Sample> {
        v.iter()
            .cloned()
            .map(|mut s| {
                s.tip_frame = None;
                for g in &mut s.segments {
                    g.tip_frame = None;
                    g.base_frame = None;
                }
                s
            })
            .collect()
    };
    let frames_agree = a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            same_frame(&x.tip_frame, &y.tip_frame)
                && x.segments.len() == y.segments.len()
                && x.segments.iter().zip(&y.segments).all(|(g, h)| {
                    same_frame(&g.tip_frame, &h.tip_frame)
                        && same_frame(&g.base_frame, &h.base_frame)
                })
        });
    (strip(a), strip(b), frames_agree)
}

/// Checks that `back` holds `want`'s samples (frames to rounding) with nothing rejected.
fn assert_same_samples(want: &[Sample], back: &LoadedDataset) -> Result<(), TestCaseError> {
    prop_assert!(back.rejected.is_empty(), "rejected {:?}", back.rejected);
    let (a, b, frames) = split_frames(want, &back.dataset.samples);
    prop_assert_eq!(a, b);
    prop_assert!(frames, "frames differ beyond rounding");
    Ok(())
}

proptest! {
    #![proptest_config(proptest_config::config(64))]

    #[test]
    fn json_round_trips_any_mix_of_samples(
        groups in prop::collection::vec(shape(true, true).prop_flat_map(samples), 1..=3),
        failed in failed(),
    ) {
        // Samples of several shapes in one file, robots and actuators together.
        let mut all: Vec<Sample> = groups.into_iter().flatten().collect();
        for (i, s) in all.iter_mut().enumerate() {
            s.id = format!("{}/{i}", s.id);
        }
        let d = dataset(all, failed);
        let back = Dataset::from_json_str(&d.to_json_string()).unwrap();
        assert_same_samples(&d.samples, &back)?;
        prop_assert_eq!(&back.dataset.failed, &d.failed);
        prop_assert_eq!(&back.dataset.source, &d.source);
    }

    #[test]
    fn npz_round_trips_samples_of_one_shape(
        samples in shape(true, true).prop_flat_map(samples),
        failed in failed(),
    ) {
        let d = dataset(samples, failed);
        let bytes = d.to_npz_bytes().unwrap();
        let back = Dataset::from_npz_bytes(&bytes).unwrap();
        assert_same_samples(&d.samples, &back)?;
        prop_assert_eq!(&back.dataset.failed, &d.failed);
        prop_assert_eq!(&back.dataset.source, &d.source);
    }

    #[test]
    fn csv_pair_round_trips_samples_of_one_shape(
        mut samples in shape(false, false).prop_flat_map(samples),
    ) {
        // The CSV reader trims every cell, quoted or not: an id's edge spaces do not survive.
        for s in &mut samples {
            s.id = s.id.trim().to_string();
        }
        let d = dataset(samples, Vec::new());
        let (samples_csv, points_csv) = d.to_csv_strings().unwrap();
        let back = Dataset::from_csv_str(&samples_csv, &points_csv).unwrap();
        assert_same_samples(&d.samples, &back)?;
        let streamed =
            Dataset::from_csv_readers(samples_csv.as_bytes(), points_csv.as_bytes()).unwrap();
        prop_assert_eq!(&streamed, &back);
    }
}

proptest! {
    // Fits of a few samples each: a few milliseconds a case.
    #![proptest_config(proptest_config::config(32))]

    #[test]
    fn fits_files_round_trip(
        arcs in prop::collection::vec((0.5f64..30.0, -3.1f64..3.1, 0.05f64..0.15), 1..=3),
        drop_tip in any::<bool>(),
        model in prop_oneof![Just(Model::Pcc), Just(Model::Epcc), Just(Model::Hermite)],
    ) {
        // Samples of arcs (one, if `drop_tip`, not fittable: its tip marker is missing).
        let mut samples: Vec<Sample> = arcs
            .iter()
            .enumerate()
            .map(|(i, &(kappa, phi, length))| {
                let arc = CcArc { kappa, phi, length };
                let mut s = Sample::from_paths(format!("c{i}"), surface_paths(&arc, 0.003, 3, 9, 64));
                s.pressure = vec![1e4 * i as f64, 0.0, 5e3];
                s.gravity = Vector3::new(0.0, -9.81, 0.0);
                s
            })
            .collect();
        if drop_tip {
            samples[0].paths[1][8] = None;
        }
        let loaded = Dataset::from_json_str(&dataset(samples, Vec::new()).to_json_string()).unwrap();
        let file = fit_dataset(
            &loaded,
            model,
            &FitOptions::default(),
            serde_json::json!({ "file": "d.json", "samples": arcs.len() }),
            &|| {},
        );
        prop_assert_eq!(file.rejected.len(), usize::from(drop_tip));
        let back: FitsFile = serde_json::from_str(&file.to_json_string()).unwrap();
        prop_assert_eq!(&back, &file);
        prop_assert_eq!(back.to_json_string(), file.to_json_string());
    }
}
