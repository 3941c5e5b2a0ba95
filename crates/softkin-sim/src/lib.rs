//! softkin's built-in simulator: a static Cosserat-rod model of a multi-chamber soft pneumatic
//! actuator, solved by shooting, milliseconds per load case, nothing to install.
//!
//! * [`design`]: the actuator design file (TOML, SI units), its validation, the cross-section
//!   properties of the chambered ("kidney") sections, and the default design
//!   [`default_design`] (`designs/bending-actuator.toml`).
//! * [`section`]: the rod's hyperelastic section law (the material's uniaxial fibre stress
//!   integrated over the cross-section) and its strain range [`FIBRE_STRAIN_RANGE`].
//! * [`rod`]: the shearable, extensible (Simo–Reissner) rod with chamber pressure, gravity and tip
//!   loads, RK4 + Levenberg–Marquardt shooting: [`solve`], [`Simulator`].
//! * [`case_sampling`]: load-case sweeps, [`latin_hypercube`] and [`grid`], with a seeded PRNG.
//! * [`robot`]: the robot description (TOML): segments, each a design, and the mountings
//!   between them ([`Robot`]).
//! * [`solution_samples`]: solutions as softkin datasets ([`Solution::to_sample`],
//!   [`Simulator::simulate`], [`numbered_cases`]): the adapter onto the core's types.
//!
//! Conventions (`docs/architecture.md`): SI units everywhere; the base frame is the identity with
//! the undeformed axis along +z; chamber 0 on +x, chambers numbered counter-clockwise about +z;
//! surface path 0 on −x (180°), then 300°, 60° for three paths; every curve runs base → tip. The
//! library does no file I/O and prints nothing.
//!
//! ```
//! use softkin_sim::{default_design, LoadCase, Simulator, SolveOptions};
//! let sim = Simulator::new(&default_design(), &SolveOptions::default())?;
//! let sol = sim.solve(&LoadCase::pressures(vec![23e3, 0.0, 0.0]).with_gravity([0.0, -9.81, 0.0]))?;
//! assert_eq!(sol.paths.len(), 3);
//! assert!(sol.residual <= 1e-10);
//! # Ok::<(), softkin_sim::SimError>(())
//! ```

#![warn(missing_docs)]

pub mod against_fea;
pub mod calibrate;
pub mod case_sampling;
pub mod design;
pub mod plausible;
pub mod robot;
pub mod rod;
pub mod section;
pub mod solution_samples;

pub use nalgebra;

/// One standard atmosphere `[Pa]`: a gauge pressure cannot fall below −1 atm (vacuum).
pub use softkin::ATMOSPHERE;

/// The largest gravitational acceleration the front ends solve without `allow_beyond_range`
/// `[m/s²]`: 100 g, past any test rig (a centrifuge user says so).
pub const GRAVITY_BOUND: f64 = softkin::MAX_GRAVITY;

pub use calibrate::{
    calibrate, tip_errors, CalibrateError, CalibrateOptions, CalibrationFit, Reference, TipError,
};
pub use case_sampling::{grid, latin_hypercube, Rng};
pub use design::{
    default_design, thick_walls_design, Calibration, CalibrationProvenance, Chamber, ChamberShape,
    Design, DesignError, Material, MaterialModel, Mesh, MeshKind, Reinforcement, SectionKind,
    SectionProperties, WorkingRange, DEFAULT_DESIGN_TOML, DEFAULT_FEA_DATASET_JSON,
    THICK_WALLS_TOML,
};
pub use robot::{
    default_robot, Robot, RobotError, RobotSegment, RobotSimulator, RobotSolution,
    DEFAULT_ROBOT_TOML,
};
pub use rod::{solve, LoadCase, ShootingJacobian, SimError, Simulator, Solution, SolveOptions};
pub use section::{area_moments, uniaxial_stress, AreaMoments, FibreLaw, FIBRE_STRAIN_RANGE};
/// The angle of surface path `k` of `count` `[rad]`: the core's one definition
/// ([`softkin::path_angle`]), which the rod's output paths and the FEA mesher's paths share.
pub use softkin::path_angle;
pub use solution_samples::{failed_case, numbered_cases, Simulated};
