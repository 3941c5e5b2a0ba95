//! Actuator design files: geometry and materials of a chambered soft actuator (TOML, SI units).
//!
//! # File format
//!
//! ```toml
//! name = "3-chamber bending actuator"   # optional, free text
//! length = 0.100          # m, base to tip, cap included                          (required, > 0)
//! outer_radius = 0.0175   # m; or [base, tip] for a conical actuator (linear in s)  (required, > 0)
//! base_length = 0.005     # m of solid body material before the chambers start     (required, >= 0)
//! cap_length = 0.010      # m of cap material at the tip                           (required, >= 0)
//!
//! [body]                  # the chambered part and the solid base                  (required)
//! yeoh = [19000.0, 900.0, 0.0]   # Pa: C10, C20, C30 (1 to 3 numbers, missing ones are 0)
//! # or: neo_hookean = 19000.0    # Pa: C10
//! # or: youngs_modulus = 1.1e5   # Pa: E (linear elastic)
//! poisson_ratio = 0.49    # in (-1, 0.5)                                           (required)
//! density = 1070.0        # kg/m^3, >= 0                                           (required)
//!
//! [cap]                   # same keys as [body]; required when cap_length > 0
//! neo_hookean = 100000.0
//! poisson_ratio = 0.49
//! density = 1080.0
//!
//! [[chambers]]            # one table per chamber; none = a plain rod
//! angle_deg = 0.0         # degrees, position of the sector's centre about +z (chamber 0 on +x)
//! inner_radius = 0.005    # m, >= 0
//! outer_radius = 0.0100   # m, > inner_radius, < the actuator's outer radius
//! span_deg = 66.0         # degrees, in (0, 360)
//! # or a cylindrical bore:
//! # shape = "circular"    # "sector" (the default) or "circular"
//! # angle_deg = 0.0       # degrees, direction of the bore's centre about +z
//! # center_radius = 0.009 # m, distance of the bore's centre from the axis, > radius
//! # radius = 0.006        # m, > 0; center_radius + radius < the actuator's outer radius
//!
//! [reinforcement]         # optional: a hoop-stiff outer skin of the chambered part
//! thickness = 0.001       # m, > 0, outside the chambers                            (required)
//! hoop_modulus = 2.0e7    # Pa, around the circumference, >= the body's E          (required)
//!
//! [range]                 # optional: the measured working range (softkin fea)
//! max_pressure = 50000.0  # Pa, > 0: every case with each chamber in [0, max] converges
//! limit_pressure = 6.0e4  # Pa, optional, >= max_pressure: one chamber's limit point
//!
//! [calibration]           # optional: rod-model terms fitted to FEA (softkin calibrate)
//! bending_stiffness = 0.9 # factor on the chambered part's E·I, > 0 (default 1)
//! axial_stiffness = 0.8   # factor on its E·A, > 0 (default 1)
//! chamber_force = 1.1     # factor on the chamber force p·A, > 0 (default 1)
//! chamber_force_growth = 2.0  # >= 0 (default 0): force x (1 + growth·|p|/E_body)
//! chamber_force_coupling = 1.0 # >= 0 (default 0): force x (... − coupling·Σ|p_other|/E_body)
//!
//! [calibration.provenance]    # optional, written by softkin calibrate: what it was fitted to
//! dataset = "fea.json"    # the dataset file, its hash, sample and solve counts, the fit's
//! dataset_hash = "fnv1a64:0123456789abcdef"   # errors on the held-out solves, the report
//! samples = 96            # (keys: dataset, dataset_hash, samples, solves, held_out_solves,
//! solves = 24             #  tip_error_mean, tip_error_max, tangent_error_mean_deg, report)
//!
//! [mesh]                  # optional, for the FEA engine
//! size = 0.004            # m, > 0 (default 0.004); in the cross-section when extruded
//! order = 2               # 1 or 2 (default 2)
//! kind = "extruded"       # "tetrahedra" (default) or "extruded" (hexahedra in layers)
//! axial_size = 0.004      # m, > 0, layer thickness of an extruded mesh (default 2 x size)
//! max_increment = 0.025   # largest (first) load increment, fraction of a step, in (0, 1]
//! min_increment = 1e-4    # smallest before giving up, in (0, max_increment] (FEA defaults
//!                         # 0.1 and 1e-3; `softkin fea --max-increment/--min-increment` win)
//! ```
//!
//! Integers are accepted where numbers are expected (`length = 1` is 1 m). Unknown keys are
//! rejected (a misspelt key is an error, not a silently ignored one). Every error names the key.
//!
//! # Model of the geometry
//!
//! The actuator is a straight prism along +z of length `length`, circular cross-section of radius
//! r(s) varying linearly from the base radius to the tip radius. Along the arc length s it has up to
//! three *sections*: the solid base `[0, base_length]` (body material), the chambered part
//! `[base_length, length - cap_length]` (body material with the chambers cut out), and the solid cap
//! `[length - cap_length, length]` (cap material). Each chamber is a closed prismatic cavity through
//! the whole chambered part whose cross-section is an annular sector ("kidney") between
//! `inner_radius` and `outer_radius`, centred at `angle_deg`, `span_deg` wide, or with `shape =
//! "circular"` a cylindrical bore of `radius` whose axis lies `center_radius` from the actuator's
//! (two bores must not overlap; a bore and a sector must not share angles where their radii
//! overlap, judged by the sector around the bore). Chamber radii are
//! absolute and constant along the length (for a conical actuator they must fit inside the smallest
//! outer radius of the chambered part).

use std::f64::consts::PI;
use std::fmt::Write as _;

use thiserror::Error;
use toml::{Table, Value};

/// The default design file, `designs/bending-actuator.toml`, as text.
pub const DEFAULT_DESIGN_TOML: &str = include_str!("../../../designs/bending-actuator.toml");

/// The FEA reference dataset of the built-in design, `data/fea/bending-actuator.json`: a
/// CalculiX campaign over its working range (`softkin fea collect` output, with the solves held
/// out of the calibration in `source.holdout`; the command, mesh and solver versions are in
/// `data/fea/README.md` and the dataset's `source`), embedded so that an installed `softkin` has
/// it without CalculiX. The built-in design's `[calibration]` was fitted to it.
pub const DEFAULT_FEA_DATASET_JSON: &str = include_str!("../../../data/fea/bending-actuator.json");

/// The default actuator: `designs/bending-actuator.toml`, a small soft one (three cylindrical
/// bores of 0.9 mm radius at 1.775 mm from the axis in an Ecoflex 00-50 body of outer radius
/// 3.125 mm with a hoop-stiff skin over the chambered part, length 97 mm, 6 mm solid base, 10 mm
/// Dragon Skin cap).
///
/// ```
/// let d = softkin_sim::default_design();
/// assert_eq!(d.chambers.len(), 3);
/// assert!((d.length - 0.097).abs() < 1e-12);
/// ```
pub fn default_design() -> Design {
    // The file is part of the crate and checked by the test suite; failing here is a build defect.
    Design::from_toml_str(DEFAULT_DESIGN_TOML)
        .expect("designs/bending-actuator.toml is a valid design (checked by the tests)")
}

/// The thick-walled actuator, `designs/thick-walls.toml`, as text: the default until 2026-12-22
/// and the segment of the built-in robot ([`crate::default_robot`]).
pub const THICK_WALLS_TOML: &str = include_str!("../../../designs/thick-walls.toml");

/// The thick-walled actuator (`designs/thick-walls.toml`: three Ecoflex 00-50 annular-sector
/// chambers between 5 and 9.5 mm radius, 66° wide, outer radius 17.5 mm, length 100 mm, 10 mm
/// solid base, 10 mm Dragon Skin cap): nearly rigid under pressure (3.5° at 230 mbar), strong
/// enough to carry further segments.
///
/// ```
/// let d = softkin_sim::thick_walls_design();
/// assert!((d.length - 0.100).abs() < 1e-12);
/// ```
pub fn thick_walls_design() -> Design {
    Design::from_toml_str(THICK_WALLS_TOML)
        .expect("designs/thick-walls.toml is a valid design (checked by the tests)")
}

/// Why a design file was rejected. Every variant names the offending key (e.g.
/// `chambers[1].outer_radius`), see [`DesignError::key`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DesignError {
    /// The text is not valid TOML.
    #[error("TOML syntax: {0}")]
    Syntax(String),
    /// A required key is absent.
    #[error("{key}: missing key ({what})")]
    Missing {
        /// The key, with its table path.
        key: String,
        /// What the key should hold.
        what: &'static str,
    },
    /// A key holds a value of the wrong TOML type.
    #[error("{key}: expected {expected}, found {found}")]
    WrongType {
        /// The key, with its table path.
        key: String,
        /// The type that would be valid.
        expected: &'static str,
        /// The TOML type that was found.
        found: &'static str,
    },
    /// A number is NaN or infinite.
    #[error("{key}: {value} is not a finite number")]
    NotFinite {
        /// The key, with its table path.
        key: String,
        /// The value found.
        value: f64,
    },
    /// A key that this format does not know (often a misspelling).
    #[error("{key}: unknown key; valid keys here are {known}")]
    UnknownKey {
        /// The key, with its table path.
        key: String,
        /// The keys valid in that table, comma-separated.
        known: String,
    },
    /// A material table names a material model this crate does not know.
    #[error(
        "{key}: unknown material model `{model}`; give exactly one of \
         yeoh = [C10, C20, C30], neo_hookean = C10 or youngs_modulus = E (Pa)"
    )]
    UnknownMaterialModel {
        /// The material table (`body` or `cap`).
        key: String,
        /// The unrecognised model key.
        model: String,
    },
    /// A value is out of its valid range or inconsistent with another one.
    #[error("{key}: {message}")]
    Invalid {
        /// The key, with its table path.
        key: String,
        /// What is wrong and what would be valid.
        message: String,
    },
}

impl DesignError {
    /// The key the error is about (`None` for a TOML syntax error, whose message carries the line).
    pub fn key(&self) -> Option<&str> {
        match self {
            DesignError::Syntax(_) => None,
            DesignError::Missing { key, .. }
            | DesignError::WrongType { key, .. }
            | DesignError::NotFinite { key, .. }
            | DesignError::UnknownKey { key, .. }
            | DesignError::UnknownMaterialModel { key, .. }
            | DesignError::Invalid { key, .. } => Some(key),
        }
    }
}

fn invalid(key: impl Into<String>, message: impl Into<String>) -> DesignError {
    DesignError::Invalid {
        key: key.into(),
        message: message.into(),
    }
}

/// A hyperelastic (or linear-elastic) material law, coefficients in Pa.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MaterialModel {
    /// Yeoh: W = C10 (I1 − 3) + C20 (I1 − 3)² + C30 (I1 − 3)³ (+ volumetric term), coefficients in Pa.
    Yeoh {
        /// C10 `[Pa]`, > 0.
        c10: f64,
        /// C20 `[Pa]`.
        c20: f64,
        /// C30 `[Pa]`.
        c30: f64,
    },
    /// Neo-Hookean: W = C10 (I1 − 3) (+ volumetric term), C10 in Pa.
    NeoHookean {
        /// C10 `[Pa]`, > 0.
        c10: f64,
    },
    /// Linear elastic with Young's modulus E `[Pa]`, > 0.
    LinearElastic {
        /// Young's modulus E `[Pa]`.
        youngs_modulus: f64,
    },
}

/// A material: its law, Poisson's ratio and density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// The material law.
    pub model: MaterialModel,
    /// Poisson's ratio ν (small-strain), in (−1, 0.5).
    pub poisson_ratio: f64,
    /// Density ρ `[kg/m³]`, ≥ 0.
    pub density: f64,
}

impl Material {
    /// Small-strain (initial) shear modulus μ `[Pa]`: μ = 2·C10 for Yeoh and neo-Hookean (the
    /// higher Yeoh terms vanish at I1 = 3), μ = E / (2(1 + ν)) for a linear-elastic material.
    pub fn shear_modulus(&self) -> f64 {
        match self.model {
            MaterialModel::Yeoh { c10, .. } | MaterialModel::NeoHookean { c10 } => 2.0 * c10,
            MaterialModel::LinearElastic { youngs_modulus } => {
                youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
            }
        }
    }

    /// Small-strain Young's modulus E `[Pa]`: E = 2μ(1 + ν) = 4·C10·(1 + ν) for Yeoh and
    /// neo-Hookean (≈ 6·C10 as ν → 0.5; with ν = 0.49 it is 5.96·C10), the given E otherwise.
    pub fn youngs_modulus(&self) -> f64 {
        match self.model {
            MaterialModel::Yeoh { c10, .. } | MaterialModel::NeoHookean { c10 } => {
                4.0 * c10 * (1.0 + self.poisson_ratio)
            }
            MaterialModel::LinearElastic { youngs_modulus } => youngs_modulus,
        }
    }
}

/// The cross-section of a chamber (the design key `shape`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ChamberShape {
    /// An annular sector between `inner_radius` and `outer_radius`, `span` wide (the default).
    #[default]
    Sector,
    /// A circular bore (`shape = "circular"`, keys `center_radius` and `radius`). Its wall is
    /// concave everywhere seen from the material, so pressure stretches it around the
    /// circumference; the sector's inner wall is convex, pressure compresses it there, and in
    /// CalculiX that wall loses stability near p ≈ 0.8·C10 (designs/soft-reinforced.toml).
    Circular {
        /// Distance of the bore's centre from the axis `[m]`, > `radius`.
        center_radius: f64,
        /// Radius of the bore `[m]`, > 0.
        radius: f64,
    },
}

/// One chamber: a prismatic cavity through the chambered part, with an annular-sector or a
/// circular cross-section ([`ChamberShape`]).
///
/// For a circular bore of radius ρ whose centre lies at distance c from the axis, the radii
/// and the span are those of the annular sector around it: `inner_radius` = c − ρ,
/// `outer_radius` = c + ρ, `span` = 2·asin(ρ/c) (see [`Chamber::circular`]); every chamber
/// lies inside its sector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chamber {
    /// Angle of the sector's centre line about +z, from +x `[rad]` (chamber 0 at 0, on +x).
    pub angle: f64,
    /// Inner radius of the sector `[m]`, ≥ 0.
    pub inner_radius: f64,
    /// Outer radius of the sector `[m]`, > `inner_radius`.
    pub outer_radius: f64,
    /// Angular width of the sector `[rad]`, in (0, 2π).
    pub span: f64,
    /// The cross-section: the sector itself or a circular bore inside it.
    pub shape: ChamberShape,
}

impl Chamber {
    /// An annular-sector chamber.
    pub fn sector(angle: f64, inner_radius: f64, outer_radius: f64, span: f64) -> Chamber {
        Chamber {
            angle,
            inner_radius,
            outer_radius,
            span,
            shape: ChamberShape::Sector,
        }
    }

    /// A circular bore of `radius` ρ `[m]` whose centre lies at `center_radius` c `[m]` from
    /// the axis at `angle` `[rad]`; c > ρ > 0 keeps it off the axis (else the span is that of
    /// a half plane, π, for c = ρ and undefined beyond).
    pub fn circular(angle: f64, center_radius: f64, radius: f64) -> Chamber {
        let span = if center_radius > radius {
            2.0 * (radius / center_radius).asin()
        } else {
            std::f64::consts::PI
        };
        Chamber {
            angle,
            inner_radius: center_radius - radius,
            outer_radius: center_radius + radius,
            span,
            shape: ChamberShape::Circular {
                center_radius,
                radius,
            },
        }
    }

    /// Whether the chamber is a circular bore.
    pub fn is_circular(&self) -> bool {
        matches!(self.shape, ChamberShape::Circular { .. })
    }

    /// Distance of a circular bore's centre from the axis `[m]`; a sector's middle radius.
    pub fn center_radius(&self) -> f64 {
        match self.shape {
            ChamberShape::Circular { center_radius, .. } => center_radius,
            ChamberShape::Sector => 0.5 * (self.inner_radius + self.outer_radius),
        }
    }

    /// Radius of a circular bore `[m]`; half a sector's radial width.
    pub fn bore_radius(&self) -> f64 {
        match self.shape {
            ChamberShape::Circular { radius, .. } => radius,
            ChamberShape::Sector => 0.5 * (self.outer_radius - self.inner_radius),
        }
    }

    /// Whether the point at radius `r` `[m]` and angle `angle` `[rad]` about +z lies inside the
    /// chamber (boundary included).
    pub fn contains(&self, r: f64, angle: f64) -> bool {
        self.contains_within(r, angle, 0.0)
    }

    /// [`Chamber::contains`] with the boundary widened by `tol` `[m]` (≥ 0) in every direction.
    pub fn contains_within(&self, r: f64, angle: f64, tol: f64) -> bool {
        match self.shape {
            ChamberShape::Sector => {
                r >= self.inner_radius - tol
                    && r <= self.outer_radius + tol
                    && (r <= tol
                        || angle_distance(angle, self.angle) * r <= 0.5 * self.span * r + tol)
            }
            ChamberShape::Circular { .. } => {
                let (c, a) = (self.center_radius(), angle - self.angle);
                // Law of cosines: distance from the bore's centre.
                let d2 = r * r + c * c - 2.0 * r * c * a.cos();
                d2.max(0.0).sqrt() <= self.bore_radius() + tol
            }
        }
    }

    /// Cross-section area `[m²]`: A = (α/2)(r_o² − r_i²) of the annular sector (α = span),
    /// πρ² of a circular bore.
    pub fn area(&self) -> f64 {
        match self.shape {
            ChamberShape::Sector => {
                0.5 * self.span * (self.outer_radius.powi(2) - self.inner_radius.powi(2))
            }
            ChamberShape::Circular { .. } => std::f64::consts::PI * self.bore_radius().powi(2),
        }
    }

    /// Radial distance of the chamber's centroid from the axis `[m]`: for the sector
    /// r_c = (2/3)·(r_o³ − r_i³)/(r_o² − r_i²)·sin(α/2)/(α/2), for a bore its centre.
    pub fn centroid_radius(&self) -> f64 {
        if self.is_circular() {
            return self.center_radius();
        }
        let (ri, ro, h) = (self.inner_radius, self.outer_radius, 0.5 * self.span);
        2.0 / 3.0 * (ro.powi(3) - ri.powi(3)) / (ro.powi(2) - ri.powi(2)) * h.sin() / h
    }

    /// Centroid (x, y) of the cross-section in the section plane `[m]`: r_c·(cos θ, sin θ).
    pub fn centroid(&self) -> [f64; 2] {
        let rc = self.centroid_radius();
        [rc * self.angle.cos(), rc * self.angle.sin()]
    }

    /// Second moments of the chamber's area about the actuator axis `[m⁴]`, as
    /// `[∫y² dA, ∫x² dA, ∫xy dA]` (I_xx, I_yy, I_xy).
    ///
    /// In the sector's own frame (x′ along its centre line) ∫x′² dA = (r_o⁴ − r_i⁴)/8·(α + sin α),
    /// ∫y′² dA = (r_o⁴ − r_i⁴)/8·(α − sin α), ∫x′y′ dA = 0; rotated by θ:
    /// ∫x² = a cos²θ + b sin²θ, ∫y² = a sin²θ + b cos²θ, ∫xy = (a − b) sin θ cos θ.
    ///
    /// A circular bore of radius ρ centred at (c_x, c_y): ∫x² = πρ⁴/4 + A·c_x², ∫y² = πρ⁴/4 +
    /// A·c_y², ∫xy = A·c_x·c_y (parallel axes).
    pub fn second_moments(&self) -> [f64; 3] {
        if self.is_circular() {
            let (a, own) = (
                self.area(),
                0.25 * std::f64::consts::PI * self.bore_radius().powi(4),
            );
            let [cx, cy] = self.centroid();
            return [own + a * cy * cy, own + a * cx * cx, a * cx * cy];
        }
        let q = (self.outer_radius.powi(4) - self.inner_radius.powi(4)) / 8.0;
        let (a, b) = (
            q * (self.span + self.span.sin()),
            q * (self.span - self.span.sin()),
        );
        let (s, c) = self.angle.sin_cos();
        [
            a * s * s + b * c * c,
            a * c * c + b * s * s,
            (a - b) * s * c,
        ]
    }
}

/// How the FEA engine meshes the design.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MeshKind {
    /// Free tetrahedra of the whole solid (C3D4 / C3D10), `kind = "tetrahedra"` (the default
    /// when the key is absent).
    #[default]
    Tetrahedra,
    /// The cross-section meshed in quadrilaterals and extruded along the axis in layers:
    /// hexahedra (C3D8 / C3D20R), `kind = "extruded"`. Suits the prismatic actuator: thin walls
    /// get elements through their thickness without refining the length, and a reinforcement
    /// skin is a layer of its own.
    Extruded,
}

impl MeshKind {
    /// The key's value in a design file.
    pub fn name(self) -> &'static str {
        match self {
            MeshKind::Tetrahedra => "tetrahedra",
            MeshKind::Extruded => "extruded",
        }
    }

    /// The kind a design file's value names (`"tetrahedra"` or `"extruded"`), if any.
    pub fn from_name(name: &str) -> Option<MeshKind> {
        [MeshKind::Tetrahedra, MeshKind::Extruded]
            .into_iter()
            .find(|k| k.name() == name)
    }
}

/// The design's measured working range (`[range]`), written by whoever measured it (with
/// `softkin fea`, see the design file's comments).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkingRange {
    /// The largest chamber pressure `[Pa]`, > 0, such that every case with each chamber in
    /// `[0, max_pressure]` converges in FEA (checked at the corners of that cube, with and
    /// without gravity): sweeps default to it and warn beyond it.
    pub max_pressure: f64,
    /// The lowest pressure of one chamber alone at which FEA finds a limit point `[Pa]`
    /// (ballooning), if one was found; ≥ `max_pressure`.
    pub limit_pressure: Option<f64>,
}

/// Mesh settings for the FEA engine (parsed and validated here, used by the FEA engine).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mesh {
    /// Characteristic element size `[m]`, > 0 (in the cross-section for an extruded mesh).
    /// Default 0.004.
    pub size: f64,
    /// Element order, 1 (linear) or 2 (quadratic). Default 2.
    pub order: u8,
    /// Tetrahedra or an extruded hexahedral mesh. Default [`MeshKind::Tetrahedra`].
    pub kind: MeshKind,
    /// Layer thickness along the axis of an extruded mesh `[m]`, > 0; `None`: 2 × `size`.
    pub axial_size: Option<f64>,
    /// Largest (and first) load increment of the FEA's static steps, as a fraction of a step's
    /// load, in (0, 1]; `None`: the engine's default (0.1). A design that bends far (the
    /// built-in one) needs smaller increments than the default to converge.
    pub max_increment: Option<f64>,
    /// Smallest load increment before the FEA gives up, as a fraction of a step's load, in
    /// (0, `max_increment`]; `None`: the engine's default (1e-3).
    pub min_increment: Option<f64>,
}

impl Mesh {
    /// The layer thickness of an extruded mesh `[m]` (`axial_size`, or 2 × `size`).
    pub fn axial_size(&self) -> f64 {
        self.axial_size.unwrap_or(2.0 * self.size)
    }
}

impl Default for Mesh {
    fn default() -> Self {
        Mesh {
            size: 0.004,
            order: 2,
            kind: MeshKind::Tetrahedra,
            axial_size: None,
            max_increment: None,
            min_increment: None,
        }
    }
}

/// A hoop reinforcement of the body: the outer `thickness` of the solid base and the chambered
/// part is a fibre-wound skin, homogenised as an orthotropic layer that is stiff around the
/// circumference (`hoop_modulus`) and as soft as the body along the axis and through the
/// thickness — what keeps real actuators' chamber walls from ballooning (fibre-reinforced
/// actuators, e.g. Polygerinos et al., Adv. Eng. Mater. 2015). Only the FEA engine models the
/// layer itself; the rod model's sections are rigid (they cannot balloon), and since the skin's
/// axial modulus is the body's, its bending and axial stiffness are the plain section's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reinforcement {
    /// Radial thickness of the skin, measured inwards from the outer surface `[m]`, > 0; it
    /// must stay outside the chambers.
    pub thickness: f64,
    /// Young's modulus of the homogenised skin around the circumference `[Pa]`, at least the
    /// body's small-strain modulus.
    pub hoop_modulus: f64,
}

/// Terms of the rod model fitted to FEA of the same design (`[calibration]`, written by
/// `softkin calibrate`). The rod's sections are rigid: they cannot balloon, and the chambered
/// part of a soft actuator is softer and its chamber force larger than the plain section's
/// small-strain numbers say. These terms carry that into the rod model; the FEA engine ignores
/// them (and so does [`Design::physics_hash`]).
///
/// In the chambered part, the section's stiffness matrix K = E·[[A, S], [Sᵀ, I]] (axial force and
/// bending moments against axial strain and curvatures) becomes D·K·D with
/// D = diag(√`axial_stiffness`, √`bending_stiffness`, √`bending_stiffness`), i.e. E·A scales by
/// `axial_stiffness` and E·I by `bending_stiffness`; each chamber's force p·A on a cut becomes
/// `chamber_force`·p·A·(1 + `chamber_force_growth`·|p|/E − `chamber_force_coupling`·Σ|p_j|/E)
/// (floored at 0) with E the body's small-strain Young's modulus and the sum over the *other*
/// chambers — a force that grows with the chamber's own pressure as it balloons, and grows less
/// where its neighbours are pressurised too: a wall between two pressurised chambers is loaded
/// from both sides and does not bulge, so a chamber's section widens mostly into unpressurised
/// neighbours. (Measured on designs/bending-actuator.toml: without the coupling the calibrated
/// rod bends two pressurised chambers 5–8° further than CalculiX at 220 mbar, and one chamber
/// alone 3° less.)
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Factor on the chambered part's bending stiffness E·I, > 0.
    pub bending_stiffness: f64,
    /// Factor on the chambered part's axial stiffness E·A, > 0.
    pub axial_stiffness: f64,
    /// Factor on the chamber force p·A at small pressure, > 0.
    pub chamber_force: f64,
    /// Growth of the chamber force with pressure relative to the body's Young's modulus, ≥ 0.
    pub chamber_force_growth: f64,
    /// Reduction of a chamber's force growth by the pressure in the other chambers (relative
    /// to the body's Young's modulus), ≥ 0.
    pub chamber_force_coupling: f64,
    /// Where the terms came from (`[calibration.provenance]`), if recorded.
    pub provenance: Option<CalibrationProvenance>,
}

impl Calibration {
    /// No change: every factor 1, no growth (the uncalibrated rod).
    pub fn identity() -> Calibration {
        Calibration {
            bending_stiffness: 1.0,
            axial_stiffness: 1.0,
            chamber_force: 1.0,
            chamber_force_growth: 0.0,
            chamber_force_coupling: 0.0,
            provenance: None,
        }
    }

    /// The chamber force factor at gauge pressure `p` `[Pa]` for a body of Young's modulus `e`
    /// `[Pa]` with the other chambers unpressurised: `chamber_force`·(1 +
    /// `chamber_force_growth`·|p|/e).
    pub fn force_factor(&self, p: f64, e: f64) -> f64 {
        self.chamber_force_factor(p, 0.0, e)
    }

    /// The chamber force factor at gauge pressure `p` `[Pa]` when the other chambers hold
    /// `others` = Σ|p_j| `[Pa]`, for a body of Young's modulus `e` `[Pa]`:
    /// `chamber_force`·max(0, 1 + `chamber_force_growth`·|p|/e − `chamber_force_coupling`·others/e).
    pub fn chamber_force_factor(&self, p: f64, others: f64, e: f64) -> f64 {
        let bracket =
            1.0 + (self.chamber_force_growth * p.abs() - self.chamber_force_coupling * others) / e;
        self.chamber_force * bracket.max(0.0)
    }

    /// The `[calibration]` table (and its `[calibration.provenance]`) as TOML text, the way
    /// [`Design::to_toml_string`] writes it.
    pub fn to_toml_string(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(t, "[calibration]");
        let _ = writeln!(t, "bending_stiffness = {:?}", self.bending_stiffness);
        let _ = writeln!(t, "axial_stiffness = {:?}", self.axial_stiffness);
        let _ = writeln!(t, "chamber_force = {:?}", self.chamber_force);
        let _ = writeln!(t, "chamber_force_growth = {:?}", self.chamber_force_growth);
        let _ = writeln!(
            t,
            "chamber_force_coupling = {:?}",
            self.chamber_force_coupling
        );
        if let Some(p) = &self.provenance {
            let _ = writeln!(t, "\n[calibration.provenance]");
            let _ = writeln!(t, "dataset = {}", Value::from(p.dataset.clone()));
            let _ = writeln!(t, "dataset_hash = {}", Value::from(p.dataset_hash.clone()));
            let _ = writeln!(t, "samples = {}", p.samples);
            let _ = writeln!(t, "solves = {}", p.solves);
            let _ = writeln!(t, "held_out_solves = {}", p.held_out_solves);
            for (key, v) in [
                ("tip_error_mean", p.tip_error_mean),
                ("tip_error_max", p.tip_error_max),
                ("tangent_error_mean_deg", p.tangent_error_mean_deg),
            ] {
                if let Some(v) = v {
                    let _ = writeln!(t, "{key} = {v:?}");
                }
            }
            if let Some(r) = &p.report {
                let _ = writeln!(t, "report = {}", Value::from(r.clone()));
            }
        }
        t
    }
}

/// Provenance of a calibration (`[calibration.provenance]`): the FEA dataset it was fitted to
/// and how well the calibrated rod reproduces it.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationProvenance {
    /// The dataset file, as given to `softkin calibrate`.
    pub dataset: String,
    /// FNV-1a hash of the dataset file's bytes (`fnv1a64:` and 16 hex digits).
    pub dataset_hash: String,
    /// Samples (load levels) fitted.
    pub samples: usize,
    /// Solves (FEA cases) fitted.
    pub solves: usize,
    /// Solves held out of the fit and used to check it (0: none).
    pub held_out_solves: usize,
    /// Mean tip position error on the held-out solves (the fitted ones when none), fraction of
    /// the length.
    pub tip_error_mean: Option<f64>,
    /// Largest tip position error there, fraction of the length.
    pub tip_error_max: Option<f64>,
    /// Mean tip tangent error there `[deg]`.
    pub tangent_error_mean_deg: Option<f64>,
    /// The per-sample report written beside the design, if any.
    pub report: Option<String>,
}

/// Which part of the actuator a point of the axis belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SectionKind {
    /// The solid base `[0, base_length]`, body material.
    Base,
    /// The chambered part, body material with the chambers cut out.
    Chambered,
    /// The solid tip cap, cap material.
    Cap,
}

/// Cross-section properties at one point of the axis (the reference line is the actuator's
/// geometric axis; x, y are the section's material axes, x towards chamber 0's side).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionProperties {
    /// Which part of the actuator.
    pub kind: SectionKind,
    /// Local outer radius r(s) `[m]`.
    pub outer_radius: f64,
    /// Material area A = πr² − Σ A_chamber `[m²]`.
    pub area: f64,
    /// Centroid of the material area (x̄, ȳ) `[m]`; (0, 0) for a symmetric section.
    pub centroid: [f64; 2],
    /// Second moments of the material area about the centroid `[m⁴]`, `[I_xx, I_yy, I_xy]` with
    /// I_xx = ∫(y − ȳ)² dA (bending about x), I_yy = ∫(x − x̄)² dA, I_xy = ∫(x − x̄)(y − ȳ) dA
    /// (parallel-axis theorem from the moments about the axis: disc πr⁴/4 minus the chambers').
    pub second_moment: [f64; 3],
    /// Torsion constant J `[m⁴]`, approximated by the centroidal polar moment I_xx + I_yy (exact for a
    /// solid disc or concentric annulus; an upper bound for a holed section).
    pub torsion_constant: f64,
    /// Small-strain Young's modulus E `[Pa]` (see [`Material::youngs_modulus`]).
    pub youngs_modulus: f64,
    /// Small-strain shear modulus G = E/(2(1 + ν)) `[Pa]`.
    pub shear_modulus: f64,
    /// Timoshenko shear coefficient k of a solid circle (Cowper 1966): k = 6(1 + ν)/(7 + 6ν).
    pub shear_coefficient: f64,
    /// Axial stiffness EA `[N]`.
    pub axial_stiffness: f64,
    /// Bending stiffness about the centroid `[N·m²]`, `[E·I_xx, E·I_yy, E·I_xy]`.
    pub bending_stiffness: [f64; 3],
    /// Torsional stiffness G·J `[N·m²]`.
    pub torsional_stiffness: f64,
    /// Shear stiffness G·A·k `[N]` (both directions).
    pub shear_stiffness: f64,
    /// Mass per unit (undeformed) length ρA `[kg/m]`.
    pub mass_per_length: f64,
}

/// An actuator design: geometry, materials and FEA mesh settings (SI units; angles in rad).
///
/// Fields are public for reading and for building designs in code; [`Design::validate`] checks a
/// design built by hand, [`Design::from_toml_str`] parses and validates a file.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Free-text name.
    pub name: String,
    /// Length from base to tip, cap included `[m]`, > 0.
    pub length: f64,
    /// Outer radius at the base (s = 0) `[m]`, > 0.
    pub outer_radius_base: f64,
    /// Outer radius at the tip (s = length) `[m]`, > 0; equal to the base radius unless conical.
    pub outer_radius_tip: f64,
    /// Length of solid body material at the base before the chambers start `[m]`, ≥ 0.
    pub base_length: f64,
    /// Length of the cap at the tip `[m]`, ≥ 0; base_length + cap_length < length.
    pub cap_length: f64,
    /// Material of the chambered part and the base.
    pub body: Material,
    /// Material of the cap; required when `cap_length > 0`.
    pub cap: Option<Material>,
    /// The chambers (none: a plain rod).
    pub chambers: Vec<Chamber>,
    /// Hoop reinforcement of the body's outer skin (`[reinforcement]`), if any.
    pub reinforcement: Option<Reinforcement>,
    /// The measured working range (`[range]`), if recorded.
    pub range: Option<WorkingRange>,
    /// Rod-model terms fitted to FEA (`[calibration]`), if any.
    pub calibration: Option<Calibration>,
    /// Mesh settings for the FEA engine.
    pub mesh: Mesh,
}

impl Design {
    /// Parse and validate a design file (TOML text, format in the [module docs](self)).
    ///
    /// ```
    /// use softkin_sim::Design;
    /// let text = "length = 1.0\nouter_radius = 0.01\nbase_length = 0.0\ncap_length = 0.0\n\
    ///             [body]\nyoungs_modulus = 1e6\npoisson_ratio = 0.3\ndensity = 1000.0\n";
    /// let rod = Design::from_toml_str(text)?;
    /// assert!(rod.chambers.is_empty());
    /// let err = Design::from_toml_str(&text.replace("length = 1.0", "length = -1.0")).unwrap_err();
    /// assert_eq!(err.to_string(), "length: -1 must be positive");
    /// let err = Design::from_toml_str("length = 1.0").unwrap_err();
    /// assert_eq!(err.key(), Some("outer_radius"));
    /// # Ok::<(), softkin_sim::DesignError>(())
    /// ```
    pub fn from_toml_str(text: &str) -> Result<Design, DesignError> {
        let root: Table = text
            .parse::<Table>()
            .map_err(|e| DesignError::Syntax(e.to_string().trim_end().to_owned()))?;
        Design::from_toml_table(&root)
    }

    /// Parse and validate a design given as a parsed TOML table (a design inline in a robot
    /// file, say); keys in errors are relative to that table.
    pub(crate) fn from_toml_table(root: &Table) -> Result<Design, DesignError> {
        let design = parse_design(root)?;
        design.validate()?;
        Ok(design)
    }

    /// Check every range and consistency rule (the same checks as [`Design::from_toml_str`]);
    /// use it on designs built in code.
    pub fn validate(&self) -> Result<(), DesignError> {
        self.validate_dimensions()?;
        self.validate_materials()?;
        self.validate_chambers()?;
        self.validate_chamber_walls()?;
        if let Some(r) = &self.reinforcement {
            self.validate_reinforcement(r)?;
        }
        if let Some(r) = &self.range {
            validate_range(r)?;
        }
        if let Some(c) = &self.calibration {
            validate_calibration(c)?;
        }
        self.validate_mesh()
    }

    /// Length and radii in plausible SI ranges, and room for the chambered part.
    fn validate_dimensions(&self) -> Result<(), DesignError> {
        positive("length", self.length)?;
        positive("outer_radius[0]", self.outer_radius_base)?;
        positive("outer_radius[1]", self.outer_radius_tip)?;
        if self.length < 1e-3 {
            return Err(invalid(
                "length",
                format!(
                    "{} m is shorter than 1 mm: is the file in other units? Design files are in \
                     SI units (length = 0.1 for 100 mm)",
                    self.length
                ),
            ));
        }
        if self.length > 10.0 {
            return Err(invalid(
                "length",
                format!(
                    "{} m is longer than 10 m: is the file in millimetres? Design files are in \
                     SI units (length = 0.1 for 100 mm)",
                    self.length
                ),
            ));
        }
        for (key, r) in [
            ("outer_radius[0]", self.outer_radius_base),
            ("outer_radius[1]", self.outer_radius_tip),
        ] {
            if !(1e-4..=1.0).contains(&r) {
                return Err(invalid(
                    key,
                    format!(
                        "{r} m is outside 0.1 mm .. 1 m: is the file in other units? Design \
                         files are in SI units (outer_radius = 0.0175 for 17.5 mm)"
                    ),
                ));
            }
        }
        non_negative("base_length", self.base_length)?;
        non_negative("cap_length", self.cap_length)?;
        if self.base_length + self.cap_length >= self.length {
            let key = if self.cap_length > 0.0 {
                "cap_length"
            } else {
                "base_length"
            };
            return Err(invalid(
                key,
                format!(
                    "base_length + cap_length = {} m must be less than length {} m \
                     (nothing would be left for the chambered part)",
                    self.base_length + self.cap_length,
                    self.length
                ),
            ));
        }
        Ok(())
    }

    /// The body's material, and the cap's where there is a cap.
    fn validate_materials(&self) -> Result<(), DesignError> {
        validate_material("body", &self.body)?;
        match (&self.cap, self.cap_length > 0.0) {
            (Some(cap), _) => validate_material("cap", cap)?,
            (None, true) => {
                return Err(DesignError::Missing {
                    key: "cap".into(),
                    what: "a [cap] material table is required when cap_length > 0",
                })
            }
            (None, false) => {}
        }
        Ok(())
    }

    /// Each chamber: finite angle, radii inside the actuator's narrowest chambered section,
    /// span in (0°, 360°).
    fn validate_chambers(&self) -> Result<(), DesignError> {
        let (s0, s1) = self.chambered_range();
        let (r0, r1) = (self.outer_radius_at(s0), self.outer_radius_at(s1));
        let (r_min, s_min) = if r0 <= r1 { (r0, s0) } else { (r1, s1) };
        for (i, c) in self.chambers.iter().enumerate() {
            let key = |k: &str| format!("chambers[{i}].{k}");
            finite(&key("angle_deg"), c.angle)?;
            if let ChamberShape::Circular {
                center_radius,
                radius,
            } = c.shape
            {
                finite(&key("center_radius"), center_radius)?;
                positive(&key("radius"), radius)?;
                if center_radius <= radius {
                    return Err(invalid(
                        key("center_radius"),
                        format!(
                            "{center_radius} m must exceed the bore's radius {radius} m: the bore \
                             must stay off the actuator's axis"
                        ),
                    ));
                }
                if center_radius + radius >= r_min {
                    return Err(invalid(
                        key("radius"),
                        format!(
                            "the bore reaches {} m from the axis (center_radius {center_radius} m \
                             + radius {radius} m), which leaves no wall inside the actuator's \
                             outer radius {r_min} m",
                            center_radius + radius
                        ),
                    ));
                }
                continue;
            }
            non_negative(&key("inner_radius"), c.inner_radius)?;
            positive(&key("outer_radius"), c.outer_radius)?;
            if c.inner_radius >= c.outer_radius {
                return Err(invalid(
                    key("inner_radius"),
                    format!(
                        "{} m must be less than the chamber's outer_radius {} m",
                        c.inner_radius, c.outer_radius
                    ),
                ));
            }
            if c.outer_radius >= r_min {
                let at = if self.is_conical() {
                    format!(" (at s = {s_min} m, the narrow end of the chambered part)")
                } else {
                    String::new()
                };
                let verb = if c.outer_radius > r_min {
                    "lies outside"
                } else {
                    "leaves no wall: it equals"
                };
                return Err(invalid(
                    key("outer_radius"),
                    format!(
                        "{} m {verb} the actuator's outer radius {r_min} m{at}",
                        c.outer_radius
                    ),
                ));
            }
            finite(&key("span_deg"), c.span)?;
            if !(c.span > 0.0 && c.span < 2.0 * PI) {
                return Err(invalid(
                    key("span_deg"),
                    format!("{}° must lie in (0, 360)", c.span.to_degrees()),
                ));
            }
        }
        Ok(())
    }

    /// No two chambers overlap (radially overlapping sectors need a wall between them).
    fn validate_chamber_walls(&self) -> Result<(), DesignError> {
        for (j, b) in self.chambers.iter().enumerate() {
            for (i, a) in self.chambers.iter().enumerate().take(j) {
                if a.is_circular() && b.is_circular() {
                    // A bore's centroid is its centre.
                    let ([ax, ay], [bx, by]) = (a.centroid(), b.centroid());
                    let d = (ax - bx).hypot(ay - by);
                    let reach = a.bore_radius() + b.bore_radius();
                    if d <= reach {
                        return Err(invalid(
                            format!("chambers[{j}]"),
                            format!(
                                "overlaps chambers[{i}]: the bores' centres are {d:.6} m apart but \
                                 their radii add up to {reach:.6} m (they need a wall between them)"
                            ),
                        ));
                    }
                    continue;
                }
                let radial =
                    a.inner_radius.max(b.inner_radius) <= a.outer_radius.min(b.outer_radius);
                let d = angle_distance(a.angle, b.angle);
                let gap = d - 0.5 * (a.span + b.span);
                if radial && gap <= 0.0 {
                    return Err(invalid(
                        format!("chambers[{j}]"),
                        format!(
                            "overlaps chambers[{i}]: their centres are {:.6}° apart but their \
                             half-spans add up to {:.6}° (the sectors need a wall between them)",
                            d.to_degrees(),
                            (0.5 * (a.span + b.span)).to_degrees()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The mesh settings of the FEA: positive sizes, element order 1 or 2.
    fn validate_mesh(&self) -> Result<(), DesignError> {
        positive("mesh.size", self.mesh.size)?;
        if let Some(a) = self.mesh.axial_size {
            positive("mesh.axial_size", a)?;
        }
        let max = self.mesh.max_increment;
        if let Some(m) = max {
            if !(m > 0.0 && m <= 1.0) {
                return Err(invalid(
                    "mesh.max_increment",
                    format!("{m} is not a fraction of a load step in (0, 1]"),
                ));
            }
        }
        if let Some(m) = self.mesh.min_increment {
            let upper = max.unwrap_or(1.0);
            if !(m > 0.0 && m <= upper) {
                return Err(invalid(
                    "mesh.min_increment",
                    format!(
                        "{m} is not a fraction of a load step in (0, {upper}] (at most \
                         max_increment)"
                    ),
                ));
            }
        }
        if !(self.mesh.order == 1 || self.mesh.order == 2) {
            return Err(invalid(
                "mesh.order",
                format!("{} must be 1 or 2", self.mesh.order),
            ));
        }
        Ok(())
    }

    fn validate_reinforcement(&self, r: &Reinforcement) -> Result<(), DesignError> {
        positive("reinforcement.thickness", r.thickness)?;
        finite("reinforcement.hoop_modulus", r.hoop_modulus)?;
        if r.hoop_modulus > PLAUSIBLE_MODULUS.1 {
            return Err(invalid(
                "reinforcement.hoop_modulus",
                format!(
                    "{:e} Pa is beyond the plausible {:e} Pa (steel is 2e11 Pa); design files are \
                     in Pa",
                    r.hoop_modulus, PLAUSIBLE_MODULUS.1
                ),
            ));
        }
        let e = self.body.youngs_modulus();
        if r.hoop_modulus < e {
            return Err(invalid(
                "reinforcement.hoop_modulus",
                format!(
                    "{} Pa is softer than the body ({e:.6e} Pa small-strain Young's modulus); a \
                     hoop reinforcement is at least as stiff as the body around the circumference",
                    r.hoop_modulus
                ),
            ));
        }
        let r_min = self.outer_radius_base.min(self.outer_radius_tip);
        let inner = r_min - r.thickness;
        if let Some((i, c)) = self
            .chambers
            .iter()
            .enumerate()
            .find(|(_, c)| c.outer_radius >= inner)
        {
            return Err(invalid(
                "reinforcement.thickness",
                format!(
                    "{} m reaches into chamber {i} (outer radius {} m, outer radius of the \
                     actuator {r_min} m); the skin must lie outside the chambers: at most {:e} m",
                    r.thickness,
                    c.outer_radius,
                    r_min - c.outer_radius
                ),
            ));
        }
        if inner <= 0.0 {
            return Err(invalid(
                "reinforcement.thickness",
                format!(
                    "{} m is not less than the outer radius {r_min} m",
                    r.thickness
                ),
            ));
        }
        Ok(())
    }

    /// The largest chamber pressure that is physically plausible for this design `[Pa]`: twice
    /// the recorded working range (`[range] max_pressure`, or its limit point if that is
    /// higher), or, without a range, ten times the body's small-strain Young's modulus (where
    /// any elastomer actuator has long burst). Sweeps and single cases beyond it are refused
    /// by the CLI unless `--allow-beyond-range` is given.
    pub fn pressure_bound(&self) -> f64 {
        match self.range {
            Some(r) => (2.0 * r.max_pressure).max(r.limit_pressure.unwrap_or(0.0)),
            None => 10.0 * self.body.youngs_modulus(),
        }
    }

    /// Whether the outer radius varies along the length.
    pub fn is_conical(&self) -> bool {
        self.outer_radius_base != self.outer_radius_tip
    }

    /// Outer radius r(s) at arc length s `[m]` (linear between base and tip radius).
    pub fn outer_radius_at(&self, s: f64) -> f64 {
        let t = (s / self.length).clamp(0.0, 1.0);
        self.outer_radius_base + (self.outer_radius_tip - self.outer_radius_base) * t
    }

    /// The arc-length interval of the chambered part, `(base_length, length − cap_length)` `[m]`.
    pub fn chambered_range(&self) -> (f64, f64) {
        (self.base_length, self.length - self.cap_length)
    }

    /// The sections along the length as `(kind, s_start, s_end)` `[m]`, base to tip, without the
    /// empty ones.
    pub fn sections(&self) -> Vec<(SectionKind, f64, f64)> {
        let (s0, s1) = self.chambered_range();
        [
            (SectionKind::Base, 0.0, s0),
            (SectionKind::Chambered, s0, s1),
            (SectionKind::Cap, s1, self.length),
        ]
        .into_iter()
        .filter(|&(_, a, b)| b > a)
        .collect()
    }

    /// The section kind at arc length s `[m]`; a point on a boundary belongs to the section that
    /// starts there (the tip s = length to the last section).
    pub fn section_kind_at(&self, s: f64) -> SectionKind {
        let secs = self.sections();
        secs.iter()
            .find(|&&(_, a, b)| s >= a && s < b)
            .or(secs.last())
            .map_or(SectionKind::Chambered, |&(k, _, _)| k)
    }

    /// The material of a section kind.
    pub fn material(&self, kind: SectionKind) -> &Material {
        match (kind, &self.cap) {
            (SectionKind::Cap, Some(cap)) => cap,
            _ => &self.body,
        }
    }

    /// Cross-section properties at arc length s `[m]` (see [`SectionProperties`] for the formulas).
    ///
    /// ```
    /// let d = softkin_sim::default_design();
    /// let p = d.section_properties(0.05);
    /// assert_eq!(p.kind, softkin_sim::SectionKind::Chambered);
    /// assert!(p.centroid[0].abs() < 1e-15); // three equal chambers: centroid on the axis
    /// ```
    pub fn section_properties(&self, s: f64) -> SectionProperties {
        self.section_properties_of(self.section_kind_at(s), s)
    }

    /// Cross-section properties of a given section kind at arc length s `[m]` (used at section
    /// boundaries, where the two sides differ).
    pub fn section_properties_of(&self, kind: SectionKind, s: f64) -> SectionProperties {
        let r = self.outer_radius_at(s);
        let mat = self.material(kind);
        let disc_i = PI * r.powi(4) / 4.0;
        let (mut a, mut sx, mut sy) = (PI * r * r, 0.0, 0.0);
        let (mut ixx, mut iyy, mut ixy) = (disc_i, disc_i, 0.0);
        if kind == SectionKind::Chambered {
            for c in &self.chambers {
                let ac = c.area();
                let [xc, yc] = c.centroid();
                let [cxx, cyy, cxy] = c.second_moments();
                a -= ac;
                sy -= ac * xc;
                sx -= ac * yc;
                ixx -= cxx;
                iyy -= cyy;
                ixy -= cxy;
            }
        }
        let (xb, yb) = (sy / a, sx / a);
        let second = [ixx - a * yb * yb, iyy - a * xb * xb, ixy - a * xb * yb];
        let e = mat.youngs_modulus();
        let nu = mat.poisson_ratio;
        let g = e / (2.0 * (1.0 + nu));
        let k = 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu);
        let j = second[0] + second[1];
        SectionProperties {
            kind,
            outer_radius: r,
            area: a,
            centroid: [xb, yb],
            second_moment: second,
            torsion_constant: j,
            youngs_modulus: e,
            shear_modulus: g,
            shear_coefficient: k,
            axial_stiffness: e * a,
            bending_stiffness: [e * second[0], e * second[1], e * second[2]],
            torsional_stiffness: g * j,
            shear_stiffness: g * a * k,
            mass_per_length: mat.density * a,
        }
    }

    /// Total mass `[kg]` (exact for the linear taper: the disc area is quadratic in s).
    pub fn mass(&self) -> f64 {
        self.sections()
            .into_iter()
            .map(|(kind, a, b)| {
                // Simpson's rule is exact for the quadratic mass per length.
                let f = |s| self.section_properties_of(kind, s).mass_per_length;
                (b - a) / 6.0 * (f(a) + 4.0 * f(0.5 * (a + b)) + f(b))
            })
            .sum()
    }

    /// A fingerprint of the design's physics, `fnv1a64:` and 16 hex digits: the FNV-1a hash of
    /// its canonical TOML ([`Design::to_toml_string`]) without the name, the `[mesh]` table, the
    /// `[range]` table and the `[calibration]` terms (settings, measurements and fits, not the
    /// actuator). Datasets record it
    /// beside the design's name, so that data of one design is never taken for another's.
    ///
    /// ```
    /// let a = softkin_sim::default_design();
    /// let mut b = a.clone();
    /// b.mesh.size *= 2.0;
    /// b.name = "renamed".into();
    /// assert_eq!(a.physics_hash(), b.physics_hash());
    /// b.length *= 1.01;
    /// assert_ne!(a.physics_hash(), b.physics_hash());
    /// ```
    pub fn physics_hash(&self) -> String {
        let mut d = self.clone();
        d.name = String::new();
        d.mesh = Mesh::default();
        d.range = None;
        d.calibration = None;
        fnv1a64(d.to_toml_string().as_bytes())
    }

    /// The design as TOML text in the format [`Design::from_toml_str`] reads (round-trips up to
    /// the last digit of the numbers, which Rust prints shortest-exact).
    pub fn to_toml_string(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(t, "name = {}", Value::from(self.name.clone()));
        let _ = writeln!(t, "length = {:?}", self.length);
        if self.is_conical() {
            let _ = writeln!(
                t,
                "outer_radius = [{:?}, {:?}]",
                self.outer_radius_base, self.outer_radius_tip
            );
        } else {
            let _ = writeln!(t, "outer_radius = {:?}", self.outer_radius_base);
        }
        let _ = writeln!(t, "base_length = {:?}", self.base_length);
        let _ = writeln!(t, "cap_length = {:?}", self.cap_length);
        let mut material = |name: &str, m: &Material| {
            let _ = writeln!(t, "\n[{name}]");
            match m.model {
                MaterialModel::Yeoh { c10, c20, c30 } => {
                    let _ = writeln!(t, "yeoh = [{c10:?}, {c20:?}, {c30:?}]");
                }
                MaterialModel::NeoHookean { c10 } => {
                    let _ = writeln!(t, "neo_hookean = {c10:?}");
                }
                MaterialModel::LinearElastic { youngs_modulus } => {
                    let _ = writeln!(t, "youngs_modulus = {youngs_modulus:?}");
                }
            }
            let _ = writeln!(t, "poisson_ratio = {:?}", m.poisson_ratio);
            let _ = writeln!(t, "density = {:?}", m.density);
        };
        material("body", &self.body);
        if let Some(cap) = &self.cap {
            material("cap", cap);
        }
        for c in &self.chambers {
            let _ = writeln!(t, "\n[[chambers]]");
            if c.is_circular() {
                let _ = writeln!(t, "shape = \"circular\"");
                let _ = writeln!(t, "angle_deg = {:?}", c.angle.to_degrees());
                let _ = writeln!(t, "center_radius = {:?}", c.center_radius());
                let _ = writeln!(t, "radius = {:?}", c.bore_radius());
                continue;
            }
            let _ = writeln!(t, "angle_deg = {:?}", c.angle.to_degrees());
            let _ = writeln!(t, "inner_radius = {:?}", c.inner_radius);
            let _ = writeln!(t, "outer_radius = {:?}", c.outer_radius);
            let _ = writeln!(t, "span_deg = {:?}", c.span.to_degrees());
        }
        if let Some(r) = &self.reinforcement {
            let _ = writeln!(t, "\n[reinforcement]");
            let _ = writeln!(t, "thickness = {:?}", r.thickness);
            let _ = writeln!(t, "hoop_modulus = {:?}", r.hoop_modulus);
        }
        if let Some(r) = &self.range {
            let _ = writeln!(t, "\n[range]");
            let _ = writeln!(t, "max_pressure = {:?}", r.max_pressure);
            if let Some(l) = r.limit_pressure {
                let _ = writeln!(t, "limit_pressure = {l:?}");
            }
        }
        if let Some(c) = &self.calibration {
            t.push('\n');
            t.push_str(&c.to_toml_string());
        }
        let _ = writeln!(t, "\n[mesh]");
        let _ = writeln!(t, "size = {:?}", self.mesh.size);
        let _ = writeln!(t, "order = {}", self.mesh.order);
        if self.mesh.kind != MeshKind::default() {
            let _ = writeln!(t, "kind = \"{}\"", self.mesh.kind.name());
        }
        if let Some(a) = self.mesh.axial_size {
            let _ = writeln!(t, "axial_size = {a:?}");
        }
        if let Some(m) = self.mesh.max_increment {
            let _ = writeln!(t, "max_increment = {m:?}");
        }
        if let Some(m) = self.mesh.min_increment {
            let _ = writeln!(t, "min_increment = {m:?}");
        }
        t
    }
}

/// The FNV-1a hash of bytes as `fnv1a64:` and 16 hex digits: how designs
/// ([`Design::physics_hash`]) and dataset files (calibration provenance) are fingerprinted.
///
/// ```
/// assert_eq!(softkin_sim::design::fnv1a64(b""), "fnv1a64:cbf29ce484222325");
/// ```
pub fn fnv1a64(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("fnv1a64:{h:016x}")
}

/// Smallest angle between two directions `[rad]`, in [0, π].
fn angle_distance(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * PI);
    d.min(2.0 * PI - d)
}

fn finite(key: &str, v: f64) -> Result<f64, DesignError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(DesignError::NotFinite {
            key: key.into(),
            value: v,
        })
    }
}

fn positive(key: &str, v: f64) -> Result<f64, DesignError> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, format!("{v} must be positive")))
    }
}

fn non_negative(key: &str, v: f64) -> Result<f64, DesignError> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, format!("{v} must not be negative")))
    }
}

/// Refuses `v` (of `key`, in `unit`) outside the plausible `[lo, hi]` of a soft actuator's
/// design, naming the likely unit mistake (`hint_low` for a value too small, `hint_high` for
/// one too large).
fn plausible(
    key: &str,
    v: f64,
    unit: &str,
    (lo, hi): (f64, f64),
    (hint_low, hint_high): (&str, &str),
) -> Result<(), DesignError> {
    if v < lo {
        return Err(invalid(
            key,
            format!("{v} {unit} is below the plausible {lo:e} {unit}: {hint_low}"),
        ));
    }
    if v > hi {
        return Err(invalid(
            key,
            format!("{v:e} {unit} is beyond the plausible {hi:e} {unit}: {hint_high}"),
        ));
    }
    Ok(())
}

/// The plausible range of a material's small-strain Young's modulus `[Pa]`: a gel to steel.
pub const PLAUSIBLE_MODULUS: (f64, f64) = (100.0, 1e12);
/// The plausible range of a material's density `[kg/m³]` when not 0 (weightless).
pub const PLAUSIBLE_DENSITY: (f64, f64) = (100.0, 25_000.0);
/// The plausible range of a calibration factor: what a calibration can correct.
pub const PLAUSIBLE_FACTOR: (f64, f64) = (0.01, 100.0);

/// The working range: a positive `max_pressure`, and a limit point (if known) not below it.
fn validate_range(r: &WorkingRange) -> Result<(), DesignError> {
    positive("range.max_pressure", r.max_pressure)?;
    plausible(
        "range.max_pressure",
        r.max_pressure,
        "Pa",
        (100.0, 1e8),
        (
            "is it in bar or MPa? Design files are in Pa (max_pressure = 22000 for 220 mbar)",
            "no soft actuator holds a thousand bar; design files are in Pa",
        ),
    )?;
    if let Some(l) = r.limit_pressure {
        finite("range.limit_pressure", l)?;
        if l < r.max_pressure {
            return Err(invalid(
                "range.limit_pressure",
                format!(
                    "{l} Pa lies below range.max_pressure = {} Pa; the working range \
                         ends at or before the first limit point",
                    r.max_pressure
                ),
            ));
        }
    }
    Ok(())
}

/// The calibration terms: positive factors, a growth that never makes the force fall.
fn validate_calibration(c: &Calibration) -> Result<(), DesignError> {
    for (key, v, what) in [
        (
            "calibration.bending_stiffness",
            c.bending_stiffness,
            "bending stiffness",
        ),
        (
            "calibration.axial_stiffness",
            c.axial_stiffness,
            "axial stiffness",
        ),
        (
            "calibration.chamber_force",
            c.chamber_force,
            "chamber force",
        ),
    ] {
        finite(key, v)?;
        if v <= 0.0 {
            return Err(invalid(
                key,
                format!(
                    "{v} must be positive: it multiplies the rod's {what} (1 = \
                         uncalibrated)"
                ),
            ));
        }
        plausible(
            key,
            v,
            "×",
            PLAUSIBLE_FACTOR,
            (
                "a calibration corrects the rod's stiffness and force by a factor, not by orders \
                 of magnitude: check the design's materials instead",
                "a calibration corrects the rod's stiffness and force by a factor, not by orders \
                 of magnitude: check the design's materials instead",
            ),
        )?;
    }
    let g = finite("calibration.chamber_force_growth", c.chamber_force_growth)?;
    if g < 0.0 {
        return Err(invalid(
            "calibration.chamber_force_growth",
            format!(
                "{g} would make the chamber force fall as the pressure rises; it must be \
                     >= 0 (0: a force proportional to the pressure)"
            ),
        ));
    }
    let h = finite(
        "calibration.chamber_force_coupling",
        c.chamber_force_coupling,
    )?;
    if h < 0.0 {
        return Err(invalid(
            "calibration.chamber_force_coupling",
            format!(
                "{h} would make a chamber push harder because its neighbours are pressurised; \
                 it must be >= 0 (0: chambers independent)"
            ),
        ));
    }
    Ok(())
}

fn validate_material(table: &str, m: &Material) -> Result<(), DesignError> {
    match m.model {
        MaterialModel::Yeoh { c10, c20, c30 } => {
            positive(&format!("{table}.yeoh[0]"), c10)?;
            finite(&format!("{table}.yeoh[1]"), c20)?;
            finite(&format!("{table}.yeoh[2]"), c30)?;
            // Stable in the stretches an actuator sees: the uniaxial nominal stress
            // P = 2(λ − λ⁻²)·∂W/∂I₁ must rise with the stretch over λ ∈ [0.3, 3].
            let p = |l: f64| crate::section::uniaxial_stress(m, l);
            let mut prev = p(0.3);
            for k in 1..=270 {
                let l = 0.3 + 0.01 * k as f64;
                let v = p(l);
                if v <= prev {
                    return Err(invalid(
                        format!("{table}.yeoh"),
                        format!(
                            "[{c10}, {c20}, {c30}] Pa is unstable: the uniaxial stress falls as \
                             the stretch rises near λ = {l:.2} (a real elastomer stiffens); check \
                             the signs of C20 and C30"
                        ),
                    ));
                }
                prev = v;
            }
        }
        MaterialModel::NeoHookean { c10 } => {
            positive(&format!("{table}.neo_hookean"), c10)?;
        }
        MaterialModel::LinearElastic { youngs_modulus } => {
            positive(&format!("{table}.youngs_modulus"), youngs_modulus)?;
        }
    }
    let key = format!("{table}.poisson_ratio");
    finite(&key, m.poisson_ratio)?;
    if !(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5) {
        return Err(invalid(
            key,
            format!("{} must lie in (-1, 0.5)", m.poisson_ratio),
        ));
    }
    non_negative(&format!("{table}.density"), m.density)?;
    if m.density != 0.0 {
        plausible(
            &format!("{table}.density"),
            m.density,
            "kg/m^3",
            PLAUSIBLE_DENSITY,
            (
                "is it in g/cm^3? Design files are in kg/m^3 (density = 1070 for 1.07 g/cm^3)",
                "no material is that dense; design files are in kg/m^3",
            ),
        )?;
    }
    plausible(
        &format!("{table} Young's modulus"),
        m.youngs_modulus(),
        "Pa",
        PLAUSIBLE_MODULUS,
        (
            "are the coefficients in MPa? Design files are in Pa (yeoh = [19000.0, …] for \
             C10 = 0.019 MPa)",
            "no material is that stiff; design files are in Pa",
        ),
    )?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// TOML reading: typed access with the key path in every error.

pub(crate) fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a float",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a datetime",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_owned()
    } else {
        format!("{prefix}.{key}")
    }
}

pub(crate) fn check_keys(table: &Table, prefix: &str, known: &[&str]) -> Result<(), DesignError> {
    for k in table.keys() {
        if !known.contains(&k.as_str()) {
            return Err(DesignError::UnknownKey {
                key: join(prefix, k),
                known: known.join(", "),
            });
        }
    }
    Ok(())
}

fn as_number(v: &Value, key: &str) -> Result<f64, DesignError> {
    let x = match v {
        Value::Float(x) => *x,
        Value::Integer(i) => *i as f64,
        other => {
            return Err(DesignError::WrongType {
                key: key.into(),
                expected: "a number",
                found: type_name(other),
            })
        }
    };
    finite(key, x)
}

pub(crate) fn opt_number(t: &Table, prefix: &str, key: &str) -> Result<Option<f64>, DesignError> {
    t.get(key)
        .map(|v| as_number(v, &join(prefix, key)))
        .transpose()
}

fn req_number(t: &Table, prefix: &str, key: &str, what: &'static str) -> Result<f64, DesignError> {
    opt_number(t, prefix, key)?.ok_or_else(|| DesignError::Missing {
        key: join(prefix, key),
        what,
    })
}

pub(crate) fn opt_table<'a>(
    t: &'a Table,
    prefix: &str,
    key: &str,
) -> Result<Option<&'a Table>, DesignError> {
    match t.get(key) {
        None => Ok(None),
        Some(Value::Table(tab)) => Ok(Some(tab)),
        Some(other) => Err(DesignError::WrongType {
            key: join(prefix, key),
            expected: "a table",
            found: type_name(other),
        }),
    }
}

fn number_array(v: &Value, key: &str, min: usize, max: usize) -> Result<Vec<f64>, DesignError> {
    let arr = match v {
        Value::Array(a) => a,
        other => {
            return Err(DesignError::WrongType {
                key: key.into(),
                expected: "an array of numbers",
                found: type_name(other),
            })
        }
    };
    if arr.len() < min || arr.len() > max {
        return Err(invalid(
            key,
            format!(
                "{} numbers given; give {}",
                arr.len(),
                if min == max {
                    format!("{min}")
                } else {
                    format!("{min} to {max}")
                }
            ),
        ));
    }
    arr.iter()
        .enumerate()
        .map(|(i, x)| as_number(x, &format!("{key}[{i}]")))
        .collect()
}

const ROOT_KEYS: &[&str] = &[
    "name",
    "length",
    "outer_radius",
    "base_length",
    "cap_length",
    "body",
    "cap",
    "chambers",
    "reinforcement",
    "range",
    "calibration",
    "mesh",
];
const MATERIAL_KEYS: &[&str] = &[
    "yeoh",
    "neo_hookean",
    "youngs_modulus",
    "poisson_ratio",
    "density",
];
const MODEL_KEYS: &[&str] = &["yeoh", "neo_hookean", "youngs_modulus"];
const CHAMBER_KEYS: &[&str] = &[
    "shape",
    "angle_deg",
    "inner_radius",
    "outer_radius",
    "span_deg",
];
const CIRCULAR_CHAMBER_KEYS: &[&str] = &["shape", "angle_deg", "center_radius", "radius"];
const MESH_KEYS: &[&str] = &[
    "size",
    "order",
    "kind",
    "axial_size",
    "max_increment",
    "min_increment",
];
const REINFORCEMENT_KEYS: &[&str] = &["thickness", "hoop_modulus"];
const RANGE_KEYS: &[&str] = &["max_pressure", "limit_pressure"];
const CALIBRATION_KEYS: &[&str] = &[
    "bending_stiffness",
    "axial_stiffness",
    "chamber_force",
    "chamber_force_growth",
    "chamber_force_coupling",
    "provenance",
];
const PROVENANCE_KEYS: &[&str] = &[
    "dataset",
    "dataset_hash",
    "samples",
    "solves",
    "held_out_solves",
    "tip_error_mean",
    "tip_error_max",
    "tangent_error_mean_deg",
    "report",
];

/// The design's `name` (a string; "unnamed design" when absent).
fn parse_name(root: &Table) -> Result<String, DesignError> {
    parse_name_or(root, "", "unnamed design")
}

/// The `name` key of `table` (at `prefix`): a string, `default` when absent.
pub(crate) fn parse_name_or(
    table: &Table,
    prefix: &str,
    default: &str,
) -> Result<String, DesignError> {
    Ok(match table.get("name") {
        None => default.to_owned(),
        Some(Value::String(s)) => s.clone(),
        Some(other) => {
            return Err(DesignError::WrongType {
                key: join(prefix, "name"),
                expected: "a string",
                found: type_name(other),
            })
        }
    })
}

/// `outer_radius`: one radius, or `[base, tip]` for a conical actuator `[m]`.
fn parse_outer_radius(root: &Table) -> Result<(f64, f64), DesignError> {
    Ok(match root.get("outer_radius") {
        None => {
            return Err(DesignError::Missing {
                key: "outer_radius".into(),
                what: "the outer radius in m, or [base, tip] for a conical actuator",
            })
        }
        Some(v @ Value::Array(_)) => {
            let r = number_array(v, "outer_radius", 2, 2)?;
            (r[0], r[1])
        }
        Some(v) => {
            let r = as_number(v, "outer_radius")?;
            (r, r)
        }
    })
}

/// The `[[chambers]]` tables (none for a plain rod).
fn parse_chambers(root: &Table) -> Result<Vec<Chamber>, DesignError> {
    Ok(match root.get("chambers") {
        None => Vec::new(),
        Some(Value::Array(arr)) => arr
            .iter()
            .enumerate()
            .map(|(i, v)| match v {
                Value::Table(t) => parse_chamber(t, &format!("chambers[{i}]")),
                other => Err(DesignError::WrongType {
                    key: format!("chambers[{i}]"),
                    expected: "a table ([[chambers]])",
                    found: type_name(other),
                }),
            })
            .collect::<Result<Vec<_>, _>>()?,
        Some(other) => {
            return Err(DesignError::WrongType {
                key: "chambers".into(),
                expected: "an array of tables ([[chambers]])",
                found: type_name(other),
            })
        }
    })
}

/// The `[range]` table: the working range and, when known, the first limit point.
fn parse_range(root: &Table) -> Result<Option<WorkingRange>, DesignError> {
    opt_table(root, "", "range")?
        .map(|t| -> Result<WorkingRange, DesignError> {
            check_keys(t, "range", RANGE_KEYS)?;
            Ok(WorkingRange {
                max_pressure: req_number(
                    t,
                    "range",
                    "max_pressure",
                    "the largest chamber pressure of the working range, Pa",
                )?,
                limit_pressure: opt_number(t, "range", "limit_pressure")?,
            })
        })
        .transpose()
}

fn parse_design(root: &Table) -> Result<Design, DesignError> {
    check_keys(root, "", ROOT_KEYS)?;
    let name = parse_name(root)?;
    let length = req_number(root, "", "length", "the actuator's length base to tip, m")?;
    let (outer_radius_base, outer_radius_tip) = parse_outer_radius(root)?;
    let base_length = req_number(
        root,
        "",
        "base_length",
        "length of solid material at the base, m (0 for none)",
    )?;
    let cap_length = req_number(
        root,
        "",
        "cap_length",
        "length of the tip cap, m (0 for none)",
    )?;
    let body = match opt_table(root, "", "body")? {
        Some(t) => parse_material(t, "body")?,
        None => {
            return Err(DesignError::Missing {
                key: "body".into(),
                what: "the [body] material table",
            })
        }
    };
    let cap = opt_table(root, "", "cap")?
        .map(|t| parse_material(t, "cap"))
        .transpose()?;
    let chambers = parse_chambers(root)?;
    let reinforcement = opt_table(root, "", "reinforcement")?
        .map(parse_reinforcement)
        .transpose()?;
    let range = parse_range(root)?;
    let calibration = opt_table(root, "", "calibration")?
        .map(parse_calibration)
        .transpose()?;
    let mesh = match opt_table(root, "", "mesh")? {
        None => Mesh::default(),
        Some(t) => parse_mesh(t)?,
    };
    Ok(Design {
        name,
        length,
        outer_radius_base,
        outer_radius_tip,
        base_length,
        cap_length,
        body,
        cap,
        chambers,
        reinforcement,
        range,
        calibration,
        mesh,
    })
}

fn parse_calibration(t: &Table) -> Result<Calibration, DesignError> {
    check_keys(t, "calibration", CALIBRATION_KEYS)?;
    let factor = |key: &str| -> Result<f64, DesignError> {
        Ok(opt_number(t, "calibration", key)?.unwrap_or(1.0))
    };
    let provenance = opt_table(t, "calibration", "provenance")?
        .map(|p| -> Result<CalibrationProvenance, DesignError> {
            let pre = "calibration.provenance";
            check_keys(p, pre, PROVENANCE_KEYS)?;
            let text = |key: &str| -> Result<Option<String>, DesignError> {
                match p.get(key) {
                    None => Ok(None),
                    Some(Value::String(s)) => Ok(Some(s.clone())),
                    Some(other) => Err(DesignError::WrongType {
                        key: join(pre, key),
                        expected: "a string",
                        found: type_name(other),
                    }),
                }
            };
            let count = |key: &str| -> Result<usize, DesignError> {
                let v = opt_number(p, pre, key)?.unwrap_or(0.0);
                if v < 0.0 || v.fract() != 0.0 {
                    return Err(invalid(
                        join(pre, key),
                        format!("{v} must be a whole number >= 0"),
                    ));
                }
                Ok(v as usize)
            };
            Ok(CalibrationProvenance {
                dataset: text("dataset")?.unwrap_or_default(),
                dataset_hash: text("dataset_hash")?.unwrap_or_default(),
                samples: count("samples")?,
                solves: count("solves")?,
                held_out_solves: count("held_out_solves")?,
                tip_error_mean: opt_number(p, pre, "tip_error_mean")?,
                tip_error_max: opt_number(p, pre, "tip_error_max")?,
                tangent_error_mean_deg: opt_number(p, pre, "tangent_error_mean_deg")?,
                report: text("report")?,
            })
        })
        .transpose()?;
    Ok(Calibration {
        bending_stiffness: factor("bending_stiffness")?,
        axial_stiffness: factor("axial_stiffness")?,
        chamber_force: factor("chamber_force")?,
        chamber_force_growth: opt_number(t, "calibration", "chamber_force_growth")?.unwrap_or(0.0),
        chamber_force_coupling: opt_number(t, "calibration", "chamber_force_coupling")?
            .unwrap_or(0.0),
        provenance,
    })
}

fn parse_reinforcement(t: &Table) -> Result<Reinforcement, DesignError> {
    check_keys(t, "reinforcement", REINFORCEMENT_KEYS)?;
    Ok(Reinforcement {
        thickness: req_number(
            t,
            "reinforcement",
            "thickness",
            "radial thickness of the hoop-stiff skin, m",
        )?,
        hoop_modulus: req_number(
            t,
            "reinforcement",
            "hoop_modulus",
            "Young's modulus of the skin around the circumference, Pa",
        )?,
    })
}

fn parse_material(t: &Table, prefix: &str) -> Result<Material, DesignError> {
    let given: Vec<&str> = MODEL_KEYS
        .iter()
        .copied()
        .filter(|k| t.contains_key(*k))
        .collect();
    if let Some(unknown) = t.keys().find(|k| !MATERIAL_KEYS.contains(&k.as_str())) {
        // A stray key in a table without a known model is most likely a model we do not know.
        return Err(if given.is_empty() {
            DesignError::UnknownMaterialModel {
                key: prefix.into(),
                model: unknown.clone(),
            }
        } else {
            DesignError::UnknownKey {
                key: join(prefix, unknown),
                known: MATERIAL_KEYS.join(", "),
            }
        });
    }
    let model = match given.as_slice() {
        [] => {
            return Err(DesignError::Missing {
                key: join(prefix, "yeoh"),
                what: "a material model: yeoh = [C10, C20, C30], neo_hookean = C10 or \
                       youngs_modulus = E (Pa)",
            })
        }
        ["neo_hookean"] => MaterialModel::NeoHookean {
            c10: req_number(t, prefix, "neo_hookean", "C10, Pa")?,
        },
        ["youngs_modulus"] => MaterialModel::LinearElastic {
            youngs_modulus: req_number(t, prefix, "youngs_modulus", "E, Pa")?,
        },
        [_yeoh] => {
            let key = join(prefix, "yeoh");
            let c = match t.get("yeoh") {
                Some(v @ Value::Array(_)) => number_array(v, &key, 1, 3)?,
                Some(v) => vec![as_number(v, &key)?],
                None => Vec::new(),
            };
            MaterialModel::Yeoh {
                c10: c.first().copied().unwrap_or(0.0),
                c20: c.get(1).copied().unwrap_or(0.0),
                c30: c.get(2).copied().unwrap_or(0.0),
            }
        }
        [first, second, ..] => {
            return Err(invalid(
                join(prefix, second),
                format!(
                    "conflicts with {}; give exactly one material model",
                    join(prefix, first)
                ),
            ))
        }
    };
    Ok(Material {
        model,
        poisson_ratio: req_number(t, prefix, "poisson_ratio", "Poisson's ratio in (-1, 0.5)")?,
        density: req_number(t, prefix, "density", "density, kg/m^3")?,
    })
}

fn parse_chamber(t: &Table, prefix: &str) -> Result<Chamber, DesignError> {
    let shape = match t.get("shape") {
        None => "sector",
        Some(Value::String(k)) if k == "sector" => "sector",
        Some(Value::String(k)) if k == "circular" => "circular",
        Some(Value::String(k)) => {
            return Err(invalid(
                join(prefix, "shape"),
                format!("`{k}` is not a chamber shape; use \"sector\" or \"circular\""),
            ))
        }
        Some(other) => {
            return Err(DesignError::WrongType {
                key: join(prefix, "shape"),
                expected: "a string (\"sector\" or \"circular\")",
                found: type_name(other),
            })
        }
    };
    let angle = req_number(t, prefix, "angle_deg", "angle about +z from +x, degrees")?.to_radians();
    if shape == "circular" {
        check_keys(t, prefix, CIRCULAR_CHAMBER_KEYS)?;
        let center_radius = req_number(
            t,
            prefix,
            "center_radius",
            "distance of the bore's centre from the axis, m",
        )?;
        let radius = req_number(t, prefix, "radius", "radius of the bore, m")?;
        positive(&join(prefix, "radius"), radius)?;
        if center_radius <= radius {
            return Err(invalid(
                join(prefix, "center_radius"),
                format!(
                    "{center_radius} m must exceed the bore's radius {radius} m: the bore must \
                     stay off the actuator's axis"
                ),
            ));
        }
        return Ok(Chamber::circular(angle, center_radius, radius));
    }
    check_keys(t, prefix, CHAMBER_KEYS)?;
    Ok(Chamber::sector(
        angle,
        req_number(t, prefix, "inner_radius", "inner radius of the sector, m")?,
        req_number(t, prefix, "outer_radius", "outer radius of the sector, m")?,
        req_number(
            t,
            prefix,
            "span_deg",
            "angular width of the sector, degrees",
        )?
        .to_radians(),
    ))
}

fn parse_mesh(t: &Table) -> Result<Mesh, DesignError> {
    check_keys(t, "mesh", MESH_KEYS)?;
    let d = Mesh::default();
    let size = opt_number(t, "mesh", "size")?.unwrap_or(d.size);
    let order = match t.get("order") {
        None => d.order,
        Some(Value::Integer(i)) if *i == 1 || *i == 2 => *i as u8,
        Some(Value::Integer(i)) => {
            return Err(invalid("mesh.order", format!("{i} must be 1 or 2")));
        }
        Some(other) => {
            return Err(DesignError::WrongType {
                key: "mesh.order".into(),
                expected: "an integer (1 or 2)",
                found: type_name(other),
            })
        }
    };
    let kind = match t.get("kind") {
        None => d.kind,
        Some(Value::String(k)) => MeshKind::from_name(k).ok_or_else(|| {
            invalid(
                "mesh.kind",
                format!("`{k}` is not a mesh kind; use \"tetrahedra\" or \"extruded\""),
            )
        })?,
        Some(other) => {
            return Err(DesignError::WrongType {
                key: "mesh.kind".into(),
                expected: "a string (\"tetrahedra\" or \"extruded\")",
                found: type_name(other),
            })
        }
    };
    let axial_size = opt_number(t, "mesh", "axial_size")?;
    Ok(Mesh {
        size,
        order,
        kind,
        axial_size,
        max_increment: opt_number(t, "mesh", "max_increment")?,
        min_increment: opt_number(t, "mesh", "min_increment")?,
    })
}
