//! Range and consistency checks of a design: every error names the key.

use std::f64::consts::PI;

use super::{
    angle_distance, invalid, Calibration, ChamberShape, Design, DesignError, Material,
    MaterialModel, Reinforcement, WorkingRange,
};

impl Design {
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
}

pub(super) fn finite(key: &str, v: f64) -> Result<f64, DesignError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(DesignError::NotFinite {
            key: key.into(),
            value: v,
        })
    }
}

pub(super) fn positive(key: &str, v: f64) -> Result<f64, DesignError> {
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
