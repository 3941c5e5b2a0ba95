//! Design → gmsh geometry script (`.geo`, OpenCASCADE kernel).
//!
//! The script builds the body as a cylinder (or cone frustum) from z = 0 to the cap, minus one
//! prismatic chamber per design chamber (an annular sector between its inner and outer radius,
//! from `base_length` to `length − cap_length`), plus the cap volume, and fragments the lot with
//! one straight line per surface path on the outer surface (DESIGN.md path angles: 180°, 300°,
//! 60° for three paths) so that mesh nodes lie exactly on the paths. Body and cap share their
//! interface (conformal mesh). The geometry is written in millimetres and scaled to metres on
//! output (`Mesh.ScalingFactor = 0.001`): the mesh file is in SI units like everything else.

use std::fmt::Write as _;

use softkin_sim::Design;

use crate::error::FeaError;

/// Names of the physical volumes (and of the element sets in the mesh and the deck).
pub const BODY_SET: &str = "BODY";
/// Element set of the tip cap.
pub const CAP_SET: &str = "CAP";

/// What gmsh is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSettings {
    /// Largest element size `[m]`, > 0 (the design's `mesh.size` by default).
    pub size: f64,
    /// Element order: 1 (C3D4, locks in bending: for checks only) or 2 (C3D10, the default).
    pub order: u8,
    /// Number of surface paths k ≥ 3, at the angles of [`softkin_sim::path_angle`].
    pub paths: usize,
}

impl MeshSettings {
    /// The design's own mesh settings with `paths` surface paths.
    pub fn from_design(design: &Design, paths: usize) -> MeshSettings {
        MeshSettings {
            size: design.mesh.size,
            order: design.mesh.order,
            paths,
        }
    }

    /// Check the settings against the design: size positive and not absurdly small (at most
    /// 10 000 elements along the length), order 1 or 2, at least 3 paths.
    pub fn check(&self, design: &Design) -> Result<(), FeaError> {
        if !(self.size.is_finite() && self.size > 0.0) {
            return Err(FeaError::invalid(
                "mesh.size",
                format!("{} m must be a positive number", self.size),
            ));
        }
        if design.length / self.size > 1.0e4 {
            return Err(FeaError::invalid(
                "mesh.size",
                format!(
                    "{} m gives more than 10 000 elements along the {} m length; choose a size of \
                     at least {:e} m",
                    self.size,
                    design.length,
                    design.length * 1e-4
                ),
            ));
        }
        if !(self.order == 1 || self.order == 2) {
            return Err(FeaError::invalid(
                "mesh.order",
                format!("{} must be 1 or 2", self.order),
            ));
        }
        if self.paths < 3 {
            return Err(FeaError::invalid(
                "paths",
                format!("{} surface paths given; at least 3 are needed", self.paths),
            ));
        }
        Ok(())
    }
}

/// Check that a design can be meshed: it must be valid, and chambers must be closed (solid
/// material before and after them: `base_length > 0` and `cap_length > 0`).
pub fn check_design(design: &Design) -> Result<(), FeaError> {
    design.validate().map_err(|e| FeaError::Design {
        field: e.key().unwrap_or("design").to_owned(),
        message: e.to_string(),
    })?;
    if !design.chambers.is_empty() {
        if design.base_length <= 0.0 {
            return Err(FeaError::Design {
                field: "base_length".into(),
                message: "must be > 0 for a design with chambers: the chambers would be open at \
                          the base and could hold no pressure"
                    .into(),
            });
        }
        if design.cap_length <= 0.0 {
            return Err(FeaError::Design {
                field: "cap_length".into(),
                message: "must be > 0 for a design with chambers: the chambers would be open at \
                          the tip and could hold no pressure"
                    .into(),
            });
        }
    }
    Ok(())
}

/// Millimetres, rounded to 1e-9 mm (so that 0.09 m prints as 90.0, not 90.00000000000001).
fn mm(x: f64) -> String {
    let v = (x * 1e12).round() / 1e9;
    format!("{:?}", if v == 0.0 { 0.0 } else { v })
}

/// The gmsh `.geo` script for a design (see the module docs). Run it with
/// `gmsh -3 -order N mesh.geo -format inp -o mesh.inp`.
///
/// ```
/// let d = softkin_sim::default_design();
/// let geo = softkin_fea::geometry_script(&d, &softkin_fea::MeshSettings::from_design(&d, 3))?;
/// assert!(geo.contains("SetFactory(\"OpenCASCADE\")"));
/// assert!(geo.contains("Physical Volume(\"BODY\")"));
/// # Ok::<(), softkin_fea::FeaError>(())
/// ```
pub fn geometry_script(design: &Design, settings: &MeshSettings) -> Result<String, FeaError> {
    check_design(design)?;
    settings.check(design)?;
    let mut g = String::new();
    let w = &mut g;
    let l = design.length;
    let z_cap = design.length - design.cap_length;
    let (zb, zc) = design.chambered_range();
    let r_base = design.outer_radius_base;
    let r_cap = design.outer_radius_at(z_cap);
    let r_tip = design.outer_radius_tip;
    let r_max = r_base.max(r_tip);
    let _ = writeln!(
        w,
        "// softkin-fea: {} (lengths in mm)",
        design.name.replace('\n', " ")
    );
    let _ = writeln!(w, "SetFactory(\"OpenCASCADE\");");
    let _ = writeln!(w, "Mesh.CharacteristicLengthMax = {};", mm(settings.size));
    let _ = writeln!(w, "Mesh.ElementOrder = {};", settings.order);
    let _ = writeln!(w, "Mesh.HighOrderOptimize = 2;");
    let _ = writeln!(w, "Mesh.Algorithm3D = 10;");
    let _ = writeln!(w, "Mesh.SaveAll = 0;");
    let _ = writeln!(w, "Mesh.ScalingFactor = 0.001;");
    // Body from z = 0 to the cap (or the tip).
    let body_solid = |w: &mut String, tag: u32, z0: f64, h: f64, r0: f64, r1: f64| {
        if r0 == r1 {
            let _ = writeln!(
                w,
                "Cylinder({tag}) = {{0, 0, {}, 0, 0, {}, {}}};",
                mm(z0),
                mm(h),
                mm(r0)
            );
        } else {
            let _ = writeln!(
                w,
                "Cone({tag}) = {{0, 0, {}, 0, 0, {}, {}, {}}};",
                mm(z0),
                mm(h),
                mm(r0),
                mm(r1)
            );
        }
    };
    body_solid(w, 1, 0.0, z_cap, r_base, r_cap);
    let has_cap = design.cap_length > 0.0;
    if has_cap {
        body_solid(w, 2, z_cap, design.cap_length, r_cap, r_tip);
    }
    let mut cavities = Vec::new();
    for (i, c) in design.chambers.iter().enumerate() {
        let t = 100 + 10 * i as u32;
        let _ = writeln!(w, "// chamber {i}");
        let sector = |w: &mut String, tag: u32, r: f64| {
            let _ = writeln!(
                w,
                "Cylinder({tag}) = {{0, 0, {}, 0, 0, {}, {}, {:?}}};",
                mm(zb),
                mm(zc - zb),
                mm(r),
                c.span
            );
        };
        sector(w, t, c.outer_radius);
        let cavity = if c.inner_radius > 0.0 {
            sector(w, t + 1, c.inner_radius);
            let _ = writeln!(
                w,
                "BooleanDifference({}) = {{ Volume{{{t}}}; Delete; }}{{ Volume{{{}}}; Delete; }};",
                t + 2,
                t + 1
            );
            t + 2
        } else {
            t
        };
        let _ = writeln!(
            w,
            "Rotate {{{{0, 0, 1}}, {{0, 0, 0}}, {:?}}} {{ Volume{{{cavity}}}; }}",
            c.angle - 0.5 * c.span
        );
        cavities.push(cavity.to_string());
    }
    let body = if cavities.is_empty() {
        1
    } else {
        let _ = writeln!(
            w,
            "BooleanDifference(10) = {{ Volume{{1}}; Delete; }}{{ Volume{{{}}}; Delete; }};",
            cavities.join(", ")
        );
        10
    };
    let _ = writeln!(w, "// surface paths, base to tip");
    let mut lines = Vec::new();
    for k in 0..settings.paths {
        let phi = softkin_sim::path_angle(k, settings.paths);
        let (s, c) = phi.sin_cos();
        let p = 1000 + 2 * k as u32;
        let _ = writeln!(
            w,
            "Point({p}) = {{{}, {}, 0}};",
            mm(r_base * c),
            mm(r_base * s)
        );
        let _ = writeln!(
            w,
            "Point({}) = {{{}, {}, {}}};",
            p + 1,
            mm(r_tip * c),
            mm(r_tip * s),
            mm(l)
        );
        let _ = writeln!(w, "Line({}) = {{{p}, {}}};", 1000 + k, p + 1);
        lines.push((1000 + k).to_string());
    }
    let volumes = if has_cap {
        format!("{body}, 2")
    } else {
        body.to_string()
    };
    let _ = writeln!(
        w,
        "BooleanFragments{{ Volume{{{volumes}}}; Delete; }}{{ Curve{{{}}}; Delete; }}",
        lines.join(", ")
    );
    // Select the volumes by bounding box: the body lies in z ∈ [0, z_cap], the cap above.
    let e = mm(1e-3 * l);
    let big = mm(1.01 * r_max + 1e-3 * l);
    let _ = writeln!(
        w,
        "body() = Volume In BoundingBox{{-{big}, -{big}, -{e}, {big}, {big}, {}}};",
        mm(z_cap + 1e-3 * l)
    );
    let _ = writeln!(w, "Physical Volume(\"{BODY_SET}\") = body();");
    if has_cap {
        let _ = writeln!(
            w,
            "cap() = Volume In BoundingBox{{-{big}, -{big}, {}, {big}, {big}, {}}};",
            mm(z_cap - 1e-3 * l),
            mm(l + 1e-3 * l)
        );
        let _ = writeln!(w, "Physical Volume(\"{CAP_SET}\") = cap();");
    }
    Ok(g)
}
