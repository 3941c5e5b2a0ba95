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

mod hash;
mod read;
mod validate;
mod write;

pub use hash::fnv1a64;
pub(crate) use read::{check_keys, opt_number, opt_table, parse_name_or, type_name};
pub use validate::{PLAUSIBLE_DENSITY, PLAUSIBLE_FACTOR, PLAUSIBLE_MODULUS};

use std::f64::consts::PI;

use thiserror::Error;

/// The default design file, `designs/bending-actuator.toml`, as text.
pub const DEFAULT_DESIGN_TOML: &str = include_str!("../../../../designs/bending-actuator.toml");

/// The FEA reference dataset of the built-in design, `data/fea/bending-actuator.json`: a
/// CalculiX campaign over its working range (`softkin fea collect` output, with the solves held
/// out of the calibration in `source.holdout`; the command, mesh and solver versions are in
/// `data/fea/README.md` and the dataset's `source`), embedded so that an installed `softkin` has
/// it without CalculiX. The built-in design's `[calibration]` was fitted to it.
pub const DEFAULT_FEA_DATASET_JSON: &str =
    include_str!("../../../../data/fea/bending-actuator.json");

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

/// The thick-walled actuator, `designs/thick-walls.toml`, as text: the segment of the built-in robot ([`crate::default_robot`]).
pub const THICK_WALLS_TOML: &str = include_str!("../../../../designs/thick-walls.toml");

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
}

/// Smallest angle between two directions `[rad]`, in [0, π].
fn angle_distance(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * PI);
    d.min(2.0 * PI - d)
}
