//! Mesh + load case → CalculiX input deck (`job.inp`, Abaqus-style keywords).
//!
//! The model: the body, skin and cap element sets with their materials (Yeoh or neo-Hookean
//! with the compressibility D1 = 2/K₀ from the Poisson ratio, or linear elastic; the skin
//! orthotropic), density, the base clamped (all three displacements of the nodes at z = 0),
//! follower pressure (`*DLOAD`, `P1..P6` on element faces: it acts on the deformed surface) on
//! each chamber's walls, and gravity (`GRAV`). One or two `*STATIC, NLGEOM` steps:
//!
//! * with pressure and gravity: step 1 applies gravity alone, step 2 ramps the pressures with
//!   gravity held (so every output point has the full gravity);
//! * otherwise one step ramps whichever load there is.
//!
//! The increment is capped at [`StepOptions::max_increment`] of the ramp, and the iteration
//! controls are relaxed (`*CONTROLS`): the iterations converge linearly, not quadratically, on
//! these decks (CalculiX 2.20 adds only the symmetric part of the follower pressure's stiffness,
//! `e_c3d.f`; whether that is the whole reason was not established). `*NODE PRINT` (the `.dat`
//! table, for the path nodes) and `*NODE FILE` (the `.frd`, all nodes) write the displacements at
//! the ramp's [`StepOptions::load_fractions`] (`*TIME POINTS`): one solve gives several samples.

use std::fmt::Write as _;

use softkin_sim::{Design, Material, MaterialModel};

use crate::error::FeaError;
use crate::mesh::{FeMesh, ModelSets, Part};

/// One load case: the simulator's type (one for both engines). The deck applies its chamber
/// pressures and gravity; [`FeaLoad::check`] refuses tip loads, which it does not apply.
pub use softkin_sim::LoadCase;

/// What the FEA deck and its solver need of a [`LoadCase`]: its check against a design, the
/// load its output step ramps, its static steps and the load at a fraction of the ramp.
pub trait FeaLoad {
    /// Check the case against a design: one finite pressure per chamber, finite gravity, no
    /// tip load. `name` prefixes the field in errors (e.g. `case-0003`).
    fn check(&self, design: &Design, name: &str) -> Result<(), FeaError>;
    /// Which load the output step ramps.
    fn ramp(&self) -> Ramp;
    /// The static steps of its deck: 2 for pressure with gravity (gravity in full first, then
    /// the pressure ramp), else 1. The ramp is the last step.
    fn steps(&self) -> u32;
    /// The load at fraction `t` of the ramp: pressures × t with full gravity for a pressure
    /// ramp, gravity × t for a gravity-only case.
    fn at_fraction(&self, t: f64) -> LoadCase;
}

impl FeaLoad for LoadCase {
    fn check(&self, design: &Design, name: &str) -> Result<(), FeaError> {
        if self.pressure.len() != design.chambers.len() {
            return Err(FeaError::invalid(
                format!("{name}.pressure"),
                format!(
                    "{} pressures given; the design has {} chambers (give one pressure per \
                     chamber, Pa)",
                    self.pressure.len(),
                    design.chambers.len()
                ),
            ));
        }
        if let Some((i, p)) = self
            .pressure
            .iter()
            .enumerate()
            .find(|(_, p)| !p.is_finite())
        {
            return Err(FeaError::invalid(
                format!("{name}.pressure[{i}]"),
                format!("{p} is not a finite number"),
            ));
        }
        if let Some((i, g)) = self
            .gravity
            .iter()
            .enumerate()
            .find(|(_, g)| !g.is_finite())
        {
            return Err(FeaError::invalid(
                format!("{name}.gravity[{i}]"),
                format!("{g} is not a finite number"),
            ));
        }
        if self.has_tip_load() {
            let field = if self.tip_force.iter().any(|&f| f != 0.0) {
                "tip_force"
            } else {
                "tip_moment"
            };
            return Err(FeaError::invalid(
                format!("{name}.{field}"),
                "the FEA deck applies chamber pressures and gravity only; solve tip loads with \
                 the built-in simulator (softkin simulate --tip-force/--tip-moment)",
            ));
        }
        Ok(())
    }

    fn ramp(&self) -> Ramp {
        if self.has_pressure() || !self.has_gravity() {
            Ramp::Pressure
        } else {
            Ramp::Gravity
        }
    }

    fn steps(&self) -> u32 {
        if self.has_pressure() && self.has_gravity() {
            2
        } else {
            1
        }
    }

    fn at_fraction(&self, t: f64) -> LoadCase {
        match self.ramp() {
            Ramp::Pressure => LoadCase {
                pressure: self.pressure.iter().map(|p| p * t).collect(),
                ..self.clone()
            },
            Ramp::Gravity => LoadCase {
                gravity: self.gravity.map(|g| g * t),
                ..self.clone()
            },
        }
    }
}

/// Which load the output step ramps from 0 to 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ramp {
    /// The pressures ramp (gravity, if any, is applied in full in a step before).
    Pressure,
    /// Gravity ramps (no pressure in the case).
    Gravity,
}

/// Settings of the static step(s).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepOptions {
    /// Fractions of the ramp at which results are written (`*TIME POINTS`), increasing, in
    /// (0, 1]; 1 is always added. Default `[0.25, 0.5, 0.75, 1.0]`.
    pub load_fractions: Vec<f64>,
    /// Largest increment, as a fraction of the ramp, in (0, 1]. Default 0.1.
    pub max_increment: f64,
    /// Smallest increment before CalculiX gives up (the limit-point detector), in
    /// (0, `max_increment`]. Default 1e-3.
    pub min_increment: f64,
}

impl Default for StepOptions {
    fn default() -> Self {
        StepOptions {
            load_fractions: vec![0.25, 0.5, 0.75, 1.0],
            max_increment: 0.1,
            min_increment: 1e-3,
        }
    }
}

impl StepOptions {
    /// The default stall limit of a ccx run with these increments `[s]`: 30 min for the
    /// default largest increment of 0.1 of the load, in proportion to the largest increment
    /// (an increment of twice the load takes about twice the Newton iterations, and so does a
    /// cut back from it), at least 10 min.
    ///
    /// ```
    /// let s = softkin_fea::StepOptions::default();
    /// assert_eq!(s.default_stall_s(), 1800.0);
    /// let fine = softkin_fea::StepOptions { max_increment: 0.01, ..s };
    /// assert_eq!(fine.default_stall_s(), 600.0);
    /// ```
    pub fn default_stall_s(&self) -> f64 {
        (1800.0 * self.max_increment / 0.1).max(600.0)
    }

    /// The defaults with the load increments a design's `[mesh]` names
    /// (`max_increment`, `min_increment`; the smallest kept at most the largest).
    ///
    /// ```
    /// let mut d = softkin_sim::thick_walls_design();
    /// d.mesh.max_increment = Some(0.025);
    /// let s = softkin_fea::StepOptions::from_design(&d);
    /// assert_eq!((s.max_increment, s.min_increment), (0.025, 1e-3));
    /// assert_eq!(softkin_fea::StepOptions::from_design(&softkin_sim::default_design()).min_increment, 1e-4);
    /// ```
    pub fn from_design(design: &softkin_sim::Design) -> StepOptions {
        let mut s = StepOptions::default();
        if let Some(m) = design.mesh.max_increment {
            s.max_increment = m;
            s.min_increment = s.min_increment.min(m);
        }
        if let Some(m) = design.mesh.min_increment {
            s.min_increment = m;
        }
        s
    }

    /// Check the settings (see the field docs for the ranges).
    pub fn check(&self) -> Result<(), FeaError> {
        let mut prev = 0.0;
        for (i, &t) in self.load_fractions.iter().enumerate() {
            if !(t.is_finite() && t > prev && t <= 1.0) {
                return Err(FeaError::invalid(
                    format!("load_fractions[{i}]"),
                    format!("{t} must be in (0, 1] and greater than the one before"),
                ));
            }
            prev = t;
        }
        if !(self.max_increment > 0.0 && self.max_increment <= 1.0) {
            return Err(FeaError::invalid(
                "max_increment",
                format!("{} must be in (0, 1]", self.max_increment),
            ));
        }
        if !(self.min_increment > 0.0 && self.min_increment <= self.max_increment) {
            return Err(FeaError::invalid(
                "min_increment",
                format!(
                    "{} must be in (0, max_increment = {}]",
                    self.min_increment, self.max_increment
                ),
            ));
        }
        Ok(())
    }

    /// The output fractions with 1 appended if missing.
    pub fn fractions(&self) -> Vec<f64> {
        let mut f = self.load_fractions.clone();
        if f.last().is_none_or(|&t| t < 1.0) {
            f.push(1.0);
        }
        f
    }
}

/// Compressibility D1 = 2/K₀ `[1/Pa]` of a hyperelastic material from its small-strain shear
/// modulus μ₀ = 2·C10 and Poisson ratio ν: K₀ = 2μ₀(1 + ν)/(3(1 − 2ν)). Always finite and
/// positive for ν < 0.5 (CalculiX would read D1 = 0 as ν = 0.475).
///
/// ```
/// // Ecoflex-like: C10 = 19 kPa, ν = 0.49 → K₀ = 1.887 MPa, D1 = 1.06e-6 /Pa.
/// let d1 = softkin_fea::compressibility_d1(19e3, 0.49);
/// assert!((d1 - 2.0 / (2.0 * 38e3 * 1.49 / (3.0 * 0.02))).abs() < 1e-15);
/// ```
pub fn compressibility_d1(c10: f64, poisson_ratio: f64) -> f64 {
    let mu = 2.0 * c10;
    let k = 2.0 * mu * (1.0 + poisson_ratio) / (3.0 * (1.0 - 2.0 * poisson_ratio));
    2.0 / k
}

/// A number as the deck writes it: 13 significant digits, exponent form.
fn num(x: f64) -> String {
    format!("{x:.12e}")
}

/// `*MATERIAL` `name`: the hyperelastic or elastic law of `m` and its density.
fn write_material(w: &mut String, name: &str, m: &Material) {
    let _ = writeln!(w, "*MATERIAL, NAME={name}");
    match m.model {
        MaterialModel::Yeoh { c10, c20, c30 } => {
            let d1 = compressibility_d1(c10, m.poisson_ratio);
            // D2 and D3 (the (J − 1)⁴ and (J − 1)⁶ terms of the volumetric energy) must not be
            // 0: CalculiX replaces a 0 by a default of ~1e-11 /Pa, a volumetric stiffness of
            // 1e11 Pa that blows up the first Newton iteration of any large deformation. 1 /Pa
            // makes them negligible: the material is Yeoh with the D1 compressibility only.
            let _ = writeln!(w, "*HYPERELASTIC, YEOH");
            let _ = writeln!(
                w,
                "{}, {}, {}, {}, 1., 1.",
                num(c10),
                num(c20),
                num(c30),
                num(d1)
            );
        }
        MaterialModel::NeoHookean { c10 } => {
            let d1 = compressibility_d1(c10, m.poisson_ratio);
            let _ = writeln!(w, "*HYPERELASTIC, NEO HOOKE");
            let _ = writeln!(w, "{}, {}", num(c10), num(d1));
        }
        MaterialModel::LinearElastic { youngs_modulus } => {
            let _ = writeln!(w, "*ELASTIC");
            let _ = writeln!(w, "{}, {}", num(youngs_modulus), num(m.poisson_ratio));
        }
    }
    let _ = writeln!(w, "*DENSITY");
    let _ = writeln!(w, "{}", num(m.density));
}

/// The hoop-reinforced skin: an orthotropic linear-elastic layer (St Venant–Kirchhoff under
/// NLGEOM) in a cylindrical system about the z axis (CalculiX: local 1 radial, 2 tangential,
/// 3 axial). Radially and axially it is the body's small-strain modulus E with Poisson ratio
/// 0.45; around the circumference the fibres' `hoop_modulus` E_θ. The Poisson ratios out of the
/// stiff direction are scaled by E/E_θ so that the compliance matrix stays symmetric and
/// positive definite (ν_θr = ν_θz = 0.45); the shear moduli are the body's E/(2(1 + 0.45)).
fn write_skin(w: &mut String, body: &Material, r: &softkin_sim::Reinforcement) {
    const NU: f64 = 0.45;
    let e = body.youngs_modulus();
    let et = r.hoop_modulus;
    let g = e / (2.0 * (1.0 + NU));
    let _ = writeln!(w, "*MATERIAL, NAME=MSKIN");
    let _ = writeln!(w, "*ELASTIC, TYPE=ENGINEERING CONSTANTS");
    // E1 (r), E2 (θ), E3 (z), ν12 (rθ), ν13 (rz), ν23 (θz), G12, G13 / G23.
    let _ = writeln!(
        w,
        "{}, {}, {}, {}, {}, {}, {}, {}",
        num(e),
        num(et),
        num(e),
        num(NU * e / et),
        num(NU),
        num(NU),
        num(g),
        num(g)
    );
    let _ = writeln!(w, "{}", num(g));
    let _ = writeln!(w, "*DENSITY");
    let _ = writeln!(w, "{}", num(body.density));
    let _ = writeln!(w, "*ORIENTATION, NAME=OCYL, SYSTEM=CYLINDRICAL");
    let _ = writeln!(w, "0., 0., 0., 0., 0., 1.");
    let _ = writeln!(
        w,
        "*SOLID SECTION, ELSET=SKIN, MATERIAL=MSKIN, ORIENTATION=OCYL"
    );
}

/// Ids comma-separated, 16 a line (the body of a `*NSET`).
fn write_id_list(w: &mut String, ids: impl Iterator<Item = u32>) {
    let mut n = 0;
    for id in ids {
        let _ = write!(w, "{}{id}", if n % 16 == 0 { "" } else { ", " });
        n += 1;
        if n % 16 == 0 {
            w.push('\n');
        }
    }
    if n % 16 != 0 {
        w.push('\n');
    }
}

/// Node set name of surface path `k` in the deck.
pub fn path_set_name(k: usize) -> String {
    format!("PATH{k}")
}

/// Write the CalculiX deck of a load case (see the module docs).
///
/// Errors if the case does not fit the design or the options are out of range.
pub fn write_deck(
    design: &Design,
    mesh: &FeMesh,
    sets: &ModelSets,
    case: &LoadCase,
    opts: &StepOptions,
) -> Result<String, FeaError> {
    case.check(design, "case")?;
    opts.check()?;
    let mut w = String::with_capacity(64 * (mesh.node_count() + mesh.element_count()));
    let _ = writeln!(w, "*HEADING");
    let _ = writeln!(w, "softkin-fea: {}", design.name.replace(['\n', '*'], " "));
    write_nodes(&mut w, mesh);
    write_elements(&mut w, mesh);
    write_node_sets(&mut w, mesh, sets);
    write_sections(&mut w, design, mesh)?;
    let _ = writeln!(w, "*BOUNDARY");
    let _ = writeln!(w, "BASE, 1, 3");
    write_time_points(&mut w, &opts.fractions());
    write_steps(&mut w, mesh, sets, case, opts);
    Ok(w)
}

/// `*NODE`: every node's id and coordinates `[m]`.
fn write_nodes(w: &mut String, mesh: &FeMesh) {
    let _ = writeln!(w, "*NODE");
    for (id, x) in mesh.node_ids.iter().zip(&mesh.coordinates) {
        let _ = writeln!(w, "{id}, {}, {}, {}", num(x[0]), num(x[1]), num(x[2]));
    }
}

/// `*ELEMENT`: one block per part present (body, skin, cap), the element set named after it.
fn write_elements(w: &mut String, mesh: &FeMesh) {
    for (part, set) in [
        (Part::Body, "BODY"),
        (Part::Skin, "SKIN"),
        (Part::Cap, "CAP"),
    ] {
        if !mesh.parts.contains(&part) {
            continue;
        }
        let _ = writeln!(
            w,
            "*ELEMENT, TYPE={}, ELSET={set}",
            mesh.element_type.name()
        );
        for (e, conn) in mesh.connectivity.iter().enumerate() {
            if mesh.parts[e] != part {
                continue;
            }
            // At most 16 entries a line (CalculiX): a 20-node element continues on a second
            // line after a trailing comma.
            let _ = write!(w, "{}", mesh.element_ids[e]);
            for (k, &n) in conn.iter().enumerate() {
                let sep = if k == 15 { ",\n" } else { ", " };
                let _ = write!(w, "{sep}{}", mesh.node_ids[n]);
            }
            w.push('\n');
        }
    }
}

/// `*NSET`: the clamped base and one set per surface path.
fn write_node_sets(w: &mut String, mesh: &FeMesh, sets: &ModelSets) {
    let _ = writeln!(w, "*NSET, NSET=BASE");
    write_id_list(w, sets.base.iter().map(|&i| mesh.node_ids[i]));
    for (k, path) in sets.paths.iter().enumerate() {
        let _ = writeln!(w, "*NSET, NSET={}", path_set_name(k));
        write_id_list(w, path.iter().map(|&i| mesh.node_ids[i]));
    }
}

/// The materials and `*SOLID SECTION`s of the body, the skin and the cap (those the mesh has).
///
/// Errors if the mesh has a skin but the design no reinforcement.
fn write_sections(w: &mut String, design: &Design, mesh: &FeMesh) -> Result<(), FeaError> {
    write_material(w, "MBODY", &design.body);
    let _ = writeln!(w, "*SOLID SECTION, ELSET=BODY, MATERIAL=MBODY");
    if mesh.parts.contains(&Part::Skin) {
        let reinforcement = design.reinforcement.ok_or_else(|| {
            FeaError::Mesh("the mesh has a SKIN set but the design no [reinforcement]".into())
        })?;
        write_skin(w, &design.body, &reinforcement);
    }
    if mesh.parts.contains(&Part::Cap) {
        let cap = design.cap.as_ref().unwrap_or(&design.body);
        write_material(w, "MCAP", cap);
        let _ = writeln!(w, "*SOLID SECTION, ELSET=CAP, MATERIAL=MCAP");
    }
    Ok(())
}

/// `*TIME POINTS, NAME=OUT`: the output load fractions, 8 a line.
fn write_time_points(w: &mut String, fractions: &[f64]) {
    let _ = writeln!(w, "*TIME POINTS, NAME=OUT");
    for chunk in fractions.chunks(8) {
        let line: Vec<String> = chunk.iter().map(|&t| format!("{t:?}")).collect();
        let _ = writeln!(w, "{}", line.join(", "));
    }
}

/// The `*STEP`s (see the module docs): gravity alone first when the pressure ramps under
/// gravity, then the output step that ramps the load and writes the results.
fn write_steps(
    w: &mut String,
    mesh: &FeMesh,
    sets: &ModelSets,
    case: &LoadCase,
    opts: &StepOptions,
) {
    let mut loaded_sets = vec!["BODY"];
    if mesh.parts.contains(&Part::Skin) {
        loaded_sets.push("SKIN");
    }
    if mesh.parts.contains(&Part::Cap) {
        loaded_sets.push("CAP");
    }
    let ramp = case.ramp();
    if ramp == Ramp::Pressure && case.has_gravity() {
        let _ = writeln!(w, "** step 1: gravity alone");
        write_step_start(w, opts);
        write_gravity(w, case.gravity, &loaded_sets);
        let _ = writeln!(w, "*END STEP");
    }
    let _ = writeln!(
        w,
        "** output step: the {} ramps",
        match ramp {
            Ramp::Pressure => "pressure",
            Ramp::Gravity => "gravity",
        }
    );
    write_step_start(w, opts);
    if ramp == Ramp::Gravity {
        write_gravity(w, case.gravity, &loaded_sets);
    }
    if case.has_pressure() {
        write_pressures(w, mesh, sets, &case.pressure);
    }
    for k in 0..sets.paths.len() {
        let _ = writeln!(w, "*NODE PRINT, NSET={}, TIME POINTS=OUT", path_set_name(k));
        let _ = writeln!(w, "U");
    }
    let _ = writeln!(w, "*NODE FILE, TIME POINTS=OUT");
    let _ = writeln!(w, "U");
    let _ = writeln!(w, "*END STEP");
}

/// `*STEP, NLGEOM` with its `*STATIC` increment limits and the relaxed `*CONTROLS`.
fn write_step_start(w: &mut String, opts: &StepOptions) {
    let _ = writeln!(w, "*STEP, NLGEOM, INC=1000");
    let _ = writeln!(w, "*STATIC");
    let _ = writeln!(
        w,
        "{}, 1.0, {}, {}",
        num(opts.max_increment),
        num(opts.min_increment),
        num(opts.max_increment)
    );
    // Linear (not quadratic) convergence: allow more iterations before the logarithmic
    // divergence check and in all, and accept a looser correction ratio.
    let _ = writeln!(w, "*CONTROLS, PARAMETERS=TIME INCREMENTATION");
    let _ = writeln!(w, "8, 20, 9, 40, 16, 6, , 10");
    let _ = writeln!(w, "*CONTROLS, PARAMETERS=FIELD");
    let _ = writeln!(w, "0.005, 0.02, , , 0.02");
}

/// `*DLOAD … GRAV`: gravity `g` `[m/s²]` (magnitude and direction) on every element set.
fn write_gravity(w: &mut String, g: [f64; 3], sets: &[&str]) {
    let mag = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    let _ = writeln!(w, "*DLOAD");
    for set in sets {
        let _ = writeln!(
            w,
            "{set}, GRAV, {}, {}, {}, {}",
            num(mag),
            num(g[0] / mag),
            num(g[1] / mag),
            num(g[2] / mag)
        );
    }
}

/// `*DLOAD … Pn`: follower pressure `[Pa]` on the wall faces of every pressurised chamber.
fn write_pressures(w: &mut String, mesh: &FeMesh, sets: &ModelSets, pressure: &[f64]) {
    let _ = writeln!(w, "*DLOAD");
    for (faces, &p) in sets.chamber_faces.iter().zip(pressure) {
        if p == 0.0 {
            continue;
        }
        for &(e, f) in faces {
            let _ = writeln!(w, "{}, P{}, {}", mesh.element_ids[e], f + 1, num(p));
        }
    }
}
