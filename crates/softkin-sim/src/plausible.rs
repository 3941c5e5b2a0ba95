//! Plausibility of what a front end solves: a value in the wrong unit (a force in mN given as N,
//! a pressure in bar given as Pa) is refused where it enters, with the likely mistake named.
//! The command line and the Python package both call these checks.
//!
//! Where each kind of value is checked:
//! - a design's materials, range, lengths and calibration: [`crate::Design::validate`] (the
//!   ranges [`crate::design::PLAUSIBLE_MODULUS`], [`crate::design::PLAUSIBLE_DENSITY`],
//!   [`crate::design::PLAUSIBLE_FACTOR`]);
//! - a dataset's coordinates and pressures: the `softkin` dataset readers (coordinates within
//!   `softkin::MAX_COORDINATE`, pressures by `softkin::implausible_pressure`);
//! - the loads of a solve: chamber pressures, [`pressure`] (vacuum, and the design's own bound
//!   [`crate::Design::pressure_bound`]); gravity, [`gravity`]; gravity, tip force and tip
//!   moment together, [`load`]. Here.

/// The largest tip force `[N]` solved without `allow_beyond_range`: far beyond what a soft
/// actuator carries (the built-in design weighs about 0.15 N and bends under 0.05 N).
pub const TIP_FORCE_BOUND: f64 = 100.0;
/// The largest tip moment `[N·m]` solved without `allow_beyond_range`.
pub const TIP_MOMENT_BOUND: f64 = 10.0;

/// The Euclidean norm of `v`, scaled so that 1e300 is said as such and not as infinity.
pub fn norm(v: [f64; 3]) -> f64 {
    let big = v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    if big > 0.0 {
        big * v.iter().map(|x| (x / big).powi(2)).sum::<f64>().sqrt()
    } else {
        0.0
    }
}

/// A chamber pressure a design cannot take, as [`pressure`] finds it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImplausiblePressure {
    /// The chamber (0-based, in the order the pressures were given).
    pub chamber: usize,
    /// Its pressure `[Pa]` (gauge).
    pub value: f64,
    /// What is wrong with it.
    pub issue: PressureIssue,
}

/// What is wrong with an [`ImplausiblePressure`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PressureIssue {
    /// Below vacuum: a gauge pressure below −1 atm (−[`crate::ATMOSPHERE`]), which no chamber
    /// can hold whatever is allowed.
    BelowVacuum,
    /// Beyond what the design can take, its [`crate::Design::pressure_bound`] `[Pa]`.
    BeyondBound(f64),
}

/// The first chamber pressure of `pressure` (`[Pa]`, gauge, chambers of `design` in order)
/// that the design cannot take: below vacuum, or — unless `allow_beyond_range` — beyond its
/// [`crate::Design::pressure_bound`]. Each chamber is checked for both before the next.
/// `None` when every pressure is plausible. The front end names the value its own way
/// (`--pressure`, a cases file's row, `pressure[i]`) and says how to solve it anyway.
///
/// ```
/// use softkin_sim::plausible::{pressure, PressureIssue};
/// let design = softkin_sim::default_design();
/// assert!(pressure(&[2e4, 0.0, 0.0], &design, false).is_none());
/// let why = pressure(&[0.0, -2e5, 0.0], &design, true).unwrap();
/// assert_eq!((why.chamber, why.issue), (1, PressureIssue::BelowVacuum));
/// let why = pressure(&[1e12, 0.0, 0.0], &design, false).unwrap();
/// assert_eq!(why.issue, PressureIssue::BeyondBound(design.pressure_bound()));
/// assert!(pressure(&[1e12, 0.0, 0.0], &design, true).is_none());
/// ```
pub fn pressure(
    pressure: &[f64],
    design: &crate::Design,
    allow_beyond_range: bool,
) -> Option<ImplausiblePressure> {
    let bound = design.pressure_bound();
    pressure.iter().enumerate().find_map(|(chamber, &value)| {
        let issue = if value < -crate::ATMOSPHERE {
            PressureIssue::BelowVacuum
        } else if value > bound && !allow_beyond_range {
            PressureIssue::BeyondBound(bound)
        } else {
            return None;
        };
        Some(ImplausiblePressure {
            chamber,
            value,
            issue,
        })
    })
}

/// The magnitude of `gravity` `[m/s²]` (by [`norm`]) when it is beyond
/// [`crate::GRAVITY_BOUND`] (100 g: a unit slip, such as mm/s²); `None` when it is plausible.
///
/// ```
/// assert!(softkin_sim::plausible::gravity([0.0, -9.81, 0.0]).is_none());
/// assert_eq!(softkin_sim::plausible::gravity([0.0, -9810.0, 0.0]), Some(9810.0));
/// assert_eq!(softkin_sim::plausible::gravity([1e300, 0.0, 0.0]), Some(1e300));
/// ```
pub fn gravity(gravity: [f64; 3]) -> Option<f64> {
    let g = norm(gravity);
    (g > crate::GRAVITY_BOUND).then_some(g)
}

/// Why the loads of a solve are implausible, naming the offending one by `names` (gravity,
/// tip force, tip moment: the front end's own names, `--tip-force` or `tip_force`): gravity
/// beyond [`crate::GRAVITY_BOUND`], a tip force beyond [`TIP_FORCE_BOUND`], a tip moment beyond
/// [`TIP_MOMENT_BOUND`]. `None` when they are plausible. The front end adds how to solve such a
/// load anyway.
///
/// ```
/// use softkin_sim::plausible::load;
/// let names = ("gravity", "tip_force", "tip_moment");
/// assert!(load([0.0, -9.81, 0.0], [0.01, 0.0, 0.0], [0.0; 3], names).is_none());
/// let why = load([0.0; 3], [1e6, 0.0, 0.0], [0.0; 3], names).unwrap();
/// assert!(why.starts_with("tip_force [1000000.0, 0.0, 0.0] is 1.000e6 N"), "{why}");
/// ```
pub fn load(
    gravity: [f64; 3],
    tip_force: [f64; 3],
    tip_moment: [f64; 3],
    (g_name, f_name, m_name): (&str, &str, &str),
) -> Option<String> {
    if let Some(g) = self::gravity(gravity) {
        return Some(format!(
            "{g_name} {gravity:?} is {g:.3e} m/s², beyond 100 g ({:.0} m/s²): gravity is in m/s² \
             (Earth: 0,-9.81,0)",
            crate::GRAVITY_BOUND
        ));
    }
    for (name, v, unit, bound) in [
        (f_name, tip_force, "N", TIP_FORCE_BOUND),
        (m_name, tip_moment, "N·m", TIP_MOMENT_BOUND),
    ] {
        let n = norm(v);
        if n > bound {
            return Some(format!(
                "{name} {v:?} is {n:.3e} {unit}, beyond the {bound} {unit} a soft actuator \
                 plausibly carries (is it in mN or N·mm? the load is in {unit})"
            ));
        }
    }
    None
}
