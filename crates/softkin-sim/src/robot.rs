//! A robot description (TOML): an ordered list of segments, each an actuator design (a file or
//! inline), and the mounting between consecutive segments (`docs/robot.md`).
//!
//! ```toml
//! name = "three-segment arm"
//!
//! [[segments]]
//! design = "bending-actuator.toml"   # a design file, relative to the robot file
//!
//! [[segments]]
//! design = "bending-actuator.toml"
//! mounting = { twist_deg = 60.0, offset = 0.01, mass = 0.004 }
//!
//! [[segments]]
//! mounting = { twist_deg = 60.0, offset = 0.01, mass = 0.004 }
//! [segments.design]                  # or the design inline, keys as in a design file
//! length = 0.1
//! # …
//! ```
//!
//! A mounting says how a segment sits on the one before it: a rigid connector `offset` `[m]`
//! long along the previous segment's tip tangent, of mass `mass` `[kg]`, then a turn by
//! `twist_deg` about that axis (the segment's path 0 and chamber 0 turn with it). Segment 0 sits
//! on the robot's base and takes no mounting. Chambers are numbered across the robot, segment
//! by segment ([`Robot::chamber_offsets`]).
//!
//! The library does no file I/O: a design file is read through the `read` closure given to
//! [`Robot::from_toml_str`].

use crate::design::{
    check_keys, opt_number, opt_table, parse_name_or, type_name, Design, DesignError,
};
use crate::rod::{LoadCase, SimError, Simulator, Solution, SolveOptions};
use nalgebra::{Point3, UnitQuaternion, Vector3};
use softkin::{Frame, Mounting};
use toml::{Table, Value};

/// Keys of the robot file's root table.
const ROOT_KEYS: &[&str] = &["name", "segments"];
/// Keys of one `[[segments]]` entry.
const SEGMENT_KEYS: &[&str] = &["design", "mounting"];
/// Keys of a segment's `mounting` table.
const MOUNTING_KEYS: &[&str] = &["twist_deg", "offset", "mass"];
/// Most segments a robot may have (a guard against a runaway file, far above real arms).
pub const MAX_SEGMENTS: usize = 64;

/// One segment of a robot: its design and how it sits on the segment before it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSegment {
    /// The actuator.
    pub design: Design,
    /// Where the design came from: the file name as written, or `None` when inline.
    pub design_file: Option<String>,
    /// How it sits on the previous segment's tip (zero for segment 0).
    pub mounting: Mounting,
    /// Mass of the connector below it `[kg]` (0 for segment 0).
    pub connector_mass: f64,
}

/// A robot: segments, base first.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// Free-text name.
    pub name: String,
    /// The segments, base first.
    pub segments: Vec<RobotSegment>,
}

/// Why a robot description cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// The robot file itself: syntax, or one of its keys (`robot.…`).
    #[error("{0}")]
    File(DesignError),
    /// A segment's design, read and checked as a design file (`robot.segments[k].design`).
    #[error("{key}: {source}")]
    Design {
        /// `robot.segments[k].design`.
        key: String,
        /// What is wrong with the design.
        source: DesignError,
    },
    /// A segment's design file could not be read.
    #[error("{key}: {file}: {message}")]
    DesignFile {
        /// `robot.segments[k].design`.
        key: String,
        /// The file as written in the robot file.
        file: String,
        /// Why it could not be read.
        message: String,
    },
}

impl From<DesignError> for RobotError {
    fn from(e: DesignError) -> Self {
        RobotError::File(e)
    }
}

fn invalid(key: String, message: String) -> RobotError {
    RobotError::File(DesignError::Invalid { key, message })
}

/// The built-in robot file, `designs/robots/three-segment-arm.toml`, as text: the default
/// actuator three times, each turned 60° from the one before, on 10 mm connectors of 4 g.
pub const DEFAULT_ROBOT_TOML: &str = include_str!("../../../designs/robots/three-segment-arm.toml");

/// The built-in robot ([`DEFAULT_ROBOT_TOML`]), its design file the built-in design.
///
/// ```
/// let arm = softkin_sim::default_robot();
/// assert_eq!(arm.segments.len(), 3);
/// assert_eq!(arm.chamber_count(), 9);
/// ```
pub fn default_robot() -> Robot {
    // Both files are part of the crate and checked by the test suite: failing is a build defect.
    Robot::from_toml_str(DEFAULT_ROBOT_TOML, |name| match name {
        "../thick-walls.toml" => Ok(crate::THICK_WALLS_TOML.to_owned()),
        other => Err(format!(
            "the built-in robot names {other:?}, not the built-in design"
        )),
    })
    .expect("designs/robots/three-segment-arm.toml is a valid robot (checked by the tests)")
}

impl Robot {
    /// Parses and checks a robot file; `read(name)` returns the text of the design file `name`
    /// as written in it (the CLI resolves it relative to the robot file) or why it cannot.
    ///
    /// # Errors
    /// [`RobotError`], naming the key (`robot.segments[1].mounting.twist_deg`, say) and what
    /// would be valid.
    pub fn from_toml_str(
        text: &str,
        mut read: impl FnMut(&str) -> Result<String, String>,
    ) -> Result<Robot, RobotError> {
        let root: Table = text
            .parse::<Table>()
            .map_err(|e| DesignError::Syntax(e.to_string().trim_end().to_owned()))?;
        check_keys(&root, "robot", ROOT_KEYS)?;
        let name = parse_name_or(&root, "robot", "unnamed robot")?;
        let entries = match root.get("segments") {
            None => {
                return Err(DesignError::Missing {
                    key: "robot.segments".into(),
                    what: "one [[segments]] table per segment, base first",
                }
                .into())
            }
            Some(Value::Array(a)) => a,
            Some(other) => {
                return Err(DesignError::WrongType {
                    key: "robot.segments".into(),
                    expected: "an array of tables ([[segments]])",
                    found: type_name(other),
                }
                .into())
            }
        };
        if entries.is_empty() || entries.len() > MAX_SEGMENTS {
            return Err(invalid(
                "robot.segments".into(),
                format!(
                    "{} segments; a robot has 1 to {MAX_SEGMENTS}",
                    entries.len()
                ),
            ));
        }
        let mut segments = Vec::with_capacity(entries.len());
        for (k, entry) in entries.iter().enumerate() {
            segments.push(parse_segment(entry, k, &mut read)?);
        }
        Ok(Robot { name, segments })
    }

    /// Chambers of the whole robot.
    pub fn chamber_count(&self) -> usize {
        self.segments.iter().map(|s| s.design.chambers.len()).sum()
    }

    /// The robot-wide number of each segment's chamber 0 (chambers are numbered segment by
    /// segment): pressures `[offsets[k] .. offsets[k] + chambers_k]` drive segment k.
    pub fn chamber_offsets(&self) -> Vec<usize> {
        let mut next = 0;
        self.segments
            .iter()
            .map(|s| {
                let o = next;
                next += s.design.chambers.len();
                o
            })
            .collect()
    }

    /// The mountings between consecutive segments (`mountings()[k]` between segments k and
    /// k + 1), as the core's chain takes them.
    pub fn mountings(&self) -> Vec<softkin::Frame> {
        self.segments
            .iter()
            .skip(1)
            .map(|s| s.mounting.frame())
            .collect()
    }
}

impl Robot {
    /// The robot a simulated robot dataset records in its `source` (each segment's design as
    /// TOML and its mounting: what `softkin simulate --robot` writes); `None` when the source is
    /// not of a simulated robot. Errors name the segment whose record is incomplete or invalid.
    pub fn from_source(source: &softkin::Source) -> Result<Option<Robot>, String> {
        let softkin::Source::Simulated(sim) = source else {
            return Ok(None);
        };
        let Some(records) = &sim.segments else {
            return Ok(None);
        };
        let mut segments = Vec::with_capacity(records.len());
        for (k, r) in records.iter().enumerate() {
            let text = r
                .design
                .as_deref()
                .ok_or_else(|| format!("segment {k} records no design"))?;
            let design = Design::from_toml_str(text)
                .map_err(|e| format!("segment {k}'s recorded design: {e}"))?;
            let number = |key: &str| -> Result<f64, String> {
                match r.mounting.as_ref().and_then(|m| m.get(key)) {
                    None if k == 0 => Ok(0.0),
                    None => Err(format!("segment {k} records no mounting {key}")),
                    Some(v) => v
                        .as_f64()
                        .ok_or_else(|| format!("segment {k}'s mounting {key} is not a number")),
                }
            };
            segments.push(RobotSegment {
                design,
                design_file: r.design_file.clone(),
                mounting: Mounting {
                    twist: number("twist_deg")?.to_radians(),
                    offset: number("offset")?,
                },
                connector_mass: number("mass")?,
            });
        }
        if segments.is_empty() {
            return Err("the record has no segments".into());
        }
        Ok(Some(Robot {
            name: sim.robot.clone().unwrap_or_else(|| "recorded robot".into()),
            segments,
        }))
    }

    /// Whether this robot is the one `source` records (each segment's design by its physics
    /// hash, and the mountings to 1e-9): `Err` says which segment differs and how. A source that
    /// records no robot is not checked (`Ok`).
    pub fn check_against(&self, source: &softkin::Source) -> Result<(), String> {
        let Some(recorded) = Robot::from_source(source)? else {
            return Ok(());
        };
        if recorded.segments.len() != self.segments.len() {
            return Err(format!(
                "{} segments, the recorded robot {}",
                self.segments.len(),
                recorded.segments.len()
            ));
        }
        for (k, (a, b)) in self.segments.iter().zip(&recorded.segments).enumerate() {
            let (ha, hb) = (a.design.physics_hash(), b.design.physics_hash());
            if ha != hb {
                return Err(format!(
                    "segment {k}'s design \"{}\" hashes to {ha}, the recorded one (\"{}\") to {hb}",
                    a.design.name, b.design.name
                ));
            }
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * (1.0 + x.abs().max(y.abs()));
            if k > 0
                && !(close(a.mounting.twist, b.mounting.twist)
                    && close(a.mounting.offset, b.mounting.offset)
                    && close(a.connector_mass, b.connector_mass))
            {
                return Err(format!(
                    "segment {k} is mounted with twist {:.6}°, offset {} m, connector {} kg; \
                     the recorded robot with {:.6}°, {} m, {} kg",
                    a.mounting.twist.to_degrees(),
                    a.mounting.offset,
                    a.connector_mass,
                    b.mounting.twist.to_degrees(),
                    b.mounting.offset,
                    b.connector_mass
                ));
            }
        }
        Ok(())
    }
}

/// Segment `k` of a robot file (`entry`, the `k`-th `[[segments]]` table): its design, read
/// through `read` when it names a file, and its mounting.
fn parse_segment(
    entry: &Value,
    k: usize,
    read: &mut impl FnMut(&str) -> Result<String, String>,
) -> Result<RobotSegment, RobotError> {
    let prefix = format!("robot.segments[{k}]");
    let Value::Table(t) = entry else {
        return Err(DesignError::WrongType {
            key: prefix,
            expected: "a table",
            found: type_name(entry),
        }
        .into());
    };
    check_keys(t, &prefix, SEGMENT_KEYS)?;
    let key = format!("{prefix}.design");
    let (design, design_file) = match t.get("design") {
        None => {
            return Err(DesignError::Missing {
                key,
                what: "a design file name, or the design inline as [segments.design]",
            }
            .into())
        }
        Some(Value::String(file)) => {
            let text = read(file).map_err(|message| RobotError::DesignFile {
                key: key.clone(),
                file: file.clone(),
                message,
            })?;
            let design = Design::from_toml_str(&text)
                .map_err(|source| RobotError::Design { key, source })?;
            (design, Some(file.clone()))
        }
        Some(Value::Table(inline)) => {
            let design = Design::from_toml_table(inline)
                .map_err(|source| RobotError::Design { key, source })?;
            (design, None)
        }
        Some(other) => {
            return Err(DesignError::WrongType {
                key,
                expected: "a file name (string) or an inline design (table)",
                found: type_name(other),
            }
            .into())
        }
    };
    let (mounting, connector_mass) = parse_mounting(t, &prefix, k)?;
    Ok(RobotSegment {
        design,
        design_file,
        mounting,
        connector_mass,
    })
}

/// A segment's `mounting`: twist (degrees in the file, radians out), connector offset and mass.
fn parse_mounting(t: &Table, prefix: &str, k: usize) -> Result<(Mounting, f64), RobotError> {
    let key = format!("{prefix}.mounting");
    let Some(m) = opt_table(t, prefix, "mounting")? else {
        return Ok((Mounting::default(), 0.0));
    };
    if k == 0 {
        return Err(invalid(
            key,
            "segment 0 sits on the robot's base: a mounting goes on segments 1 and later, \
             saying how each sits on the segment before it"
                .into(),
        ));
    }
    check_keys(m, &key, MOUNTING_KEYS)?;
    let twist_deg = opt_number(m, &key, "twist_deg")?.unwrap_or(0.0);
    let offset = opt_number(m, &key, "offset")?.unwrap_or(0.0);
    let mass = opt_number(m, &key, "mass")?.unwrap_or(0.0);
    if !(0.0..=1.0).contains(&offset) {
        return Err(invalid(
            format!("{key}.offset"),
            format!(
                "{offset} m; a connector's axial length lies in 0 .. 1 m (SI units: 0.01 for \
                 10 mm)"
            ),
        ));
    }
    if !(0.0..=100.0).contains(&mass) {
        return Err(invalid(
            format!("{key}.mass"),
            format!("{mass} kg; a connector's mass lies in 0 .. 100 kg (SI units: 0.004 for 4 g)"),
        ));
    }
    if twist_deg.abs() > 360.0 {
        return Err(invalid(
            format!("{key}.twist_deg"),
            format!("{twist_deg}°; give the turn about the axis in −360 .. 360 degrees"),
        ));
    }
    Ok((
        Mounting {
            twist: twist_deg.to_radians(),
            offset,
        },
        mass,
    ))
}

/// Sweeps of the block iteration in [`RobotSimulator::solve`] before it gives up.
pub const MAX_SWEEPS: usize = 200;

/// A robot's static solution in the rod model.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSolution {
    /// Each segment's solution with its curves (`backbone`, `paths`) and `tip_frame` in the
    /// **robot's base frame**; `base_force` and `base_moment` are the wrench the segment exerts
    /// on what holds its base (the robot's clamp, or the connector below it), in the robot's
    /// base frame, the moment about the segment's base point. `s`, `curvature` and `strain`
    /// stay per segment, in its material frame.
    pub segments: Vec<Solution>,
    /// Each segment's base frame in the robot's base frame (the identity for segment 0).
    pub base_frames: Vec<softkin::Frame>,
    /// Sweeps of the block iteration until the segments' base frames stopped moving.
    pub sweeps: usize,
}

/// The rod model of a whole robot: one [`Simulator`] per segment, solved together.
///
/// Every segment carries the weight of those beyond it and of the connectors, and the loads at
/// the robot's end. The chain is solved by block iteration: a sweep from the end to the base
/// solves each segment in its own base frame (gravity turned into it) under the wrench that the
/// part beyond it exerts (the next segment's base wrench carried across the connector, plus the
/// connector's weight at its middle), using the base frames of the previous sweep; then the
/// base frames are rebuilt from the new tip frames and the mountings (relaxed: moved only part
/// of the way when the sweeps overshoot). It stops when no base frame moves by more than
/// the segments' own shooting tolerance ([`SolveOptions::tolerance`], default 1e-10: below it
/// the sweeps only stir the solves' noise) between two sweeps, relative to the robot's length
/// and in rad (10–40 sweeps on the tests' chains; a robot that buckles does not settle and
/// says so). Each segment solve is the one-actuator shooting solve to that tolerance.
#[derive(Debug, Clone)]
pub struct RobotSimulator {
    robot: Robot,
    sims: Vec<Simulator>,
    offsets: Vec<usize>,
    tolerance: f64,
}

impl RobotSimulator {
    /// One simulator per segment with the options `opts`.
    ///
    /// # Errors
    /// [`SimError`] from [`Simulator::new`] (options, or a design that does not validate).
    pub fn new(robot: &Robot, opts: &SolveOptions) -> Result<RobotSimulator, SimError> {
        let sims = robot
            .segments
            .iter()
            .map(|s| Simulator::new(&s.design, opts))
            .collect::<Result<Vec<_>, _>>()?;
        if robot.segments.is_empty() {
            return Err(SimError::BadOptions {
                option: "robot",
                message: "a robot needs at least one segment".into(),
            });
        }
        Ok(RobotSimulator {
            robot: robot.clone(),
            sims,
            offsets: robot.chamber_offsets(),
            tolerance: opts.tolerance,
        })
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The tolerance at which the chain is settled (the segments' shooting tolerance).
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Solves the load case `case`: `pressure` lists every chamber of the robot, segment by
    /// segment; gravity and the tip loads are in the robot's base frame (the tip loads at the
    /// robot's end, the moment about it).
    ///
    /// # Errors
    /// [`SimError::BadLoad`] for a case that does not fit the robot; [`SimError::Segment`]
    /// when a segment's own solve fails; [`SimError::ChainNotSettled`] when the block
    /// iteration has not settled after [`MAX_SWEEPS`] sweeps.
    pub fn solve(&self, case: &LoadCase) -> Result<RobotSolution, SimError> {
        case.check(self.robot.chamber_count())?;
        let n = self.sims.len();
        let segments = &self.robot.segments;
        let total: f64 = segments.iter().map(|s| s.design.length).sum::<f64>()
            + segments.iter().map(|s| s.mounting.offset).sum::<f64>();
        let mountings: Vec<Frame> = segments.iter().map(|s| s.mounting.frame()).collect();
        let mut bases = self.straight_bases(&mountings);
        // Each segment's solution and its tip frame (parsed once).
        let mut solutions: Vec<Option<(Solution, Frame)>> = vec![None; n];
        let mut change = f64::INFINITY;
        // Relaxation of the base frames: halved whenever a sweep moves them more than the sweep
        // before (a long chain's frames overshoot: three segments hanging under pressure
        // diverge at 1 and settle at 1/2).
        let mut omega = 1.0;
        for sweep in 1..=MAX_SWEEPS {
            let previous = change;
            self.solve_segments(case, &bases, &mut solutions, sweep)?;
            change = rebuild_bases(&mut bases, &solutions, &mountings, total, omega);
            if !change.is_finite() {
                // A NaN would slip through `max`: refuse rather than settle on it.
                return Err(SimError::ChainNotSettled {
                    change,
                    sweeps: sweep,
                });
            }
            if change <= self.tolerance {
                let segments = solutions
                    .into_iter()
                    .zip(&bases)
                    .map(|(solved, base)| {
                        let (sol, tip) = solved.expect("solved");
                        to_robot_frame(sol, &tip, base)
                    })
                    .collect();
                return Ok(RobotSolution {
                    segments,
                    base_frames: bases,
                    sweeps: sweep,
                });
            }
            if change > previous {
                omega = (0.5 * omega).max(1.0 / 16.0);
            }
        }
        Err(SimError::ChainNotSettled {
            change,
            sweeps: MAX_SWEEPS,
        })
    }

    /// The base frames of the straight robot, the block iteration's start.
    fn straight_bases(&self, mountings: &[Frame]) -> Vec<Frame> {
        let segments = &self.robot.segments;
        let mut bases = Vec::with_capacity(segments.len());
        let mut t = Frame::identity();
        for k in 0..segments.len() {
            if k > 0 {
                t = t * Frame::translation(0.0, 0.0, segments[k - 1].design.length) * mountings[k];
            }
            bases.push(t);
        }
        bases
    }

    /// One sweep from the end to the base: each segment solved on its current base frame under
    /// the wrench that the segments above put on its tip (robot frame, moment about the tip
    /// point), from its previous solution where there is one.
    fn solve_segments(
        &self,
        case: &LoadCase,
        bases: &[Frame],
        solutions: &mut [Option<(Solution, Frame)>],
        sweep: usize,
    ) -> Result<(), SimError> {
        let g = Vector3::from(case.gravity);
        let mut force = Vector3::from(case.tip_force);
        let mut moment = Vector3::from(case.tip_moment);
        for k in (0..self.sims.len()).rev() {
            let r = bases[k].rotation;
            let chambers = self.robot.segments[k].design.chambers.len();
            let local = LoadCase {
                pressure: case.pressure[self.offsets[k]..self.offsets[k] + chambers].to_vec(),
                gravity: (r.inverse() * g).into(),
                tip_force: (r.inverse() * force).into(),
                tip_moment: (r.inverse() * moment).into(),
            };
            // From the previous sweep's solution of the segment: its loads moved little.
            let solved = match &solutions[k] {
                Some((near, _)) => self.sims[k].solve_near(&local, near),
                None => self.sims[k].solve(&local),
            };
            let sol = solved.map_err(|e| SimError::Segment {
                segment: k,
                source: Box::new(e),
            })?;
            if k > 0 {
                // Across the connector below segment k: from its base point Q down to the
                // previous segment's tip P = Q − offset·(axis), its weight at the middle.
                let base_force = r * Vector3::from(sol.base_force);
                let base_moment = r * Vector3::from(sol.base_moment);
                let seg = &self.robot.segments[k];
                let axis = bases[k].rotation * Vector3::z();
                let lever = axis * seg.mounting.offset;
                let weight = g * seg.connector_mass;
                force = base_force + weight;
                moment = base_moment + lever.cross(&base_force) + (lever * 0.5).cross(&weight);
            }
            // A tip frame that is not a frame (NaN) cannot settle.
            let tip = softkin::frame_from_column_major(&sol.tip_frame).ok_or(
                SimError::ChainNotSettled {
                    change: f64::NAN,
                    sweeps: sweep,
                },
            )?;
            solutions[k] = Some((sol, tip));
        }
        Ok(())
    }
}

/// One sweep from the base to the end: each base frame moved `omega` of the way to the previous
/// segment's solved tip composed with the mounting. Returns the largest change, the translation
/// relative to the robot's `total` length `[m]` or the rotation `[rad]` (NaN when either is).
fn rebuild_bases(
    bases: &mut [Frame],
    solutions: &[Option<(Solution, Frame)>],
    mountings: &[Frame],
    total: f64,
    omega: f64,
) -> f64 {
    let mut change: f64 = 0.0;
    let mut t = Frame::identity();
    for k in 0..bases.len() {
        if k > 0 {
            let (_, tip) = solutions[k - 1].as_ref().expect("solved");
            t = t * tip * mountings[k];
        }
        let moved = (t.translation.vector - bases[k].translation.vector).norm() / total;
        let turned = t.rotation.angle_to(&bases[k].rotation);
        change = if moved.is_nan() || turned.is_nan() {
            f64::NAN
        } else {
            change.max(moved).max(turned)
        };
        bases[k] = relax(&bases[k], &t, omega);
        t = bases[k];
    }
    change
}

/// The frame `omega` ∈ (0, 1] of the way from `from` to `to` (translation on the line,
/// rotation on the geodesic); `to` itself at 1. (nalgebra's `lerp_slerp` returns `from` for
/// rotations closer than its epsilon, which froze the iteration.)
fn relax(from: &Frame, to: &Frame, omega: f64) -> Frame {
    if omega >= 1.0 {
        return *to;
    }
    let step = (from.rotation.inverse() * to.rotation).scaled_axis() * omega;
    Frame::from_parts(
        (from.translation.vector + (to.translation.vector - from.translation.vector) * omega)
            .into(),
        from.rotation * UnitQuaternion::from_scaled_axis(step),
    )
}

/// A segment's solution (tip frame `tip`) moved into the robot's frame by its base frame `base`.
fn to_robot_frame(mut sol: Solution, tip: &Frame, base: &Frame) -> Solution {
    let point = |p: &[f64; 3]| -> [f64; 3] { (base * Point3::from(*p)).coords.into() };
    sol.backbone = sol.backbone.iter().map(point).collect();
    sol.paths = sol
        .paths
        .iter()
        .map(|path| path.iter().map(point).collect())
        .collect();
    sol.tip_frame = softkin::frame_to_column_major(&(base * tip));
    sol.base_force = (base.rotation * Vector3::from(sol.base_force)).into();
    sol.base_moment = (base.rotation * Vector3::from(sol.base_moment)).into();
    sol
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::THICK_WALLS_TOML;

    /// The design files these tests name: all the thick-walled actuator (the built-in robot's).
    fn files(name: &str) -> Result<String, String> {
        match name {
            "bending-actuator.toml" | "../thick-walls.toml" => Ok(THICK_WALLS_TOML.to_owned()),
            "mm.toml" => Ok(THICK_WALLS_TOML.replace("length = 0.100", "length = 100.0")),
            other => Err(format!("no such file: {other}")),
        }
    }

    const THREE: &str = r#"
name = "arm"
[[segments]]
design = "bending-actuator.toml"
[[segments]]
design = "bending-actuator.toml"
mounting = { twist_deg = 60.0, offset = 0.01, mass = 0.004 }
[[segments]]
design = "bending-actuator.toml"
mounting = { twist_deg = 60.0, offset = 0.01, mass = 0.004 }
"#;

    #[test]
    fn a_three_segment_robot_reads() {
        let robot = Robot::from_toml_str(THREE, files).unwrap();
        assert_eq!(robot.name, "arm");
        assert_eq!(robot.segments.len(), 3);
        let design = crate::thick_walls_design();
        assert!(robot.segments.iter().all(|s| s.design == design));
        assert_eq!(robot.segments[0].mounting, Mounting::default());
        assert_eq!(robot.segments[0].connector_mass, 0.0);
        let m = robot.segments[2].mounting;
        assert!((m.twist - std::f64::consts::FRAC_PI_3).abs() < 1e-15);
        assert_eq!(m.offset, 0.01);
        assert_eq!(robot.segments[1].connector_mass, 0.004);
        assert_eq!(robot.chamber_count(), 9);
        assert_eq!(robot.chamber_offsets(), vec![0, 3, 6]);
        assert_eq!(robot.mountings().len(), 2);
        assert_eq!(
            robot.segments[1].design_file.as_deref(),
            Some("bending-actuator.toml")
        );
    }

    #[test]
    fn an_inline_design_is_the_same_design() {
        // The default design file's text as a [segments.design] table.
        let mut inline = String::from("[[segments]]\ndesign = \"bending-actuator.toml\"\n");
        inline.push_str("[[segments]]\nmounting = { twist_deg = 90.0 }\n");
        let body: String = THICK_WALLS_TOML
            .lines()
            .map(|l| {
                let l = l.trim_start();
                if let Some(rest) = l.strip_prefix("[[") {
                    format!("[[segments.design.{rest}")
                } else if let Some(rest) = l.strip_prefix('[') {
                    format!("[segments.design.{rest}")
                } else {
                    l.to_owned()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        inline.push_str("[segments.design]\n");
        inline.push_str(&body);
        let robot = Robot::from_toml_str(&inline, files).unwrap();
        assert_eq!(robot.segments[1].design, robot.segments[0].design);
        assert_eq!(robot.segments[1].design_file, None);
    }

    #[test]
    fn bad_robots_name_the_key() {
        let cases: &[(&str, &str)] = &[
            ("", "robot.segments: missing key"),
            ("segments = 3", "robot.segments: expected an array of tables"),
            ("segments = []", "robot.segments: 0 segments; a robot has 1 to 64"),
            ("colour = 1\n[[segments]]\ndesign = \"bending-actuator.toml\"", "robot.colour: unknown key"),
            ("[[segments]]\n", "robot.segments[0].design: missing key"),
            ("[[segments]]\ndesign = 5", "robot.segments[0].design: expected a file name"),
            (
                "[[segments]]\ndesign = \"nope.toml\"",
                "robot.segments[0].design: nope.toml: no such file: nope.toml",
            ),
            (
                "[[segments]]\ndesign = \"bending-actuator.toml\"\n[[segments]]\ndesign = \"mm.toml\"",
                "robot.segments[1].design: length: 100 m is longer than 10 m",
            ),
            (
                "[[segments]]\ndesign = \"bending-actuator.toml\"\nmounting = { twist_deg = 10 }",
                "robot.segments[0].mounting: segment 0 sits on the robot's base",
            ),
            (
                "[[segments]]\ndesign = \"bending-actuator.toml\"\n[[segments]]\ndesign = \"bending-actuator.toml\"\nmounting = { twist = 1.0 }",
                "robot.segments[1].mounting.twist: unknown key; valid keys here are twist_deg, offset, mass",
            ),
            (
                "[[segments]]\ndesign = \"bending-actuator.toml\"\n[[segments]]\ndesign = \"bending-actuator.toml\"\nmounting = { twist_deg = nan }",
                "robot.segments[1].mounting.twist_deg: NaN is not a finite number",
            ),
            (
                "[[segments]]\ndesign = \"bending-actuator.toml\"\n[[segments]]\ndesign = \"bending-actuator.toml\"\nmounting = { offset = 10.0 }",
                "robot.segments[1].mounting.offset: 10 m; a connector's axial length lies in 0 .. 1 m",
            ),
            (
                "[[segments]]\ndesign = \"bending-actuator.toml\"\n[[segments]]\ndesign = \"bending-actuator.toml\"\nmounting = { mass = -1 }",
                "robot.segments[1].mounting.mass: -1 kg",
            ),
            (
                "[[segments]]\ndesign = \"bending-actuator.toml\"\n[[segments]]\ndesign = \"bending-actuator.toml\"\nmounting = { twist_deg = 720 }",
                "robot.segments[1].mounting.twist_deg: 720°",
            ),
            ("[[segments]\n", "TOML syntax"),
            ("name = 3\n[[segments]]\ndesign = \"bending-actuator.toml\"", "robot.name: expected a string"),
        ];
        for (text, want) in cases {
            let e = Robot::from_toml_str(text, files).unwrap_err().to_string();
            assert!(e.starts_with(want), "{text:?}: {e}");
        }
    }
    #[test]
    fn the_example_arm_in_designs_reads() {
        let text = include_str!("../../../designs/robots/three-segment-arm.toml");
        let robot = Robot::from_toml_str(text, files).unwrap();
        assert_eq!(robot.segments.len(), 3);
        assert_eq!(robot.chamber_count(), 9);
        assert_eq!(robot.segments[2].connector_mass, 0.004);
    }
}
