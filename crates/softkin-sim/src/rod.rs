//! The static Cosserat rod of the actuator, solved by shooting.
//!
//! # Model: a shearable, extensible (Simo–Reissner) rod
//!
//! The actuator's axis is a Cosserat rod: a centre line p(s) and a material frame R(s) = [d1 d2 d3]
//! (d3 normal to the cross-section, d1 towards chamber 0's side) over the undeformed arc length
//! s ∈ [0, L]. The cross-sections stay plane and rigid (no ballooning). The equilibrium equations
//! (Antman, *Nonlinear Problems of Elasticity*, ch. 8; Rucker & Webster, IEEE T-RO 27(6), 2011) are
//!
//! ```text
//! p' = R v            R' = R û          (v: shear/stretch, u: curvature & twist, material frame)
//! n' = −f             m' = −p' × n − l  (n, m: internal force and moment, base frame)
//! ```
//!
//! with n(s), m(s) the force and moment (about p(s)) that the part (s, L] exerts on [0, s]. The
//! shearable, extensible (Simo–Reissner) form is used rather than Kirchhoff's (v ≡ d3) because
//! chamber pressure *stretches* the actuator: the axial strain is first order in the pressure
//! (≈ 1 % at 230 mbar for the default design) and the fluid's axial force would be lost by an
//! inextensible rod; shear costs nothing extra and lets the same code reproduce Timoshenko
//! corrections. Kirchhoff's elastica is recovered for slender rods (checked against closed forms in
//! the tests, where the extensibility correction is ~1e-5).
//!
//! ## Constitutive law (hyperelastic fibres, about the geometric axis)
//!
//! The reference line is the geometric axis of the outer cylinder (so surface points are at the
//! outer radius around it). A fibre at (x, y) of the section has axial strain
//! e = ε + u₁·y − u₂·x (ε = v₃ − 1) and the uniaxial stress σ(e) of the material's own law
//! (Yeoh, neo-Hookean; see [`crate::section`]), so the material's axial force and bending
//! moments about the reference line are
//!
//! ```text
//! N = ∫σ(e) dA,   M1 = ∫σ(e)·y dA,   M2 = −∫σ(e)·x dA   (over the material area: disc minus
//!                                                          the chambers)
//! ```
//!
//! integrated exactly over the holed section. At small strain (σ = E·e) this is the linear law
//!
//! ```text
//! [N ]     [  A    S_x  −S_y ] [ε ]     S_x = ∫y dA, S_y = ∫x dA,
//! [M1] = E [ S_x  I_xx  −I_xy] [u1]     I_xx = ∫y² dA, I_yy = ∫x² dA, I_xy = ∫xy dA
//! [M2]     [−S_y −I_xy   I_yy] [u2]
//! ```
//!
//! which contains the neutral-axis shift and the product term of a holed, asymmetric section
//! (for a symmetric one S = 0, I_xy = 0 and it decouples into EA, EI); a linear-elastic
//! material keeps it exactly. Beyond small strain the rubber is softer in tension and stiffer in
//! compression (at ±30 % fibre strain the tangent is 0.6·E and 2·E): the neutral axis moves to
//! the compressed side, a bent actuator lengthens, and bending takes less moment than E·I·κ.
//! The law holds for fibre strains in [`crate::FIBRE_STRAIN_RANGE`] (−30 % to +50 %), the
//! rod's documented range of validity ([`Solution::fibre_strain`] reports a solution's
//! extremes). Shear and torsion stay linear: n₁,₂ = G·A·k·v₁,₂ (k: Cowper's coefficient of a
//! solid circle) and M3 = G·J·u₃ with J the centroidal polar moment (see
//! [`crate::SectionProperties`]). E and G are the small-strain moduli of the hyperelastic law,
//! [`crate::Material::youngs_modulus`] (E = 4·C10·(1 + ν)) and G = E/(2(1 + ν)) = 2·C10.
//!
//! Ballooning of thin chamber walls — the dominant nonlinearity of real actuators — is a change
//! of the section itself and is out of reach of a rod with rigid sections; that is the FEA
//! engine's job, and what the calibration's chamber-force growth carries over.
//!
//! *Calibration:* a design's `[calibration]` terms ([`crate::Calibration`], fitted to FEA by
//! `softkin calibrate`) scale this law in the chambered part — E·A by `axial_stiffness`, E·I by
//! `bending_stiffness` (the forces become D·F(D·z) of the strains z = (ε, u1, u2),
//! D = diag(√a, √b, √b); for the linear law the matrix D·K·D) — and each chamber's force
//! below by `chamber_force`·(1 + `chamber_force_growth`·|p|/E − `chamber_force_coupling`·Σ|p_j|/E)
//! (the sum over the other chambers, floored at 0): what a rigid section cannot see of
//! ballooning chambers, learned from FEA of the same design.
//!
//! ## Chamber pressure
//!
//! Cut the actuator at s inside the chambered part and take the distal piece *together with the
//! fluid in it* as a free body. Pressure on the chamber walls and on the closing cap is internal
//! to it; the only new load at the cut is the proximal fluid pushing on the distal fluid: a
//! pressure p on the chamber's cut area A, i.e. the force p·A·d3 at the chamber centroid r_c. So
//! the *total* resultants (material + fluid) obey the equilibrium equations above with the external
//! loads only, and the material carries
//!
//! ```text
//! n_mat = n + Σ p·A·d3                          (tension: pressure elongates the actuator)
//! m_mat = m + Σ (R r_c) × (p·A·d3)              (bends it away from the pressurised chamber)
//! ```
//!
//! This is the "effective tension" of pressurised pipes (Sparks, J. Energy Resour. Technol.
//! 106(1), 1984) and the pressure load used for fluidic continuum actuators (e.g. Trivedi, Lotfi &
//! Rahn, IEEE T-RO 24(4), 2008): in a closed chamber the fluid contributes p·A along the tangent at
//! the chamber centroid to the section's internal force. The end-cap forces are thereby included:
//! the jump of n_mat at the chambers' ends *is* the pressure on the closing walls; nothing is added
//! at the tip, where n(L) = tip force, m(L) = tip moment. Chamber 0 on +x gives
//! m_mat = −p·A·r_c·d2, a curvature u₂ < 0: the actuator bends towards −x. Without external loads
//! n = m = 0 and the curvature is exactly constant in the chambered part and zero in the solid base
//! and cap.
//!
//! ## Other loads
//!
//! Gravity: f = ρ·A(s)·g per unit undeformed length (material area of each section, base and cap
//! included), acting at the material centroid, hence l = (R c̄) × f. Tip force and tip moment: dead
//! loads in the base frame.
//!
//! ## Shooting
//!
//! The base is clamped (p(0) = 0, R(0) = I); the unknown base wrench n(0), m(0) (6 numbers,
//! scaled by EI/L² and EI/L of the most flexible section) is found by Levenberg–Marquardt
//! (`levenberg-marquardt` crate, forward-difference Jacobian) such that n(L), m(L) match the
//! applied tip force and moment. The ODEs are integrated with a classical fixed-step RK4 whose step
//! boundaries include the section boundaries (so the coefficients are smooth on every step and the
//! method keeps its 4th order); R is carried as a quaternion, renormalised after every step. The
//! initial guess is the base wrench that balances the loads on the undeformed rod; for dead loads
//! its force part is already exact. When that direct attempt stalls (a soft rod that hangs far
//! from the straight start: the residual has not dropped a thousandfold after 4 iterations) or
//! takes more than 12 iterations, a load continuation takes over: steps from the unloaded rod
//! that double after a success and shrink fourfold after a failure (down to 1/1024 of the load),
//! each started from the last equilibrium with its base moment extrapolated along the secant of
//! the last two. A start whose residual is beyond 6 (dimensionless) is not iterated from at all
//! (such starts stalled every time), except on steps below 1/64 of the load. On the slender soft
//! design under gravity this takes ~16 iterations (BENCHMARKS.md, "Built-in simulator").
//!
//! ## Sweeps
//!
//! [`Simulator::solve_sweep`] (what [`Simulator::simulate`], and so `softkin simulate` and the
//! demo, use) orders the cases along a path through load space and starts each case from its
//! predecessor's solution: the base moment extrapolated with a secant estimate of its
//! sensitivity to the loads, and the predecessor's shooting Jacobian, updated by Broyden's
//! method so that an iteration costs one integration instead of a Jacobian pass (~2
//! integrations) plus the trial steps. On the slender soft design under gravity (400 cases over
//! [0, 250 mbar]³) a case takes ~6 integrations and 0.4 Jacobians on average (the runs' cold
//! first cases included), against ~16 Jacobians and their trial integrations cold.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::storage::Owned;
use nalgebra::{Matrix3, Matrix3x6, Matrix6, SVector, Vector3, Vector6, U6};
use thiserror::Error;

use crate::design::{Design, DesignError, SectionKind};
use crate::section::{area_moments, FibreLaw, Near, SectionLaw};
use softkin::path_angle;

type State = SVector<f64, 13>;

/// Why a solve was refused or failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// The design does not pass [`Design::validate`].
    #[error("invalid design: {0}")]
    Design(#[from] DesignError),
    /// The load case does not fit the design or holds a non-finite number.
    #[error("bad load case: {field}: {message}")]
    BadLoad {
        /// The load-case field (`pressure`, `pressure[1]`, `gravity`, `tip_force`, `tip_moment`).
        field: String,
        /// What is wrong and what would be valid.
        message: String,
    },
    /// A solver option is out of range.
    #[error("bad option: {option}: {message}")]
    BadOptions {
        /// The option's name.
        option: &'static str,
        /// What is wrong and what would be valid.
        message: String,
    },
    /// The shooting method did not reach the tolerance; no solution is returned.
    #[error(
        "shooting did not converge: residual {residual:e} after {iterations} iterations \
         (try more max_iterations, a looser tolerance or a smaller load)"
    )]
    NotConverged {
        /// Best dimensionless tip residual reached (see [`Solution::residual`]).
        residual: f64,
        /// Levenberg–Marquardt iterations (Jacobian evaluations) spent, all attempts together.
        iterations: usize,
    },
    /// The solution strains fibres beyond the rod model's range of validity
    /// ([`crate::FIBRE_STRAIN_RANGE`], where its section law was fitted): what
    /// [`Simulator::simulate`] says of such a case unless allowed.
    #[error(
        "fibres strain from {:+.1} % to {:+.1} %, beyond the rod model's range of validity \
         ({:+.0} % to {:+.0} %, where its hyperelastic section law holds); a smaller load, or \
         allow it (`softkin simulate --allow-beyond-range`) to keep the solution",
        100.0 * strain[0],
        100.0 * strain[1],
        100.0 * crate::FIBRE_STRAIN_RANGE[0],
        100.0 * crate::FIBRE_STRAIN_RANGE[1]
    )]
    BeyondStrainRange {
        /// The solution's [`Solution::fibre_strain`], `[min, max]`.
        strain: [f64; 2],
    },
    /// One segment of a robot could not be solved ([`crate::RobotSimulator`]).
    #[error("segment {segment}: {source}")]
    Segment {
        /// The segment, base first from 0.
        segment: usize,
        /// Why its solve failed.
        source: Box<SimError>,
    },
    /// A robot's segments did not settle into one equilibrium ([`crate::RobotSimulator`]): an
    /// arm that cannot stand (upright and buckling, say), or a load too large for the chain.
    #[error(
        "the robot's segments did not settle: their base frames still moved by {change:e} \
         (relative) after {sweeps} sweeps (a chain that buckles has no equilibrium near the \
         straight one; try a smaller load)"
    )]
    ChainNotSettled {
        /// The last sweep's largest change of a base frame (fraction of the robot's length, or
        /// rad).
        change: f64,
        /// Sweeps made.
        sweeps: usize,
    },
}

/// One static load case. All vectors are in the base frame. The one load-case type of softkin:
/// the FEA engine takes it too (`softkin_fea::LoadCase` is this type; the deck applies the
/// pressures and gravity and refuses tip loads). Serialised as `{"pressure": [...], "gravity":
/// [...]}`, with `tip_force`/`tip_moment` only when non-zero.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LoadCase {
    /// Gauge pressure in each chamber `[Pa]`, one value per chamber of the design (empty for a rod).
    pub pressure: Vec<f64>,
    /// Gravitational acceleration `[m/s²]`, e.g. `[0.0, -9.81, 0.0]`; zero for none.
    #[serde(default)]
    pub gravity: [f64; 3],
    /// Dead force applied at the tip centre `[N]`.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub tip_force: [f64; 3],
    /// Dead moment applied at the tip `[N·m]`.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub tip_moment: [f64; 3],
}

fn is_zero(v: &[f64; 3]) -> bool {
    v.iter().all(|&x| x == 0.0)
}

impl LoadCase {
    /// Pressures only `[Pa]`, no gravity, no tip load.
    pub fn pressures(pressure: Vec<f64>) -> LoadCase {
        LoadCase {
            pressure,
            ..LoadCase::default()
        }
    }

    /// The same case with gravity `g` `[m/s²]`.
    #[must_use]
    pub fn with_gravity(self, g: [f64; 3]) -> LoadCase {
        LoadCase { gravity: g, ..self }
    }

    /// Whether any chamber is pressurised.
    pub fn has_pressure(&self) -> bool {
        self.pressure.iter().any(|&p| p != 0.0)
    }

    /// Whether gravity is non-zero.
    pub fn has_gravity(&self) -> bool {
        !is_zero(&self.gravity)
    }

    /// Whether a tip force or moment is applied.
    pub fn has_tip_load(&self) -> bool {
        !is_zero(&self.tip_force) || !is_zero(&self.tip_moment)
    }

    /// The same case with a tip force `[N]`.
    #[must_use]
    pub fn with_tip_force(self, f: [f64; 3]) -> LoadCase {
        LoadCase {
            tip_force: f,
            ..self
        }
    }

    /// The same case with a tip moment `[N·m]`.
    #[must_use]
    pub fn with_tip_moment(self, m: [f64; 3]) -> LoadCase {
        LoadCase {
            tip_moment: m,
            ..self
        }
    }

    pub(crate) fn check(&self, chambers: usize) -> Result<(), SimError> {
        if self.pressure.len() != chambers {
            return Err(SimError::BadLoad {
                field: "pressure".into(),
                message: format!(
                    "{} values given, the design has {chambers} chambers; give one pressure (Pa) \
                     per chamber",
                    self.pressure.len()
                ),
            });
        }
        for (i, p) in self.pressure.iter().enumerate() {
            if !p.is_finite() {
                return Err(SimError::BadLoad {
                    field: format!("pressure[{i}]"),
                    message: format!("{p} is not a finite number of Pa"),
                });
            }
            if *p < -crate::ATMOSPHERE {
                return Err(SimError::BadLoad {
                    field: format!("pressure[{i}]"),
                    message: format!(
                        "{p} Pa is below vacuum: gauge pressures cannot fall below -1 atm \
                         (-101325 Pa)"
                    ),
                });
            }
        }
        for (name, v) in [
            ("gravity", self.gravity),
            ("tip_force", self.tip_force),
            ("tip_moment", self.tip_moment),
        ] {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(SimError::BadLoad {
                    field: name.into(),
                    message: format!("{v:?} holds a non-finite number"),
                });
            }
        }
        Ok(())
    }
}

/// Solver settings. Check them with [`SolveOptions::check`] (done by [`Simulator::new`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SolveOptions {
    /// Points per output curve (backbone and each path), uniform in undeformed arc length, ≥ 2.
    /// Default 50.
    pub points: usize,
    /// Number of surface paths, ≥ 3, equally spaced starting at 180° (path 0 on −x). Default 3.
    pub paths: usize,
    /// Total RK4 steps over the length, shared among the sections in proportion to their length
    /// (at least one each), ≥ 1. Default 50: against 1 000 steps the tip moves by ~1e-10 m on
    /// the default design and at most 2e-8 m (1.4e-7 of the length) on the slender soft design
    /// over its working range with gravity (RK4's 4th order: 100 steps cut that 16-fold, at
    /// twice the cost of every integration).
    pub steps: usize,
    /// Largest accepted dimensionless tip residual (see [`Solution::residual`]), > 0. Default 1e-10.
    pub tolerance: f64,
    /// Most Levenberg–Marquardt iterations per attempt (at most 12 are used: an attempt that
    /// needs more is better retried in load steps), ≥ 1; a solve gives up after 21 times this
    /// many, all attempts together. Default 50.
    pub max_iterations: usize,
    /// How the shooting Jacobian is computed. Default [`ShootingJacobian::Variational`].
    pub jacobian: ShootingJacobian,
}

/// The Jacobian of the shooting residual (tip wrench mismatch) with respect to the base wrench.
/// Either way the residual, and so the solution, is the same; only the path to it differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ShootingJacobian {
    /// The variational equations of the rod integrated with it (one pass base → tip for all six
    /// columns): the force rows are exact (the internal force is affine in the base force), the
    /// moment rows the RK4 solution of the linearised moment and rotation equations.
    #[default]
    Variational,
    /// Forward differences: six more integrations (step 1e-7 relative).
    ForwardDifference,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            points: 50,
            paths: 3,
            steps: 50,
            tolerance: 1e-10,
            max_iterations: 50,
            jacobian: ShootingJacobian::Variational,
        }
    }
}

impl SolveOptions {
    /// Check every option's range.
    pub fn check(&self) -> Result<(), SimError> {
        let bad = |option, message: &str| {
            Err(SimError::BadOptions {
                option,
                message: message.into(),
            })
        };
        if self.points < 2 {
            return bad("points", "must be at least 2 (base and tip)");
        }
        if self.paths < 3 {
            return bad(
                "paths",
                "must be at least 3 (the reference tip frame needs 3)",
            );
        }
        if self.steps == 0 {
            return bad("steps", "must be at least 1");
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return bad("tolerance", "must be a positive finite number");
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be at least 1");
        }
        Ok(())
    }
}

/// The deformed actuator of one load case.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Undeformed arc length of each output point `[m]`, `points` values uniform in [0, L].
    pub s: Vec<f64>,
    /// Centre line p(s) at the output points, base to tip `[m]` (base frame).
    pub backbone: Vec<[f64; 3]>,
    /// Surface paths: `paths` curves of `points` points each, base to tip `[m]`, on the outer
    /// surface at the local outer radius, at material-frame angles 180° + 360°·k/paths (path 0 on
    /// −x, counter-clockwise about +z). Their mean is the backbone (exactly, up to rounding).
    pub paths: Vec<Vec<[f64; 3]>>,
    /// Curvature and twist u(s) in the material frame at the output points `[rad/m]`; at a section
    /// boundary the value of the section that starts there.
    pub curvature: Vec<[f64; 3]>,
    /// Shear and stretch v(s) in the material frame at the output points `[-]` (v = [0, 0, 1]
    /// undeformed).
    pub strain: Vec<[f64; 3]>,
    /// Tip pose T = [[R, p], [0, 1]] as a column-major 4×4 matrix (16 numbers, m).
    pub tip_frame: [f64; 16],
    /// Force the actuator exerts on its clamp, n(0) `[N]` (base frame); the clamp's reaction is the
    /// negative. For dead loads it equals the sum of the applied forces.
    pub base_force: [f64; 3],
    /// Moment about the origin the actuator exerts on its clamp, m(0) `[N·m]` (base frame).
    pub base_moment: [f64; 3],
    /// Dimensionless tip residual: ‖(n(L) − F_tip)·L²/EI, (m(L) − M_tip)·L/EI‖₂ with EI the
    /// smallest principal bending stiffness along the actuator.
    pub residual: f64,
    /// Levenberg–Marquardt iterations (Jacobian evaluations); 0 if the initial guess was exact
    /// (or, in a [`Simulator::solve_sweep`], if Broyden's updates of a neighbour's Jacobian
    /// sufficed).
    pub iterations: usize,
    /// The smallest and the largest axial fibre strain `[min, max]` over the output points,
    /// ε ± r·|(u₁, u₂)| at the outer radius r: inside [`crate::FIBRE_STRAIN_RANGE`] the section
    /// law holds (see the [module docs](self)); [`Solution::within_strain_range`] checks it.
    pub fibre_strain: [f64; 2],
}

impl Solution {
    /// Tip position `[m]`.
    pub fn tip_position(&self) -> [f64; 3] {
        [self.tip_frame[12], self.tip_frame[13], self.tip_frame[14]]
    }

    /// Unit tip tangent d3(L) (third column of the tip frame).
    pub fn tip_tangent(&self) -> [f64; 3] {
        [self.tip_frame[8], self.tip_frame[9], self.tip_frame[10]]
    }

    /// Bending angle at the tip `[rad]`: the angle between the tip tangent and +z.
    pub fn tip_angle(&self) -> f64 {
        self.tip_frame[10].clamp(-1.0, 1.0).acos()
    }

    /// `Ok` when every fibre strain of the solution lies in [`crate::FIBRE_STRAIN_RANGE`], the
    /// rod model's range of validity; else [`SimError::BeyondStrainRange`].
    pub fn within_strain_range(&self) -> Result<(), SimError> {
        let [lo, hi] = crate::FIBRE_STRAIN_RANGE;
        let [min, max] = self.fibre_strain;
        if min >= lo && max <= hi {
            Ok(())
        } else {
            Err(SimError::BeyondStrainRange {
                strain: self.fibre_strain,
            })
        }
    }
}

/// Solve one load case: a convenience for `Simulator::new(design, opts)?.solve(case)`. For many
/// cases build a [`Simulator`] once.
///
/// ```
/// use softkin_sim::{default_design, solve, LoadCase, SolveOptions};
/// let sol = solve(&default_design(), &LoadCase::pressures(vec![23e3, 0.0, 0.0]),
///                 &SolveOptions::default())?;
/// assert!(sol.tip_position()[0] < 0.0); // bends away from chamber 0 (+x)
/// # Ok::<(), softkin_sim::SimError>(())
/// ```
pub fn solve(design: &Design, case: &LoadCase, opts: &SolveOptions) -> Result<Solution, SimError> {
    Simulator::new(design, opts)?.solve(case)
}

/// Section-dependent ODE coefficients at one arc length (load-independent).
#[derive(Debug, Clone, Copy)]
struct Coeffs {
    /// Compliance (N, M1, M2) → (ε, u1, u2) about the reference axis `[1/N, 1/(N·m)…]`.
    cb: Matrix3<f64>,
    /// 1/(G·A·k) `[1/N]`.
    inv_shear: f64,
    /// 1/(G·J) `[1/(N·m²)]`.
    inv_torsion: f64,
    /// ρ·A `[kg/m]`.
    rho_a: f64,
    /// Material centroid in the section frame `[m]`.
    centroid: Vector3<f64>,
    /// Index of the section (into `Simulator::sections`).
    section: usize,
    /// Index of the section law (into `Simulator::laws`).
    law: usize,
    /// Outer radius `[m]` (curvature × radius is a fibre strain).
    radius: f64,
}

#[derive(Debug, Clone)]
struct Step {
    s: f64,
    h: f64,
    section: usize,
    /// Coefficients at s, s + h/2, s + h (the latter as the left limit inside the section).
    c: [Coeffs; 3],
}

/// Where an output point lies on the step grid, with its coefficients (load-independent).
#[derive(Debug, Clone)]
struct SamplePoint {
    /// The step it starts from (`steps.len()`: the tip, after the last step).
    step: usize,
    /// Distance from that step's start `[m]`.
    d: f64,
    /// Stage coefficients of the partial step (None: the point is the node itself).
    partial: Option<[Coeffs; 3]>,
    /// Coefficients at the point (for u, v).
    at: Coeffs,
    /// Outer radius at the point `[m]`.
    radius: f64,
}

#[derive(Debug, Clone, Copy)]
struct Section {
    kind: SectionKind,
    s0: f64,
    s1: f64,
}

/// The last solution of a section law (its index, strains, forces, compliance), per solve.
type Hint = std::cell::Cell<Option<(usize, Near)>>;

/// Load-case dependent data for the integrator (and the section laws it needs).
#[derive(Debug, Clone, Copy)]
struct Loads<'a> {
    laws: &'a [SectionLaw],
    /// The last strains the section law found, with its index: Newton's start for the next
    /// point (strains change little from one RK4 stage to the next).
    hint: &'a Hint,
    g: Vector3<f64>,
    /// Fluid force and moment on the cut, section frame, per section (zero outside the chambers).
    fluid_n: [Vector3<f64>; 3],
    fluid_m: [Vector3<f64>; 3],
    tip_force: Vector3<f64>,
    tip_moment: Vector3<f64>,
}

impl<'a> Loads<'a> {
    fn scaled(&self, t: f64) -> Loads<'a> {
        Loads {
            laws: self.laws,
            hint: self.hint,
            g: self.g * t,
            fluid_n: self.fluid_n.map(|v| v * t),
            fluid_m: self.fluid_m.map(|v| v * t),
            tip_force: self.tip_force * t,
            tip_moment: self.tip_moment * t,
        }
    }
}

/// RK4 steps per section in proportion to its length, at least one each, summing to `steps`.
fn steps_per_section(secs: &[Section], length: f64, steps: usize) -> Vec<usize> {
    let mut counts: Vec<usize> = secs
        .iter()
        .map(|s| (((s.s1 - s.s0) / length * steps as f64).round() as usize).max(1))
        .collect();
    while counts.iter().sum::<usize>() > steps {
        if let Some(c) = counts.iter_mut().filter(|c| **c > 1).max() {
            *c -= 1;
        }
    }
    while counts.iter().sum::<usize>() < steps {
        if let Some((i, _)) = secs.iter().enumerate().max_by(|a, b| {
            let ha = (a.1.s1 - a.1.s0) / counts[a.0] as f64;
            let hb = (b.1.s1 - b.1.s0) / counts[b.0] as f64;
            ha.total_cmp(&hb)
        }) {
            counts[i] += 1;
        }
    }
    counts
}

/// A design prepared for solving: geometry, section coefficients at every RK4 stage and the output
/// sampling, computed once and shared by all load cases.
#[derive(Debug, Clone)]
pub struct Simulator {
    design: Design,
    opts: SolveOptions,
    sections: Vec<Section>,
    steps: Vec<Step>,
    /// (area `[m²]`, centroid in the section frame `[m]`) per chamber.
    chambers: Vec<(f64, Vector3<f64>)>,
    /// Bending stiffness used for scaling `[N·m²]`.
    ei_ref: f64,
    /// Fibre laws of the body and the cap material.
    fibres: [FibreLaw; 2],
    /// The distinct section laws (one per section of a prismatic design), with their keys
    /// (section, outer radius bits).
    laws: Vec<SectionLaw>,
    law_keys: Vec<(usize, u64)>,
    samples: Vec<f64>,
    plan: Vec<SamplePoint>,
    path_dirs: Vec<(f64, f64)>,
}

impl Simulator {
    /// Validate the design and the options and precompute the section coefficients.
    pub fn new(design: &Design, opts: &SolveOptions) -> Result<Simulator, SimError> {
        design.validate()?;
        opts.check()?;
        let secs: Vec<Section> = design
            .sections()
            .into_iter()
            .map(|(kind, s0, s1)| Section { kind, s0, s1 })
            .collect();
        if opts.steps < secs.len() {
            return Err(SimError::BadOptions {
                option: "steps",
                message: format!(
                    "{} steps cannot cover {} sections; give at least one per section",
                    opts.steps,
                    secs.len()
                ),
            });
        }
        let length = design.length;
        let counts = steps_per_section(&secs, length, opts.steps);
        let mut sim = Simulator {
            design: design.clone(),
            opts: opts.clone(),
            sections: secs.clone(),
            steps: Vec::with_capacity(opts.steps),
            chambers: design
                .chambers
                .iter()
                .map(|c| {
                    let [x, y] = c.centroid();
                    (c.area(), Vector3::new(x, y, 0.0))
                })
                .collect(),
            ei_ref: f64::INFINITY,
            fibres: [
                FibreLaw::of(design.material(SectionKind::Base)),
                FibreLaw::of(design.material(SectionKind::Cap)),
            ],
            laws: Vec::new(),
            law_keys: Vec::new(),
            samples: (0..opts.points)
                .map(|i| length * i as f64 / (opts.points - 1) as f64)
                .collect(),
            plan: Vec::with_capacity(opts.points),
            path_dirs: (0..opts.paths)
                .map(|k| {
                    let a = path_angle(k, opts.paths);
                    (a.cos(), a.sin())
                })
                .collect(),
        };
        sim.integration_steps(&counts)?;
        sim.plan_samples()?;
        Ok(sim)
    }

    /// The RK4 steps of every section (`counts[i]` equal steps in section i) with their section
    /// coefficients at the three stages, and the reference bending stiffness (smallest
    /// principal EI over the sections' ends and middles).
    fn integration_steps(&mut self, counts: &[usize]) -> Result<(), SimError> {
        let sections = self.sections.clone();
        for (i, (sec, &n)) in sections.iter().zip(counts).enumerate() {
            let h = (sec.s1 - sec.s0) / n as f64;
            for j in 0..n {
                let s = sec.s0 + h * j as f64;
                let s_end = if j + 1 == n { sec.s1 } else { s + h };
                let c = [
                    self.coeffs(i, s)?,
                    self.coeffs(i, 0.5 * (s + s_end))?,
                    self.coeffs(i, s_end)?,
                ];
                self.steps.push(Step {
                    s,
                    h: s_end - s,
                    section: i,
                    c,
                });
            }
            for s in [sec.s0, 0.5 * (sec.s0 + sec.s1), sec.s1] {
                let p = self.design.section_properties_of(sec.kind, s);
                let [a, b, c] = p.bending_stiffness;
                let ei_min = 0.5 * (a + b) - (0.25 * (a - b).powi(2) + c * c).sqrt();
                self.ei_ref = self.ei_ref.min(ei_min);
            }
        }
        Ok(())
    }

    /// Where each output point lies: its step, the partial step to it and its coefficients.
    fn plan_samples(&mut self) -> Result<(), SimError> {
        let length = self.design.length;
        let eps = 1e-9 * length;
        let last = self.sections.len() - 1;
        for s in self.samples.clone() {
            let found = self
                .steps
                .iter()
                .enumerate()
                .find(|(_, st)| s >= st.s - eps && s < st.s + st.h - eps)
                .map(|(k, st)| (k, st.s, st.section));
            let sp = match found {
                Some((k, st_s, section)) => {
                    let d = (s - st_s).max(0.0);
                    let partial = if d <= eps {
                        None
                    } else {
                        Some([
                            self.coeffs(section, st_s)?,
                            self.coeffs(section, st_s + 0.5 * d)?,
                            self.coeffs(section, st_s + d)?,
                        ])
                    };
                    SamplePoint {
                        step: k,
                        d,
                        partial,
                        at: self.coeffs(section, s)?,
                        radius: self.design.outer_radius_at(s),
                    }
                }
                None => SamplePoint {
                    step: self.steps.len(),
                    d: 0.0,
                    partial: None,
                    at: self.coeffs(last, length)?,
                    radius: self.design.outer_radius_at(length),
                },
            };
            self.plan.push(sp);
        }
        Ok(())
    }

    /// The design this simulator solves.
    pub fn design(&self) -> &Design {
        &self.design
    }

    /// The options it was built with.
    pub fn options(&self) -> &SolveOptions {
        &self.opts
    }

    /// The bending stiffness that scales the residual `[N·m²]` (smallest principal EI).
    pub fn reference_bending_stiffness(&self) -> f64 {
        self.ei_ref
    }

    fn coeffs(&mut self, section: usize, s: f64) -> Result<Coeffs, SimError> {
        let kind = self.sections[section].kind;
        let p = self.design.section_properties_of(kind, s);
        let (a, [xb, yb]) = (p.area, p.centroid);
        let [ixx, iyy, ixy] = p.second_moment;
        let (sx, sy) = (a * yb, a * xb);
        // Moments about the reference axis from the centroidal ones (parallel axes).
        let (ixx_r, iyy_r, ixy_r) = (ixx + a * yb * yb, iyy + a * xb * xb, ixy + a * xb * yb);
        let mut k =
            p.youngs_modulus * Matrix3::new(a, sx, -sy, sx, ixx_r, -ixy_r, -sy, -ixy_r, iyy_r);
        let mut scale = [1.0; 3];
        if let (Some(c), SectionKind::Chambered) = (&self.design.calibration, kind) {
            scale = [
                c.axial_stiffness.sqrt(),
                c.bending_stiffness.sqrt(),
                c.bending_stiffness.sqrt(),
            ];
            // D·K·D: E·A × axial_stiffness, E·I × bending_stiffness, the coupling × their
            // geometric mean (positive definite whenever K is).
            let d = Matrix3::from_diagonal(&Vector3::from(scale));
            k = d * k * d;
        }
        let cb = k.try_inverse().ok_or_else(|| {
            SimError::Design(DesignError::Invalid {
                key: "chambers".into(),
                message: format!("the section at s = {s} m has a singular stiffness"),
            })
        })?;
        let key = (section, p.outer_radius.to_bits());
        let law = match self.law_keys.iter().position(|k| *k == key) {
            Some(i) => i,
            None => {
                let fibre = &self.fibres[usize::from(kind == SectionKind::Cap)];
                let mu = area_moments(&self.design, kind, s);
                self.laws.push(SectionLaw::new(&mu, fibre, scale));
                self.law_keys.push(key);
                self.laws.len() - 1
            }
        };
        Ok(Coeffs {
            cb,
            inv_shear: 1.0 / p.shear_stiffness,
            inv_torsion: 1.0 / p.torsional_stiffness,
            rho_a: p.mass_per_length,
            centroid: Vector3::new(xb, yb, 0.0),
            section,
            law,
            radius: p.outer_radius,
        })
    }

    fn loads<'a>(&'a self, case: &LoadCase, hint: &'a Hint) -> Loads<'a> {
        let mut l = Loads {
            laws: &self.laws,
            hint,
            g: Vector3::from(case.gravity),
            fluid_n: [Vector3::zeros(); 3],
            fluid_m: [Vector3::zeros(); 3],
            tip_force: Vector3::from(case.tip_force),
            tip_moment: Vector3::from(case.tip_moment),
        };
        for (i, sec) in self.sections.iter().enumerate() {
            if sec.kind == SectionKind::Chambered {
                let e = self.design.body.youngs_modulus();
                let total: f64 = case.pressure.iter().map(|p| p.abs()).sum();
                for (&(area, rc), &p) in self.chambers.iter().zip(&case.pressure) {
                    // The proximal fluid pushes the distal one with p·A along d3; the reaction on
                    // the proximal part, −p·A·d3 at r_c, is the fluid's share of (n, m). A
                    // calibration scales the force (ballooning chambers push harder, less so
                    // beside pressurised neighbours).
                    let factor = self.design.calibration.as_ref().map_or(1.0, |c| {
                        c.chamber_force_factor(p, (total - p.abs()).max(0.0), e)
                    });
                    let f = Vector3::new(0.0, 0.0, -p * area * factor);
                    l.fluid_n[i] += f;
                    l.fluid_m[i] += rc.cross(&f);
                }
            }
        }
        l
    }

    /// Solve one load case (see the [module docs](self) for the model).
    ///
    /// Errors: [`SimError::BadLoad`] if the pressures do not match the chambers or a number is not
    /// finite; [`SimError::NotConverged`] if the residual stays above the tolerance (after a direct
    /// attempt and a load-stepping continuation) — never a solution that misses the tolerance.
    pub fn solve(&self, case: &LoadCase) -> Result<Solution, SimError> {
        self.solve_from(case, None)
    }

    /// [`Simulator::solve`] starting from the base moment of `near`, a solution of a nearby load
    /// case (the force part of the start is the dead loads' exact balance, as always): where
    /// loads change little from solve to solve — the sweeps of a robot's block iteration, a
    /// continuation — the shooting then starts next to the answer. The result meets the same
    /// tolerance; if the direct attempt from there fails, the usual attempts follow.
    pub fn solve_near(&self, case: &LoadCase, near: &Solution) -> Result<Solution, SimError> {
        let ms = self.scale_moment();
        let m = Vector3::from(near.base_moment) / ms;
        if !m.iter().all(|v| v.is_finite()) {
            return self.solve(case);
        }
        self.solve_from(case, Some(m))
    }

    /// Solve every case, in the order given, and return their results in that order — as
    /// [`Simulator::solve`] would, to its tolerance, but faster for a sweep of many nearby cases:
    /// the cases are ordered along a path through load space (a Morton curve over the
    /// normalised pressures, gravity and tip loads, then nearest neighbours within each run),
    /// cut into runs (an eighth of the sweep, 32 to 512 cases), and each case of a run is started from the previous
    /// one's solution with that solution's shooting Jacobian, updated by Broyden's method
    /// (one integration per iteration; the Jacobian is recomputed only where the update stops
    /// helping). A case whose warm start fails is solved as [`Simulator::solve`] does. Runs are
    /// solved in parallel (rayon) when `parallel`; the runs, and so the results, do not depend
    /// on the number of threads. A solution agrees with [`Simulator::solve`]'s to the
    /// tolerance (tips within ~1e-11 m on the soft designs), not bit for bit.
    pub fn solve_sweep(
        &self,
        cases: &[LoadCase],
        parallel: bool,
    ) -> Vec<Result<Solution, SimError>> {
        self.solve_sweep_with(cases, parallel, &|| {})
    }

    /// [`Simulator::solve_sweep`], calling `done` once per finished case (from any thread).
    pub(crate) fn solve_sweep_with(
        &self,
        cases: &[LoadCase],
        parallel: bool,
        done: &(dyn Fn() + Sync),
    ) -> Vec<Result<Solution, SimError>> {
        use rayon::prelude::*;
        let (order, unit) = sweep_order(cases);
        let runs: Vec<&[usize]> = order.chunks(sweep_run(cases.len())).collect();
        let solve_run = |run: &&[usize]| -> Vec<(usize, Result<Solution, SimError>)> {
            let mut state: Option<RunState> = None;
            run.iter()
                .enumerate()
                .map(|(pos, &i)| {
                    let q = &unit[i];
                    // The last case of a run starts nothing: no Jacobian for it.
                    let last = pos + 1 == run.len();
                    let result = match &state {
                        Some(st) => {
                            let mut start = st.warm;
                            for (k, s) in st.sensitivity.iter().enumerate() {
                                start.x += s * (q[k] - st.q[k]);
                            }
                            self.solve_warm(&cases[i], &start, &st.warm.x, last)
                        }
                        None => self.solve_cold_with_jacobian(&cases[i], last),
                    };
                    done();
                    match result {
                        Ok((sol, w)) => {
                            state = Some(match state.take() {
                                None => RunState {
                                    warm: w,
                                    q: q.clone(),
                                    sensitivity: vec![Vector6::zeros(); q.len()],
                                },
                                Some(mut st) => {
                                    let dq: Vec<f64> =
                                        q.iter().zip(&st.q).map(|(a, b)| a - b).collect();
                                    let dd: f64 = dq.iter().map(|v| v * v).sum();
                                    if dd > 0.0 {
                                        let mut miss = w.x - st.warm.x;
                                        for (s, d) in st.sensitivity.iter().zip(&dq) {
                                            miss -= s * *d;
                                        }
                                        for (s, d) in st.sensitivity.iter_mut().zip(&dq) {
                                            *s += miss * (*d / dd);
                                        }
                                    }
                                    st.warm = w;
                                    st.q = q.clone();
                                    st
                                }
                            });
                            (i, Ok(sol))
                        }
                        Err(e) => (i, Err(e)),
                    }
                })
                .collect()
        };
        let solved: Vec<Vec<(usize, Result<Solution, SimError>)>> = if parallel {
            runs.par_iter().map(solve_run).collect()
        } else {
            runs.iter().map(solve_run).collect()
        };
        let mut out: Vec<Option<Result<Solution, SimError>>> =
            (0..cases.len()).map(|_| None).collect();
        for (i, r) in solved.into_iter().flatten() {
            out[i] = Some(r);
        }
        out.into_iter()
            .map(|r| r.expect("every case is in one run"))
            .collect()
    }

    /// [`Simulator::solve`] and the warm start its solution gives (the shooting Jacobian there).
    /// Without `jacobian` (nothing will start from it) the Jacobian is left zero.
    fn solve_cold_with_jacobian(
        &self,
        case: &LoadCase,
        jacobian: bool,
    ) -> Result<(Solution, WarmStart), SimError> {
        let sol = self.solve(case)?;
        let w = self.warm_start(case, &sol, jacobian);
        Ok((sol, w))
    }

    /// The warm start a solution of `case` gives: its unknowns and, with `jacobian`, the
    /// shooting Jacobian there (else zero).
    fn warm_start(&self, case: &LoadCase, sol: &Solution, jacobian: bool) -> WarmStart {
        let x = self.scaled_base_wrench(sol);
        let j = if jacobian {
            let hint = Hint::new(None);
            self.variational_jacobian(&x, &self.loads(case, &hint))
        } else {
            Matrix6::zeros()
        };
        WarmStart { x, j }
    }

    /// The scaled unknowns of a solution's base wrench.
    fn scaled_base_wrench(&self, sol: &Solution) -> Vector6<f64> {
        let (fs, ms) = (self.scale_force(), self.scale_moment());
        let mut x = Vector6::zeros();
        for i in 0..3 {
            x[i] = sol.base_force[i] / fs;
            x[3 + i] = sol.base_moment[i] / ms;
        }
        x
    }

    /// Broyden's method from `warm` (a base moment predicted from nearby cases' solutions — the
    /// force part is the dead loads' exact balance, as always — and a nearby solution's
    /// Jacobian); when the warm start does not converge within [`WARM_SHOTS`] integrations,
    /// the case is solved as [`Simulator::solve_near`] does from `near`, the nearby solution's
    /// unknowns (with `last`, no Jacobian is computed for the warm start it returns).
    fn solve_warm(
        &self,
        case: &LoadCase,
        warm: &WarmStart,
        near: &Vector6<f64>,
        last: bool,
    ) -> Result<(Solution, WarmStart), SimError> {
        case.check(self.design.chambers.len())?;
        let hint = Hint::new(None);
        let loads = self.loads(case, &hint);
        let mut x = self.initial_guess(&loads);
        x.fixed_rows_mut::<3>(3)
            .copy_from(&warm.x.fixed_rows::<3>(3));
        let mut r = self.residual(&x, &loads);
        let mut norm = r.norm();
        let mut j = warm.j;
        let mut jacobians = 0;
        let mut fresh = false;
        for _ in 0..WARM_SHOTS {
            if !norm.is_finite() {
                break;
            }
            if norm <= self.opts.tolerance {
                let sol = self.sample(&x, &loads, norm, jacobians);
                return Ok((sol, WarmStart { x, j }));
            }
            let Some(dx) = j.lu().solve(&(-r)) else {
                break;
            };
            let xn = x + dx;
            let rn = self.residual(&xn, &loads);
            let nn = rn.norm();
            if nn.is_finite() && nn < WARM_DECREASE * norm {
                // Broyden's ("good") update: the secant condition J dx = Δr.
                let dd = dx.norm_squared();
                if dd > 0.0 {
                    j += ((rn - r) - j * dx) * dx.transpose() / dd;
                }
                x = xn;
                r = rn;
                norm = nn;
                fresh = false;
            } else if !fresh {
                // The secant model no longer predicts: a true Jacobian here, then retry.
                j = self.variational_jacobian(&x, &loads);
                jacobians += 1;
                fresh = true;
                if !j.iter().all(|v| v.is_finite()) {
                    break;
                }
            } else {
                break;
            }
        }
        let sol = self.solve_from(case, Some(near.fixed_rows::<3>(3).into_owned()))?;
        let w = self.warm_start(case, &sol, !last);
        Ok((sol, w))
    }

    /// [`Simulator::solve`], the direct attempt starting from the scaled base moment `moment`
    /// when given.
    fn solve_from(
        &self,
        case: &LoadCase,
        moment: Option<Vector3<f64>>,
    ) -> Result<Solution, SimError> {
        case.check(self.design.chambers.len())?;
        let hint = Hint::new(None);
        let loads = self.loads(case, &hint);
        let mut iterations = 0;
        // The direct attempt, from the dead loads' balance on the straight rod (or `moment`).
        let mut x = self.initial_guess(&loads);
        if let Some(m) = moment {
            x.fixed_rows_mut::<3>(3).copy_from(&m);
        }
        let budget = self.opts.max_iterations.min(DIRECT_ATTEMPT_ITERATIONS);
        let (x, residual, it) = self.shoot_solve(&loads, x, budget, true);
        iterations += it;
        // (NaN compares false: a blown-up attempt fails too.)
        if residual <= self.opts.tolerance {
            return Ok(self.sample(&x, &loads, residual, iterations));
        }
        // Best residual reached under the full load.
        let mut best = if residual.is_nan() {
            f64::INFINITY
        } else {
            residual
        };
        // Continuation from the unloaded rod: load steps that double after a success and
        // shrink fourfold after a failure, each starting from the last equilibrium with its
        // base moment extrapolated along the secant of the last two (the force part of a start
        // is exact for dead loads).
        let mut done = (0.0, Vector6::zeros());
        let mut before: Option<(f64, Vector6<f64>)> = None;
        let mut step = 0.25;
        let total = CONTINUATION_BUDGETS * self.opts.max_iterations;
        while step >= MIN_LOAD_STEP && iterations < total {
            let t = (done.0 + step).min(1.0);
            let l = loads.scaled(t);
            let mut x = self.initial_guess(&l);
            if done.0 > 0.0 {
                let mut m = done.1.fixed_rows::<3>(3).into_owned();
                if let Some((t0, x0)) = before {
                    let slope = (done.1 - x0).fixed_rows::<3>(3) / (done.0 - t0);
                    m += slope * (t - done.0);
                }
                x.fixed_rows_mut::<3>(3).copy_from(&m);
            }
            // Small steps are always tried: the screen only saves iterations on large ones.
            let (xk, r, it) = self.shoot_solve(&l, x, budget, step > SCREENED_STEPS_ABOVE);
            iterations += it;
            if r <= self.opts.tolerance {
                if t >= 1.0 {
                    return Ok(self.sample(&xk, &loads, r, iterations));
                }
                before = Some(done);
                done = (t, xk);
                step *= 2.0;
            } else {
                if t >= 1.0 && !r.is_nan() {
                    best = best.min(r);
                }
                step *= 0.25;
            }
        }
        Err(SimError::NotConverged {
            residual: best,
            iterations,
        })
    }

    /// Levenberg–Marquardt from `x0`; returns (best x, its residual norm, iterations).
    /// At most `budget` Jacobians (iterations).
    /// With `screen`, a start whose residual exceeds [`HOPELESS_RESIDUAL`] is not iterated
    /// from (returned as it is, 0 iterations).
    fn shoot_solve(
        &self,
        loads: &Loads,
        x0: Vector6<f64>,
        budget: usize,
        screen: bool,
    ) -> (Vector6<f64>, f64, usize) {
        let problem = Shooting::new(self, loads, x0, budget);
        // (A start that blew up has the finite BLOWN_UP residual, never NaN.)
        let hopeless = screen && problem.best_norm > HOPELESS_RESIDUAL;
        if problem.best_norm <= self.opts.tolerance || hopeless {
            return (problem.best_x, problem.best_norm, 0);
        }
        let lm = LevenbergMarquardt::new().with_patience(4 * budget + 10);
        let (problem, _report) = lm.minimize(problem);
        (
            problem.best_x,
            problem.best_norm,
            problem.jacobians.get().min(budget),
        )
    }

    fn scale_force(&self) -> f64 {
        self.ei_ref / (self.design.length * self.design.length)
    }

    fn scale_moment(&self) -> f64 {
        self.ei_ref / self.design.length
    }

    /// Base wrench balancing the loads on the undeformed straight rod (scaled unknowns).
    fn initial_guess(&self, loads: &Loads) -> Vector6<f64> {
        let mut n = loads.tip_force;
        let mut m = loads.tip_moment + Vector3::new(0.0, 0.0, self.design.length).cross(&n);
        for st in &self.steps {
            // Simpson's rule on each step (exact for the quadratic ρA of a taper).
            let w = [st.h / 6.0, 4.0 * st.h / 6.0, st.h / 6.0];
            for (j, c) in st.c.iter().enumerate() {
                let s = st.s + 0.5 * st.h * j as f64;
                let f = loads.g * c.rho_a;
                n += f * w[j];
                m += (Vector3::new(0.0, 0.0, s) + c.centroid).cross(&f) * w[j];
            }
        }
        let mut x = Vector6::zeros();
        x.fixed_rows_mut::<3>(0)
            .copy_from(&(n / self.scale_force()));
        x.fixed_rows_mut::<3>(3)
            .copy_from(&(m / self.scale_moment()));
        x
    }

    fn base_state(&self, x: &Vector6<f64>) -> State {
        let mut y = State::zeros();
        y[3] = 1.0;
        let (fs, ms) = (self.scale_force(), self.scale_moment());
        for i in 0..3 {
            y[7 + i] = x[i] * fs;
            y[10 + i] = x[3 + i] * ms;
        }
        y
    }

    /// Integrate from the base to the tip (no allocation).
    fn shoot(&self, x: &Vector6<f64>, loads: &Loads) -> State {
        let mut y = self.base_state(x);
        for st in &self.steps {
            y = rk4(&y, st.h, &st.c, loads);
        }
        y
    }

    /// Scaled tip residual for the scaled base wrench `x`.
    fn residual(&self, x: &Vector6<f64>, loads: &Loads) -> Vector6<f64> {
        let y = self.shoot(x, loads);
        let (fs, ms) = (self.scale_force(), self.scale_moment());
        let mut r = Vector6::zeros();
        for i in 0..3 {
            r[i] = (y[7 + i] - loads.tip_force[i]) / fs;
            r[3 + i] = (y[10 + i] - loads.tip_moment[i]) / ms;
        }
        r
    }

    /// The shooting Jacobian ∂residual/∂x at `x` from the variational equations (see
    /// [`ShootingJacobian::Variational`]).
    ///
    /// With the rotation perturbed in the body frame, δR = R[δθ]×, one column per unknown, the
    /// linearised equations along the rod are δθ' = δu − u × δθ and
    /// δm' = n × δp' − p' × δn − (R(δθ × c)) × f, where p' = R v, δp' = R(δv − v × δθ), and δv,
    /// δu come from the constitutive law applied to δ(Rᵀn) = Rᵀδn + (Rᵀn) × δθ and
    /// δ(Rᵀm) = Rᵀδm + (Rᵀm) × δθ. The internal force is n(s) = n₀ − ∫ρA g: its derivative is
    /// the identity in the base force and zero in the base moment, at every s and in the RK4
    /// steps alike. δθ and δm are integrated by the same RK4 steps as the rod, at the same
    /// stage states.
    fn variational_jacobian(&self, x: &Vector6<f64>, loads: &Loads) -> Matrix6<f64> {
        let (fs, ms) = (self.scale_force(), self.scale_moment());
        // δn: fs·e_k for the three force unknowns, zero for the moments.
        let mut dn = Matrix3x6::zeros();
        dn.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
        dn *= fs;
        let mut theta = Matrix3x6::zeros();
        let mut dm = Matrix3x6::zeros();
        dm.fixed_view_mut::<3, 3>(0, 3).fill_with_identity();
        dm *= ms;
        let mut y = self.base_state(x);
        for st in &self.steps {
            let h = st.h;
            let (k1, t1, m1) = tangent(&y, &theta, &dm, &dn, &st.c[0], loads);
            let y2 = y + k1 * (0.5 * h);
            let (k2, t2, m2) = tangent(
                &y2,
                &(theta + t1 * (0.5 * h)),
                &(dm + m1 * (0.5 * h)),
                &dn,
                &st.c[1],
                loads,
            );
            let y3 = y + k2 * (0.5 * h);
            let (k3, t3, m3) = tangent(
                &y3,
                &(theta + t2 * (0.5 * h)),
                &(dm + m2 * (0.5 * h)),
                &dn,
                &st.c[1],
                loads,
            );
            let y4 = y + k3 * h;
            let (k4, t4, m4) =
                tangent(&y4, &(theta + t3 * h), &(dm + m3 * h), &dn, &st.c[2], loads);
            theta += (t1 + (t2 + t3) * 2.0 + t4) * (h / 6.0);
            dm += (m1 + (m2 + m3) * 2.0 + m4) * (h / 6.0);
            // The rod's own step, as `rk4` takes it (the same stages, then the normalisation).
            let mut out = y + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
            let qn = (out[3] * out[3] + out[4] * out[4] + out[5] * out[5] + out[6] * out[6]).sqrt();
            for i in 3..7 {
                out[i] /= qn;
            }
            y = out;
        }
        let mut j = Matrix6::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
        j.fixed_view_mut::<3, 6>(3, 0).copy_from(&(dm / ms));
        j
    }

    /// Integrate the converged solution once more and sample the outputs.
    fn sample(
        &self,
        x: &Vector6<f64>,
        loads: &Loads,
        residual: f64,
        iterations: usize,
    ) -> Solution {
        let npts = self.samples.len();
        let mut sol = Solution {
            s: self.samples.clone(),
            backbone: Vec::with_capacity(npts),
            paths: vec![Vec::with_capacity(npts); self.path_dirs.len()],
            curvature: Vec::with_capacity(npts),
            strain: Vec::with_capacity(npts),
            tip_frame: [0.0; 16],
            base_force: [0.0; 3],
            base_moment: [0.0; 3],
            residual,
            iterations,
            fibre_strain: [f64::INFINITY, f64::NEG_INFINITY],
        };
        let y0 = self.base_state(x);
        for i in 0..3 {
            sol.base_force[i] = y0[7 + i];
            sol.base_moment[i] = y0[10 + i];
        }
        let emit = |sol: &mut Solution, y: &State, sp: &SamplePoint| {
            let (r, v, u) = strains(y, &sp.at, loads);
            let p = Vector3::new(y[0], y[1], y[2]);
            sol.backbone.push(p.into());
            sol.curvature.push(u.into());
            sol.strain.push(v.into());
            let (axial, bend) = (v.z - 1.0, sp.radius * u.x.hypot(u.y));
            sol.fibre_strain[0] = sol.fibre_strain[0].min(axial - bend);
            sol.fibre_strain[1] = sol.fibre_strain[1].max(axial + bend);
            for (path, &(cs, sn)) in sol.paths.iter_mut().zip(&self.path_dirs) {
                let q = p + r * Vector3::new(sp.radius * cs, sp.radius * sn, 0.0);
                path.push(q.into());
            }
        };
        let mut y = y0;
        let mut plan = self.plan.iter().peekable();
        for (k, st) in self.steps.iter().enumerate() {
            while let Some(sp) = plan.next_if(|sp| sp.step == k) {
                match &sp.partial {
                    None => emit(&mut sol, &y, sp),
                    // Dense output: one partial RK4 step from the node (same order as the steps).
                    Some(c) => emit(&mut sol, &rk4(&y, sp.d, c, loads), sp),
                }
            }
            y = rk4(&y, st.h, &st.c, loads);
        }
        for sp in plan {
            emit(&mut sol, &y, sp);
        }
        let r = rotation(&y);
        for c in 0..3 {
            for row in 0..3 {
                sol.tip_frame[4 * c + row] = r[(row, c)];
            }
        }
        sol.tip_frame[12] = y[0];
        sol.tip_frame[13] = y[1];
        sol.tip_frame[14] = y[2];
        sol.tip_frame[15] = 1.0;
        sol
    }
}

/// A solved case's scaled base wrench and the shooting Jacobian there: the start of a nearby
/// case in [`Simulator::solve_sweep`].
#[derive(Debug, Clone, Copy)]
struct WarmStart {
    x: Vector6<f64>,
    j: Matrix6<f64>,
}

/// The warm start of a run of [`Simulator::solve_sweep`]: the last solution's [`WarmStart`], its
/// load coordinates (normalised as in [`sweep_order`]) and a secant estimate of the unknowns'
/// sensitivity to them (rank-one updates from case to case, as Broyden's method does for the
/// Jacobian), from which the next case's start is extrapolated.
struct RunState {
    warm: WarmStart,
    q: Vec<f64>,
    sensitivity: Vec<Vector6<f64>>,
}

/// Cases per run of [`Simulator::solve_sweep`] for `n` cases: each run starts cold and goes on
/// warm, so runs are long (an eighth of the sweep, for parallelism) but at least 32 and at most
/// 512 cases. It depends on `n` alone, never on the number of threads.
fn sweep_run(n: usize) -> usize {
    n.div_ceil(8).clamp(32, 512)
}

/// Integrations a warm start may take (Broyden steps and retries) before the case is solved
/// the usual way.
const WARM_SHOTS: usize = 16;

/// A Broyden step is accepted when it shrinks the residual norm below this fraction of it.
const WARM_DECREASE: f64 = 0.9;

/// The order in which [`Simulator::solve_sweep`] visits `cases`: along a Morton (Z-order) curve
/// over their load coordinates (pressures, gravity, tip force and moment), each normalised to
/// its range over the cases, then, within each run of [`sweep_run`] cases, by nearest neighbour
/// from the run's first case (so consecutive cases are close); and the normalised coordinates.
fn sweep_order(cases: &[LoadCase]) -> (Vec<usize>, Vec<Vec<f64>>) {
    let (unit, varying) = unit_load_coordinates(cases);
    let bits = if varying.is_empty() {
        0
    } else {
        (63 / varying.len()).min(16)
    };
    let morton = |u: &[f64]| -> u64 {
        let q: Vec<u64> = varying
            .iter()
            .map(|&k| (u[k] * ((1u64 << bits) - 1) as f64).round() as u64)
            .collect();
        let mut code = 0u64;
        for b in (0..bits).rev() {
            for &v in &q {
                code = (code << 1) | ((v >> b) & 1);
            }
        }
        code
    };
    let mut order: Vec<usize> = (0..cases.len()).collect();
    order.sort_by_key(|&i| (morton(&unit[i]), i));
    let dist = |a: usize, b: usize| -> f64 {
        unit[a]
            .iter()
            .zip(&unit[b])
            .map(|(x, y)| (x - y) * (x - y))
            .sum()
    };
    for run in order.chunks_mut(sweep_run(cases.len())) {
        for k in 1..run.len() {
            let last = run[k - 1];
            let mut best = k;
            for m in k + 1..run.len() {
                if dist(last, run[m]) < dist(last, run[best]) {
                    best = m;
                }
            }
            run.swap(k, best);
        }
    }
    (order, unit)
}

/// The load coordinates of `cases` (pressures, gravity, tip force and moment), each normalised
/// to [0, 1] over its range in the cases, and the coordinates that vary.
fn unit_load_coordinates(cases: &[LoadCase]) -> (Vec<Vec<f64>>, Vec<usize>) {
    let coords: Vec<Vec<f64>> = cases
        .iter()
        .map(|c| {
            c.pressure
                .iter()
                .chain(&c.gravity)
                .chain(&c.tip_force)
                .chain(&c.tip_moment)
                .copied()
                .collect()
        })
        .collect();
    let dims = coords.iter().map(Vec::len).max().unwrap_or(0);
    let mut lo = vec![f64::INFINITY; dims];
    let mut hi = vec![f64::NEG_INFINITY; dims];
    for c in &coords {
        for (k, &v) in c.iter().enumerate() {
            if v.is_finite() {
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
            }
        }
    }
    // Normalised coordinates in [0, 1] (a constant coordinate is 0; non-finite ones too: such
    // a case is refused by its solve anyway).
    let unit: Vec<Vec<f64>> = coords
        .iter()
        .map(|c| {
            (0..dims)
                .map(|k| {
                    let v = c.get(k).copied().unwrap_or(0.0);
                    let w = hi[k] - lo[k];
                    if v.is_finite() && w > 0.0 {
                        ((v - lo[k]) / w).clamp(0.0, 1.0)
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    let varying: Vec<usize> = (0..dims).filter(|&k| hi[k] > lo[k]).collect();
    (unit, varying)
}

/// Rotation matrix of the (not necessarily unit) quaternion y[3..7] = (w, x, y, z).
#[inline(always)]
fn rotation(y: &State) -> Matrix3<f64> {
    let (w, x, yy, z) = (y[3], y[4], y[5], y[6]);
    let s = 2.0 / (w * w + x * x + yy * yy + z * z);
    let (xx, yy2, zz) = (s * x * x, s * yy * yy, s * z * z);
    let (xy, xz, yz) = (s * x * yy, s * x * z, s * yy * z);
    let (wx, wy, wz) = (s * w * x, s * w * yy, s * w * z);
    Matrix3::new(
        1.0 - yy2 - zz,
        xy - wz,
        xz + wy,
        xy + wz,
        1.0 - xx - zz,
        yz - wx,
        xz - wy,
        yz + wx,
        1.0 - xx - yy2,
    )
}

/// R, v, u at a state (the constitutive law with the fluid's share removed).
#[inline(always)]
fn strains(y: &State, c: &Coeffs, l: &Loads) -> (Matrix3<f64>, Vector3<f64>, Vector3<f64>) {
    let (r, v, u, _) = strains_and_compliance(y, c, l);
    (r, v, u)
}

/// [`strains`] and the section law's compliance ∂(ε, u₁, u₂)/∂(N, M₁, M₂) there.
#[inline(always)]
fn strains_and_compliance(
    y: &State,
    c: &Coeffs,
    l: &Loads,
) -> (Matrix3<f64>, Vector3<f64>, Vector3<f64>, Matrix3<f64>) {
    let r = rotation(y);
    let n = Vector3::new(y[7], y[8], y[9]);
    let m = Vector3::new(y[10], y[11], y[12]);
    let nl = r.tr_mul(&n) - l.fluid_n[c.section];
    let ml = r.tr_mul(&m) - l.fluid_m[c.section];
    let near = l
        .hint
        .get()
        .and_then(|(law, n)| (law == c.law).then_some(n));
    let w = Vector3::new(nl.z, ml.x, ml.y);
    let (e, compliance) = l.laws[c.law].strains(&w, &c.cb, c.radius, near.as_ref());
    if e.x.is_finite() {
        l.hint.set(Some((
            c.law,
            Near {
                strain: e,
                force: w,
                compliance,
            },
        )));
    }
    let v = Vector3::new(nl.x * c.inv_shear, nl.y * c.inv_shear, 1.0 + e.x);
    let u = Vector3::new(e.y, e.z, ml.z * c.inv_torsion);
    (r, v, u, compliance)
}

/// Right-hand side of the rod ODEs.
#[inline(always)]
fn deriv(y: &State, c: &Coeffs, l: &Loads) -> State {
    let (r, v, u) = strains(y, c, l);
    deriv_at(y, c, l, &r, &v, &u)
}

/// [`deriv`] with the strains already known.
#[inline(always)]
fn deriv_at(
    y: &State,
    c: &Coeffs,
    l: &Loads,
    r: &Matrix3<f64>,
    v: &Vector3<f64>,
    u: &Vector3<f64>,
) -> State {
    let pd = r * v;
    let (w, qx, qy, qz) = (y[3], y[4], y[5], y[6]);
    // q' = ½ q ⊗ (0, u)
    let qd = [
        -0.5 * (qx * u.x + qy * u.y + qz * u.z),
        0.5 * (w * u.x + qy * u.z - qz * u.y),
        0.5 * (w * u.y + qz * u.x - qx * u.z),
        0.5 * (w * u.z + qx * u.y - qy * u.x),
    ];
    let n = Vector3::new(y[7], y[8], y[9]);
    let f = l.g * c.rho_a;
    let md = -pd.cross(&n) - (r * c.centroid).cross(&f);
    State::from_column_slice(&[
        pd.x, pd.y, pd.z, qd[0], qd[1], qd[2], qd[3], -f.x, -f.y, -f.z, md.x, md.y, md.z,
    ])
}

/// The rod's derivative at `y` with the derivatives of the rotation perturbations `theta` and
/// the moment perturbations `dm` (one column per unknown; `dn` the force perturbations), see
/// `Simulator::variational_jacobian`.
#[inline(always)]
fn tangent(
    y: &State,
    theta: &Matrix3x6<f64>,
    dm: &Matrix3x6<f64>,
    dn: &Matrix3x6<f64>,
    c: &Coeffs,
    l: &Loads,
) -> (State, Matrix3x6<f64>, Matrix3x6<f64>) {
    let (r, v, u, compliance) = strains_and_compliance(y, c, l);
    let dy = deriv_at(y, c, l, &r, &v, &u);
    let n = Vector3::new(y[7], y[8], y[9]);
    let m = Vector3::new(y[10], y[11], y[12]);
    let a = r.tr_mul(&n);
    let b = r.tr_mul(&m);
    let da = r.tr_mul(dn) + a.cross_matrix() * theta;
    let db = r.tr_mul(dm) + b.cross_matrix() * theta;
    let mut dw = Matrix3x6::zeros();
    dw.row_mut(0).copy_from(&da.row(2));
    dw.row_mut(1).copy_from(&db.row(0));
    dw.row_mut(2).copy_from(&db.row(1));
    let de = compliance * dw;
    let mut dv = Matrix3x6::zeros();
    dv.row_mut(0).copy_from(&(da.row(0) * c.inv_shear));
    dv.row_mut(1).copy_from(&(da.row(1) * c.inv_shear));
    dv.row_mut(2).copy_from(&de.row(0));
    let mut du = Matrix3x6::zeros();
    du.row_mut(0).copy_from(&de.row(1));
    du.row_mut(1).copy_from(&de.row(2));
    du.row_mut(2).copy_from(&(db.row(2) * c.inv_torsion));
    let dtheta = du - u.cross_matrix() * theta;
    let dpd = r * (dv - v.cross_matrix() * theta);
    let pd = r * v;
    let f = l.g * c.rho_a;
    // −δp' × n − p' × δn − (R(δθ × c)) × f, with δθ × c = −[c]× δθ.
    let dmd = n.cross_matrix() * dpd
        - pd.cross_matrix() * dn
        - f.cross_matrix() * (r * (c.centroid.cross_matrix() * theta));
    (dy, dtheta, dmd)
}

/// One classical RK4 step of length h with coefficients at the start, middle and end.
#[inline(always)]
fn rk4(y: &State, h: f64, c: &[Coeffs; 3], l: &Loads) -> State {
    let k1 = deriv(y, &c[0], l);
    let k2 = deriv(&(y + k1 * (0.5 * h)), &c[1], l);
    let k3 = deriv(&(y + k2 * (0.5 * h)), &c[1], l);
    let k4 = deriv(&(y + k3 * h), &c[2], l);
    let mut out = y + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
    let qn = (out[3] * out[3] + out[4] * out[4] + out[5] * out[5] + out[6] * out[6]).sqrt();
    for i in 3..7 {
        out[i] /= qn;
    }
    out
}

/// The shooting problem for Levenberg–Marquardt: unknown scaled base wrench, residual the scaled
/// tip wrench mismatch. Keeps the best point seen.
struct Shooting<'a> {
    sim: &'a Simulator,
    loads: &'a Loads<'a>,
    /// Jacobians allowed.
    budget: usize,
    /// The residual norm at the start.
    first_norm: f64,
    x: Vector6<f64>,
    r: Vector6<f64>,
    best_x: Vector6<f64>,
    best_norm: f64,
    jacobians: std::cell::Cell<usize>,
}

impl<'a> Shooting<'a> {
    fn new(
        sim: &'a Simulator,
        loads: &'a Loads<'a>,
        x: Vector6<f64>,
        budget: usize,
    ) -> Shooting<'a> {
        let mut s = Shooting {
            sim,
            loads,
            budget,
            first_norm: f64::INFINITY,
            x,
            r: Vector6::zeros(),
            best_x: x,
            best_norm: f64::INFINITY,
            jacobians: std::cell::Cell::new(0),
        };
        s.set_params(&x);
        s.first_norm = s.best_norm;
        s
    }
}

/// Iterations the direct attempt of a solve may take before the load continuation takes over
/// (when it has not converged by then it is stuck: a soft rod hanging far from the straight
/// start).
const DIRECT_ATTEMPT_ITERATIONS: usize = 12;

/// An attempt that has not reduced its residual by [`STALL_RATIO`] after this many iterations
/// is given up as stalled.
const STALL_CHECK_ITERATIONS: usize = 4;

/// See [`STALL_CHECK_ITERATIONS`].
const STALL_RATIO: f64 = 1e-3;

/// A solve gives up when its iterations, all attempts together, reach this many times
/// [`SolveOptions::max_iterations`] (21 = 1 + 4 + 16: the budget of a walk up the load in 1, 4
/// and 16 steps).
const CONTINUATION_BUDGETS: usize = 21;

/// The dimensionless residual of a start beyond which an attempt is not made: from so far the
/// shooting stalls (on the slender soft design under gravity, starts at 1.1, 2.2 and 5.0
/// converged and 7.7 and 12.6 stalled), and a smaller load step is cheaper than the 4
/// iterations it takes to see the stall.
const HOPELESS_RESIDUAL: f64 = 6.0;

/// Load steps larger than this are screened by [`HOPELESS_RESIDUAL`]; smaller ones are always
/// tried.
const SCREENED_STEPS_ABOVE: f64 = 1.0 / 64.0;

/// The smallest load step of the continuation, as a fraction of the load: below it the case
/// is not solved.
const MIN_LOAD_STEP: f64 = 1.0 / 1024.0;

/// Stand-in residual for a shot that left the finite numbers: large, so the trust region shrinks.
const BLOWN_UP: f64 = 1e6;

impl LeastSquaresProblem<f64, U6, U6> for Shooting<'_> {
    type ResidualStorage = Owned<f64, U6>;
    type JacobianStorage = Owned<f64, U6, U6>;
    type ParameterStorage = Owned<f64, U6>;

    fn set_params(&mut self, x: &Vector6<f64>) {
        self.x = *x;
        let r = self.sim.residual(x, self.loads);
        self.r = if r.iter().all(|v| v.is_finite()) {
            r
        } else {
            Vector6::repeat(BLOWN_UP)
        };
        let norm = self.r.norm();
        if norm < self.best_norm {
            self.best_norm = norm;
            self.best_x = *x;
        }
    }

    fn params(&self) -> Vector6<f64> {
        self.x
    }

    fn residuals(&self) -> Option<Vector6<f64>> {
        Some(self.r)
    }

    fn jacobian(&self) -> Option<Matrix6<f64>> {
        // Stop once the tolerance is met, the iteration budget is spent, or the attempt stalls
        // (converging attempts gain orders of magnitude in their first iterations; a stalled
        // one is better retried from a nearer start by the continuation).
        let stalled = self.jacobians.get() >= STALL_CHECK_ITERATIONS
            && self.best_norm > STALL_RATIO * self.first_norm;
        if self.best_norm <= self.sim.opts.tolerance
            || self.jacobians.get() >= self.budget
            || stalled
        {
            return None;
        }
        self.jacobians.set(self.jacobians.get() + 1);
        if self.sim.opts.jacobian == ShootingJacobian::Variational {
            let j = self.sim.variational_jacobian(&self.x, self.loads);
            return j.iter().all(|v| v.is_finite()).then_some(j);
        }
        let mut j = Matrix6::zeros();
        for k in 0..6 {
            let h = 1e-7 * self.x[k].abs().max(1.0);
            let mut xp = self.x;
            xp[k] += h;
            let rp = self.sim.residual(&xp, self.loads);
            j.set_column(k, &((rp - self.r) / h));
        }
        if j.iter().all(|v| v.is_finite()) {
            Some(j)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::thick_walls_design as default_design;

    /// The variational Jacobian against central differences of the same residual, away from
    /// the solution (a wrench that does not balance the loads) and at it.
    #[test]
    fn variational_jacobian_matches_central_differences() {
        let sim = Simulator::new(&default_design(), &SolveOptions::default()).unwrap();
        let cases = [
            LoadCase::pressures(vec![23_200.0, 23_200.0, 0.0]).with_gravity([0.0, -9.81, 0.0]),
            LoadCase::pressures(vec![0.0, 15_000.0, 40_000.0])
                .with_gravity([3.0, 0.0, -9.0])
                .with_tip_force([0.05, -0.02, 0.1])
                .with_tip_moment([0.002, 0.001, -0.003]),
        ];
        for case in &cases {
            let hint = Hint::new(None);
            let loads = sim.loads(case, &hint);
            let x0 = sim.initial_guess(&loads);
            let solved = sim
                .shoot_solve(&loads, x0, sim.opts.max_iterations, false)
                .0;
            for x in [x0 + Vector6::new(0.1, -0.2, 0.05, 0.3, -0.1, 0.2), solved] {
                let j = sim.variational_jacobian(&x, &loads);
                let mut fd = Matrix6::zeros();
                for k in 0..6 {
                    let h = 1e-5 * x[k].abs().max(1.0);
                    let (mut xp, mut xm) = (x, x);
                    xp[k] += h;
                    xm[k] -= h;
                    let d = (sim.residual(&xp, &loads) - sim.residual(&xm, &loads)) / (2.0 * h);
                    fd.set_column(k, &d);
                }
                let err = (j - fd).amax() / fd.amax();
                let rows = (j - fd).fixed_rows::<3>(3).amax() / fd.fixed_rows::<3>(3).amax();
                eprintln!(
                    "relative difference {err:.2e}, moment rows {rows:.2e}, max moment entry {:.3}",
                    fd.fixed_rows::<3>(3).amax()
                );
                assert!(rows < 1e-6);
                assert!(err < 1e-6, "relative difference {err:e}\n{j}\n{fd}");
            }
        }
    }

    #[test]
    fn both_jacobians_reach_the_same_solution() {
        let design = default_design();
        let var = Simulator::new(&design, &SolveOptions::default()).unwrap();
        let fd = Simulator::new(
            &design,
            &SolveOptions {
                jacobian: ShootingJacobian::ForwardDifference,
                ..SolveOptions::default()
            },
        )
        .unwrap();
        for p in [
            [23_200.0, 23_200.0, 0.0],
            [0.0, 50_000.0, 10_000.0],
            [25_000.0; 3],
        ] {
            let case = LoadCase::pressures(p.to_vec()).with_gravity([0.0, -9.81, 0.0]);
            let (a, b) = (var.solve(&case).unwrap(), fd.solve(&case).unwrap());
            assert!(a.residual <= 1e-10 && b.residual <= 1e-10);
            let (ta, tb) = (a.tip_position(), b.tip_position());
            let d = (0..3).map(|i| (ta[i] - tb[i]).abs()).fold(0.0, f64::max);
            assert!(d < 1e-9 * design.length, "tips differ by {d} m");
        }
    }
}
