//! Design → gmsh geometry script (`.geo`).
//!
//! Two mesh kinds (the design's `mesh.kind`): free tetrahedra of the solid (below), and an
//! extruded hexahedral mesh of the cross-section (`extruded_script`: a polar grid of
//! structured patches, extruded in layers with the built-in kernel).
//!
//! For tetrahedra (OpenCASCADE kernel) the script builds the body as a cylinder (or cone
//! frustum) from z = 0 to the cap, minus one prismatic chamber per design chamber (an annular sector between its inner and outer radius,
//! from `base_length` to `length − cap_length`), plus the cap volume, and fragments the lot with
//! one straight line per surface path on the outer surface (the path angles of
//! `docs/architecture.md`: 180°, 300°, 60° for three paths) so that mesh nodes lie exactly on the
//! paths. Body and cap share their interface (conformal mesh). The geometry is written in
//! millimetres and scaled to metres on output (`Mesh.ScalingFactor = 0.001`): the mesh file is in
//! SI units like everything else.

use std::fmt::Write as _;

use softkin_sim::{Design, MeshKind};

use crate::error::FeaError;

/// Names of the physical volumes (and of the element sets in the mesh and the deck).
pub const BODY_SET: &str = "BODY";
/// Element set of the tip cap.
pub const CAP_SET: &str = "CAP";
/// Element set of the hoop-reinforced skin (extruded meshes of designs with `[reinforcement]`).
pub const SKIN_SET: &str = "SKIN";

/// What gmsh is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSettings {
    /// Largest element size `[m]`, > 0 (the design's `mesh.size` by default).
    pub size: f64,
    /// Element order: 1 (C3D4 / C3D8I; C3D4 locks in bending: for checks only) or 2 (C3D10 /
    /// C3D20R, the default).
    pub order: u8,
    /// Number of surface paths k ≥ 3, at the angles of [`softkin_sim::path_angle`].
    pub paths: usize,
    /// Tetrahedra or an extruded hexahedral mesh (the design's `mesh.kind`).
    pub kind: MeshKind,
    /// Layer thickness along the axis of an extruded mesh `[m]`, > 0 (unused for tetrahedra).
    pub axial_size: f64,
}

/// The most elements a mesh may have, estimated from the actuator's envelope before meshing
/// (a C10 tetrahedral model of this size needs tens of GB in ccx's solver).
pub const MAX_ELEMENTS: f64 = 2.0e6;

impl MeshSettings {
    /// The design's own mesh settings with `paths` surface paths.
    pub fn from_design(design: &Design, paths: usize) -> MeshSettings {
        MeshSettings {
            size: design.mesh.size,
            order: design.mesh.order,
            paths,
            kind: design.mesh.kind,
            axial_size: design.mesh.axial_size(),
        }
    }

    /// Check the settings against the design: size positive, not absurdly small (at most
    /// 10 000 elements along the length, at most 2·10⁶ in the actuator's envelope)
    /// nor larger than the actuator's diameter, order 1 or 2, at least 3 paths.
    pub fn check(&self, design: &Design) -> Result<(), FeaError> {
        self.check_size(design)?;
        if !(self.order == 1 || self.order == 2) {
            return Err(FeaError::invalid(
                "mesh.order",
                format!("{} must be 1 or 2", self.order),
            ));
        }
        self.check_kind(design)?;
        if self.paths < 3 {
            return Err(FeaError::invalid(
                "paths",
                format!("{} surface paths given; at least 3 are needed", self.paths),
            ));
        }
        Ok(())
    }

    /// The element size: positive, at most 10 000 elements along the length and
    /// [`MAX_ELEMENTS`] in the envelope, not larger than the actuator's diameter.
    fn check_size(&self, design: &Design) -> Result<(), FeaError> {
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
        // The element count, bounded above by the actuator's envelope (a cylinder of its
        // largest radius): cut into tetrahedra of the size (about 6 per cube of side size), or
        // for an extruded mesh into triangles of the size (2 per square) times its layers.
        let radius = design.outer_radius_base.max(design.outer_radius_tip);
        let area = std::f64::consts::PI * radius * radius;
        let (elements, smallest) = match self.kind {
            MeshKind::Extruded => {
                // A bad layer thickness is refused below, by its own name.
                let layers = if self.axial_size.is_finite() && self.axial_size > 0.0 {
                    (design.length / self.axial_size).max(1.0)
                } else {
                    1.0
                };
                let e = 2.0 * area / self.size.powi(2) * layers;
                (e, (2.0 * area * layers / MAX_ELEMENTS).sqrt())
            }
            MeshKind::Tetrahedra => {
                let e = 6.0 * area * design.length / self.size.powi(3);
                (e, (6.0 * area * design.length / MAX_ELEMENTS).cbrt())
            }
        };
        if elements > MAX_ELEMENTS {
            return Err(FeaError::invalid(
                "mesh.size",
                format!(
                    "{} m gives about {elements:.1e} elements, beyond the {MAX_ELEMENTS:.0e} that \
                     fit in a machine's memory; choose a size of at least {smallest:.2e} m (a \
                     length in mm given as m? 8mm is written 0.008 or 8mm)",
                    self.size
                ),
            ));
        }
        // Elements wider than the actuator resolve nothing of its cross-section (gmsh would
        // mesh it anyway, with the geometry's own points as the only nodes).
        let diameter = 2.0 * design.outer_radius_base.max(design.outer_radius_tip);
        if self.size > diameter {
            return Err(FeaError::invalid(
                "mesh.size",
                format!(
                    "{} m is larger than the actuator's diameter {diameter} m, so no element \
                     would resolve its walls; give at most {diameter} m (the default is {} m)",
                    self.size, design.mesh.size
                ),
            ));
        }
        Ok(())
    }

    /// What the mesh kind needs of the design: an extruded mesh a valid layer thickness, a
    /// prismatic actuator and chambers of one shape off the axis; a reinforcement an extruded mesh.
    fn check_kind(&self, design: &Design) -> Result<(), FeaError> {
        if self.kind == MeshKind::Extruded
            && !(self.axial_size.is_finite()
                && self.axial_size > 0.0
                && design.length / self.axial_size <= 1.0e4)
        {
            return Err(FeaError::invalid(
                "mesh.axial_size",
                format!(
                    "{} m must be positive and give at most 10 000 layers along the {} m length",
                    self.axial_size, design.length
                ),
            ));
        }
        if self.kind == MeshKind::Tetrahedra && design.reinforcement.is_some() {
            return Err(FeaError::invalid(
                "mesh.kind",
                "a design with [reinforcement] needs kind = \"extruded\": the skin is a layer of \
                 the extruded cross-section",
            ));
        }
        if self.kind == MeshKind::Extruded && design.is_conical() {
            return Err(FeaError::invalid(
                "mesh.kind",
                "an extruded mesh needs a prismatic actuator (one outer_radius); mesh a conical \
                 one with kind = \"tetrahedra\"",
            ));
        }
        if self.kind == MeshKind::Extruded
            && design.chambers.iter().any(|c| c.is_circular())
            && !design.chambers.iter().all(|c| c.is_circular())
        {
            return Err(FeaError::invalid(
                "chambers",
                "an extruded mesh needs chambers of one shape (all sectors or all circular); \
                 mesh a mixed design with kind = \"tetrahedra\"",
            ));
        }
        if self.kind == MeshKind::Extruded {
            if let Some((i, _)) = design
                .chambers
                .iter()
                .enumerate()
                .find(|(_, c)| c.inner_radius <= 0.0)
            {
                return Err(FeaError::invalid(
                    format!("chambers[{i}].inner_radius"),
                    "an extruded mesh needs chambers off the axis (inner_radius > 0): its core \
                     is a disc inside the smallest inner radius; use kind = \"tetrahedra\"",
                ));
            }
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
/// let d = softkin_sim::thick_walls_design();
/// let geo = softkin_fea::geometry_script(&d, &softkin_fea::MeshSettings::from_design(&d, 3))?;
/// assert!(geo.contains("SetFactory(\"OpenCASCADE\")"));
/// assert!(geo.contains("Physical Volume(\"BODY\")"));
/// # Ok::<(), softkin_fea::FeaError>(())
/// ```
pub fn geometry_script(design: &Design, settings: &MeshSettings) -> Result<String, FeaError> {
    check_design(design)?;
    settings.check(design)?;
    if settings.kind == MeshKind::Extruded {
        return Ok(extruded_script(design, settings));
    }
    Ok(tetrahedra_script(design, settings))
}

/// The OpenCASCADE script of a tetrahedral mesh (see the module docs): body minus chambers,
/// the cap, the path lines fragmented in, the physical volumes.
fn tetrahedra_script(design: &Design, settings: &MeshSettings) -> String {
    let mut g = String::new();
    let w = &mut g;
    let z_cap = design.length - design.cap_length;
    let (r_base, r_tip) = (design.outer_radius_base, design.outer_radius_tip);
    let r_cap = design.outer_radius_at(z_cap);
    write_tetrahedra_options(w, design, settings);
    // Body from z = 0 to the cap (or the tip).
    write_solid_of_revolution(w, 1, 0.0, z_cap, r_base, r_cap);
    let has_cap = design.cap_length > 0.0;
    if has_cap {
        write_solid_of_revolution(w, 2, z_cap, design.cap_length, r_cap, r_tip);
    }
    let body = write_chambers(w, design);
    let lines = write_path_lines(w, design, settings.paths);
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
    write_tetrahedra_volumes(w, design, has_cap);
    g
}

/// The header comment and the mesh options of a tetrahedral mesh.
fn write_tetrahedra_options(w: &mut String, design: &Design, settings: &MeshSettings) {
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
}

/// Volume `tag`: a cylinder (`r0 == r1`) or a cone frustum on the axis from `z0`, `h` high,
/// radius `r0` at the bottom and `r1` at the top `[m]`.
fn write_solid_of_revolution(w: &mut String, tag: u32, z0: f64, h: f64, r0: f64, r1: f64) {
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
}

/// The chamber cavities (volumes 100 + 10·i …), subtracted from the body (volume 1); returns
/// the body's volume tag (10, or 1 without chambers).
fn write_chambers(w: &mut String, design: &Design) -> u32 {
    let (zb, zc) = design.chambered_range();
    let mut cavities = Vec::new();
    for (i, c) in design.chambers.iter().enumerate() {
        let t = 100 + 10 * i as u32;
        let _ = writeln!(w, "// chamber {i}");
        if c.is_circular() {
            let [cx, cy] = c.centroid(); // a bore's centre
            let _ = writeln!(
                w,
                "Cylinder({t}) = {{{}, {}, {}, 0, 0, {}, {}}};",
                mm(cx),
                mm(cy),
                mm(zb),
                mm(zc - zb),
                mm(c.bore_radius())
            );
            cavities.push(t.to_string());
            continue;
        }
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
    if cavities.is_empty() {
        return 1;
    }
    let _ = writeln!(
        w,
        "BooleanDifference(10) = {{ Volume{{1}}; Delete; }}{{ Volume{{{}}}; Delete; }};",
        cavities.join(", ")
    );
    10
}

/// One straight line (1000 + k) per surface path on the outer surface, base to tip; returns
/// their tags.
fn write_path_lines(w: &mut String, design: &Design, paths: usize) -> Vec<String> {
    let (r_base, r_tip) = (design.outer_radius_base, design.outer_radius_tip);
    let _ = writeln!(w, "// surface paths, base to tip");
    let mut lines = Vec::new();
    for k in 0..paths {
        let phi = softkin_sim::path_angle(k, paths);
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
            mm(design.length)
        );
        let _ = writeln!(w, "Line({}) = {{{p}, {}}};", 1000 + k, p + 1);
        lines.push((1000 + k).to_string());
    }
    lines
}

/// The physical volumes `BODY` and `CAP` of the fragmented solid, selected by bounding box: the
/// body lies in z ∈ [0, z_cap], the cap above.
fn write_tetrahedra_volumes(w: &mut String, design: &Design, has_cap: bool) {
    let l = design.length;
    let z_cap = design.length - design.cap_length;
    let r_max = design.outer_radius_base.max(design.outer_radius_tip);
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
}

/// Angles of the cross-section's radial grid lines, sorted in [0, 2π): every chamber's edges
/// and centre, every surface path's (so that mesh nodes lie on the paths), and more so that no
/// interval spans more than 60°.
fn grid_angles(design: &Design, paths: usize) -> Vec<f64> {
    let edges = design
        .chambers
        .iter()
        .flat_map(|c| [c.angle, c.angle - 0.5 * c.span, c.angle + 0.5 * c.span]);
    subdivided_angles(path_angles(paths).chain(edges).chain([0.0]))
}

/// The angles of the `paths` surface paths.
fn path_angles(paths: usize) -> impl Iterator<Item = f64> {
    (0..paths).map(move |k| softkin_sim::path_angle(k, paths))
}

/// The given angles sorted in [0, 2π) without repeats, with more between them so that no
/// interval spans more than 60°.
fn subdivided_angles(angles: impl Iterator<Item = f64>) -> Vec<f64> {
    use std::f64::consts::{PI, TAU};
    let mut a: Vec<f64> = angles.map(|x| x.rem_euclid(TAU)).collect();
    a.sort_by(f64::total_cmp);
    a.dedup_by(|x, y| (*x - *y).abs() < 1e-9);
    if a.len() > 1 && TAU - a[a.len() - 1] < 1e-9 {
        a.pop();
    }
    let mut out = Vec::new();
    for i in 0..a.len() {
        let next = if i + 1 < a.len() {
            a[i + 1]
        } else {
            a[0] + TAU
        };
        let n = ((next - a[i]) / (PI / 3.0) - 1e-9).ceil().max(1.0) as usize;
        for k in 0..n {
            out.push(a[i] + (next - a[i]) * k as f64 / n as f64);
        }
    }
    out
}

/// Radii of the cross-section's rings, increasing: the core's (the smallest chamber inner
/// radius, or half the outer radius for a plain rod), every chamber's inner and outer radius,
/// the skin's inner radius, the outer radius.
fn grid_radii(design: &Design) -> Vec<f64> {
    let r_out = design.outer_radius_base;
    let mut r: Vec<f64> = design
        .chambers
        .iter()
        .flat_map(|c| [c.inner_radius, c.outer_radius])
        .filter(|&x| x > 0.0)
        .collect();
    if r.is_empty() {
        r.push(0.5 * r_out);
    }
    if let Some(s) = &design.reinforcement {
        r.push(r_out - s.thickness);
    }
    r.push(r_out);
    r.sort_by(f64::total_cmp);
    r.dedup_by(|x, y| (*x - *y).abs() < 1e-9 * r_out);
    r
}

/// Which part of the section a grid cell is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Region {
    Material,
    Skin,
    Chamber,
}

/// Which stage of the extrusion along the axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    Base,
    Chambered,
    Cap,
}

/// Segments for a curve of `length` at element size `size`: ⌈length / size⌉, at least 1.
fn segments(length: f64, size: f64) -> usize {
    ((length / size - 1e-9).ceil() as usize).max(1)
}

/// The extruded mesh (see [`MeshKind::Extruded`]). The cross-section is a polar grid: rings
/// between [`grid_radii`] and sectors between [`grid_angles`], each cell a structured
/// (transfinite) patch that is material, skin or chamber, and inside the innermost ring a core
/// disc meshed freely in quadrilaterals (convex: good quads). The section is extruded in three
/// stages (solid base, chambered part, cap); every stage extrudes every surface, so the stages
/// share their interfaces node for node; the chamber cells of the chambered stage belong to no
/// physical volume and are not written (they are the cavities).
fn extruded_script(design: &Design, settings: &MeshSettings) -> String {
    let mut g = String::new();
    write_extruded_options(&mut g, design, settings);
    let surfaces = if design.chambers.iter().any(|c| c.is_circular()) {
        write_bore_section(&mut g, design, settings)
    } else {
        let grid = PolarGrid::new(design, settings);
        grid.write_points(&mut g, settings.size);
        grid.write_curves(&mut g, settings.size);
        grid.write_surfaces(&mut g, design)
    };
    let groups = write_extrusions(&mut g, design, settings.axial_size, &surfaces);
    for (set, vols) in [BODY_SET, SKIN_SET, CAP_SET].iter().zip(&groups) {
        if !vols.is_empty() {
            let _ = writeln!(g, "Physical Volume(\"{set}\") = {{{}}};", vols.join(", "));
        }
    }
    g
}

/// The header comment and the mesh options of an extruded mesh.
fn write_extruded_options(g: &mut String, design: &Design, settings: &MeshSettings) {
    let _ = writeln!(
        g,
        "// softkin-fea: {} (lengths in mm), extruded hexahedra",
        design.name.replace('\n', " ")
    );
    for line in [
        "Mesh.RecombineAll = 1;".to_owned(),
        "Mesh.Algorithm = 6;".to_owned(),
        // Blossom recombination: the structured cells are quadrilaterals by construction, the
        // core disc (convex, an even number of boundary segments) recombines completely.
        "Mesh.RecombinationAlgorithm = 1;".to_owned(),
        format!("Mesh.ElementOrder = {};", settings.order),
        "Mesh.SecondOrderIncomplete = 1;".to_owned(),
        format!("Mesh.CharacteristicLengthMax = {};", mm(settings.size)),
        "Mesh.SaveAll = 0;".to_owned(),
        "Mesh.ScalingFactor = 0.001;".to_owned(),
    ] {
        let _ = writeln!(g, "{line}");
    }
}

/// A surface of the cross-section: its tag, how many curves bound it, and what it is.
#[derive(Debug, Clone, Copy)]
struct SectionSurface {
    tag: usize,
    curves: usize,
    region: Region,
}

/// The cross-section's polar grid (rings at [`grid_radii`], sectors at [`grid_angles`]) and
/// the gmsh tags of its points, arcs and radial lines.
struct PolarGrid {
    angles: Vec<f64>,
    radii: Vec<f64>,
    /// Segments of the arcs of each sector, the same on every ring.
    sector_counts: Vec<usize>,
}

impl PolarGrid {
    /// The grid of a design, with the arc segment counts for the element size.
    ///
    /// Every cell is a structured patch, so an arc's count is its sector's on every ring: the
    /// arc length at the middle radius of the grid over the element size (arcs outside it are
    /// coarser, inside finer, by at most the ratio of the radii).
    fn new(design: &Design, settings: &MeshSettings) -> PolarGrid {
        let mut grid = PolarGrid {
            angles: grid_angles(design, settings.paths),
            radii: grid_radii(design),
            sector_counts: Vec::new(),
        };
        let na = grid.angles.len();
        let r_ref = 0.5 * (grid.radii[0] + design.outer_radius_base);
        let mut counts: Vec<usize> = (0..na)
            .map(|j| segments(r_ref * grid.interval(j), settings.size))
            .collect();
        if counts.iter().sum::<usize>() % 2 == 1 {
            // The free-meshed core disc recombines into quadrilaterals only when its boundary
            // has an even number of segments: refine the widest sector by one.
            let widest = (0..na)
                .max_by(|&a, &b| grid.interval(a).total_cmp(&grid.interval(b)))
                .unwrap_or(0);
            counts[widest] += 1;
        }
        grid.sector_counts = counts;
        grid
    }

    /// Number of sectors.
    fn na(&self) -> usize {
        self.angles.len()
    }

    /// Number of rings.
    fn nr(&self) -> usize {
        self.radii.len()
    }

    /// Angle spanned by sector `j` `[rad]`.
    fn interval(&self, j: usize) -> f64 {
        let na = self.na();
        (self.angles[(j + 1) % na] - self.angles[j]).rem_euclid(std::f64::consts::TAU)
    }

    /// Tag of the point on ring `k` at angle `j` (the centre is point 1).
    fn point(&self, k: usize, j: usize) -> usize {
        2 + k * self.na() + (j % self.na())
    }

    /// Tag of the arc on ring `k` from angle `j` to `j + 1`.
    fn arc(&self, k: usize, j: usize) -> usize {
        1 + k * self.na() + j
    }

    /// Tag of the radial line at angle `j` from ring `k` to ring `k + 1`.
    fn line(&self, k: usize, j: usize) -> usize {
        1 + self.nr() * self.na() + k * self.na() + j
    }

    /// The centre and the grid points.
    fn write_points(&self, g: &mut String, h: f64) {
        let _ = writeln!(g, "Point(1) = {{0, 0, 0, {}}};", mm(h));
        for (k, &r) in self.radii.iter().enumerate() {
            for (j, &a) in self.angles.iter().enumerate() {
                let (s, c) = a.sin_cos();
                let _ = writeln!(
                    g,
                    "Point({}) = {{{}, {}, 0, {}}};",
                    self.point(k, j),
                    mm(r * c),
                    mm(r * s),
                    mm(h)
                );
            }
        }
    }

    /// The arcs of every ring and the radial lines between rings, all transfinite.
    fn write_curves(&self, g: &mut String, h: f64) {
        let (na, nr) = (self.na(), self.nr());
        for k in 0..nr {
            for j in 0..na {
                let _ = writeln!(
                    g,
                    "Circle({}) = {{{}, 1, {}}};",
                    self.arc(k, j),
                    self.point(k, j),
                    self.point(k, j + 1)
                );
                let _ = writeln!(
                    g,
                    "Transfinite Curve{{{}}} = {};",
                    self.arc(k, j),
                    self.sector_counts[j] + 1
                );
            }
        }
        for k in 0..nr - 1 {
            let n = segments(self.radii[k + 1] - self.radii[k], h) + 1;
            for j in 0..na {
                let _ = writeln!(
                    g,
                    "Line({}) = {{{}, {}}};",
                    self.line(k, j),
                    self.point(k, j),
                    self.point(k + 1, j)
                );
                let _ = writeln!(g, "Transfinite Curve{{{}}} = {n};", self.line(k, j));
            }
        }
    }

    /// The core disc (surface 1) and one structured patch per grid cell; returns them in tag
    /// order with their regions.
    fn write_surfaces(&self, g: &mut String, design: &Design) -> Vec<SectionSurface> {
        let (na, nr) = (self.na(), self.nr());
        let mut surfaces = Vec::new();
        let core: Vec<String> = (0..na).map(|j| self.arc(0, j).to_string()).collect();
        let _ = writeln!(g, "Curve Loop(1) = {{{}}};", core.join(", "));
        let _ = writeln!(g, "Plane Surface(1) = {{1}};");
        surfaces.push(SectionSurface {
            tag: 1,
            curves: na,
            region: Region::Material,
        });
        let skin_ring = design.reinforcement.map(|_| nr - 2);
        for k in 0..nr - 1 {
            for (j, &a0) in self.angles.iter().enumerate() {
                let t = 2 + k * na + j;
                let _ = writeln!(
                    g,
                    "Curve Loop({t}) = {{{}, {}, -{}, -{}}};",
                    self.arc(k, j),
                    self.line(k, (j + 1) % na),
                    self.arc(k + 1, j),
                    self.line(k, j)
                );
                let _ = writeln!(g, "Plane Surface({t}) = {{{t}}};");
                let _ = writeln!(g, "Transfinite Surface{{{t}}};");
                let (rm, am) = (
                    0.5 * (self.radii[k] + self.radii[k + 1]),
                    a0 + 0.5 * self.interval(j),
                );
                let region = if skin_ring == Some(k) {
                    Region::Skin
                } else if design.chambers.iter().any(|c| c.contains(rm, am)) {
                    Region::Chamber
                } else {
                    Region::Material
                };
                surfaces.push(SectionSurface {
                    tag: t,
                    curves: 4,
                    region,
                });
            }
        }
        surfaces
    }
}

/// The cross-section of circular bores (every chamber [`softkin_sim::ChamberShape::Circular`]):
/// the skin, if any, a ring of structured patches between the grid angles of the surface
/// paths (≤ 60° apart), the body a disc inside it with one hole per bore, meshed freely in
/// quadrilaterals, and each bore a disc of its own (material in the base and the cap, the
/// cavity in the chambered stage). Each bore's circle is four transfinite arcs; every closed
/// curve has an even number of segments, so Blossom recombines the free surfaces completely.
/// Returns the surfaces with their regions, as [`PolarGrid::write_surfaces`] does.
fn write_bore_section(
    g: &mut String,
    design: &Design,
    settings: &MeshSettings,
) -> Vec<SectionSurface> {
    let h = settings.size;
    let r_out = design.outer_radius_base;
    // Points on the rim at the path angles (mesh nodes on the paths), ≤ 60° apart.
    let angles = subdivided_angles(path_angles(settings.paths));
    let na = angles.len();
    let r_body = design.reinforcement.map_or(r_out, |s| r_out - s.thickness);
    let counts = rim_arc_counts(&angles, r_body, h);
    let _ = writeln!(g, "Point(1) = {{0, 0, 0, {}}};", mm(h));
    let mut point = 2;
    let mut ring = |g: &mut String, r: f64| -> Vec<usize> {
        angles
            .iter()
            .map(|&a| {
                let (s, c) = a.sin_cos();
                let _ = writeln!(
                    g,
                    "Point({point}) = {{{}, {}, 0, {}}};",
                    mm(r * c),
                    mm(r * s),
                    mm(h)
                );
                point += 1;
                point - 1
            })
            .collect()
    };
    let rim = ring(g, r_body);
    let skin_points = design.reinforcement.map(|_| ring(g, r_out));
    let mut curve = 1;
    let mut arcs = |g: &mut String, pts: &[usize]| -> Vec<usize> {
        (0..na)
            .map(|j| {
                let _ = writeln!(
                    g,
                    "Circle({curve}) = {{{}, 1, {}}};",
                    pts[j],
                    pts[(j + 1) % na]
                );
                let _ = writeln!(g, "Transfinite Curve{{{curve}}} = {};", counts[j] + 1);
                curve += 1;
                curve - 1
            })
            .collect()
    };
    let rim_arcs = arcs(g, &rim);
    let mut surfaces = Vec::new();
    let mut surface = 1;
    if let (Some(outer), Some(skin)) = (&skin_points, &design.reinforcement) {
        let outer_arcs = arcs(g, outer);
        let n = segments(skin.thickness, h) + 1;
        let ring = SkinRing {
            rim: &rim,
            outer,
            rim_arcs: &rim_arcs,
            outer_arcs: &outer_arcs,
            radial_nodes: n,
        };
        write_skin_ring(g, &ring, &mut curve, &mut surface, &mut surfaces);
    }
    let mut bore_loops = Vec::new();
    for c in &design.chambers {
        write_bore_loop(g, c, h, [&mut point, &mut curve, &mut surface]);
        bore_loops.push(surface - 1);
    }
    write_body_and_bores(g, &rim_arcs, &bore_loops, surface, &mut surfaces);
    surfaces
}

/// Segment counts of the arcs between the rim `angles` `[rad]` at radius `r_body` `[m]` for
/// element size `h` `[m]`, with an even total (so that Blossom recombines completely).
fn rim_arc_counts(angles: &[f64], r_body: f64, h: f64) -> Vec<usize> {
    let na = angles.len();
    let mut counts: Vec<usize> = (0..na)
        .map(|j| {
            let next = if j + 1 < na {
                angles[j + 1]
            } else {
                angles[0] + std::f64::consts::TAU
            };
            segments(r_body * (next - angles[j]), h)
        })
        .collect();
    if counts.iter().sum::<usize>() % 2 == 1 {
        counts[0] += 1;
    }
    counts
}

/// The skin ring's points and curves: its inner (`rim`) and outer points, the arcs between
/// them, and the node count of each radial line.
struct SkinRing<'a> {
    rim: &'a [usize],
    outer: &'a [usize],
    rim_arcs: &'a [usize],
    outer_arcs: &'a [usize],
    radial_nodes: usize,
}

/// The skin: radial lines from the rim to the outer points and one structured patch between
/// each pair, numbered from the next free `curve` and `surface` tags.
fn write_skin_ring(
    g: &mut String,
    ring: &SkinRing<'_>,
    curve: &mut usize,
    surface: &mut usize,
    surfaces: &mut Vec<SectionSurface>,
) {
    let na = ring.rim.len();
    let n = ring.radial_nodes;
    let radial: Vec<usize> = (0..na)
        .map(|j| {
            let _ = writeln!(g, "Line({curve}) = {{{}, {}}};", ring.rim[j], ring.outer[j]);
            let _ = writeln!(g, "Transfinite Curve{{{curve}}} = {n};");
            *curve += 1;
            *curve - 1
        })
        .collect();
    for j in 0..na {
        let _ = writeln!(
            g,
            "Curve Loop({surface}) = {{{}, {}, -{}, -{}}};",
            ring.rim_arcs[j],
            radial[(j + 1) % na],
            ring.outer_arcs[j],
            radial[j]
        );
        let _ = writeln!(g, "Plane Surface({surface}) = {{{surface}}};");
        let _ = writeln!(g, "Transfinite Surface{{{surface}}};");
        surfaces.push(SectionSurface {
            tag: *surface,
            curves: 4,
            region: Region::Skin,
        });
        *surface += 1;
    }
}

/// One bore's circle: its centre, four points and four transfinite arcs, closed into the curve
/// loop numbered `surface`; `[point, curve, surface]` are the next free tags, advanced past it.
fn write_bore_loop(
    g: &mut String,
    c: &softkin_sim::Chamber,
    h: f64,
    [point, curve, surface]: [&mut usize; 3],
) {
    let ([cx, cy], rho) = (c.centroid(), c.bore_radius());
    let centre = *point;
    let _ = writeln!(
        g,
        "Point({centre}) = {{{}, {}, 0, {}}};",
        mm(cx),
        mm(cy),
        mm(h)
    );
    *point += 1;
    let pts: Vec<usize> = (0..4)
        .map(|q| {
            let a = c.angle + q as f64 * std::f64::consts::FRAC_PI_2;
            let _ = writeln!(
                g,
                "Point({point}) = {{{}, {}, 0, {}}};",
                mm(cx + rho * a.cos()),
                mm(cy + rho * a.sin()),
                mm(h)
            );
            *point += 1;
            *point - 1
        })
        .collect();
    let n = segments(std::f64::consts::FRAC_PI_2 * rho, h) + 1;
    let quarter: Vec<String> = (0..4)
        .map(|q| {
            let _ = writeln!(
                g,
                "Circle({curve}) = {{{}, {centre}, {}}};",
                pts[q],
                pts[(q + 1) % 4]
            );
            let _ = writeln!(g, "Transfinite Curve{{{curve}}} = {n};");
            *curve += 1;
            (*curve - 1).to_string()
        })
        .collect();
    let _ = writeln!(g, "Curve Loop({surface}) = {{{}}};", quarter.join(", "));
    *surface += 1;
}

/// The body: a plane surface inside the rim's curve loop (numbered `surface`, the next free
/// tag) with a hole per bore, then each bore's disc (the cavity in the chambered stage).
fn write_body_and_bores(
    g: &mut String,
    rim_arcs: &[usize],
    bore_loops: &[usize],
    mut surface: usize,
    surfaces: &mut Vec<SectionSurface>,
) {
    let na = rim_arcs.len();
    let rim_list: Vec<String> = rim_arcs.iter().map(|a| a.to_string()).collect();
    let _ = writeln!(g, "Curve Loop({surface}) = {{{}}};", rim_list.join(", "));
    let holes: Vec<String> = bore_loops.iter().map(|l| l.to_string()).collect();
    let _ = writeln!(
        g,
        "Plane Surface({}) = {{{surface}, {}}};",
        surface + 1,
        holes.join(", ")
    );
    surfaces.push(SectionSurface {
        tag: surface + 1,
        curves: na + 4 * bore_loops.len(),
        region: Region::Material,
    });
    surface += 2;
    for l in bore_loops {
        let _ = writeln!(g, "Plane Surface({surface}) = {{{l}}};");
        surfaces.push(SectionSurface {
            tag: surface,
            curves: 4,
            region: Region::Chamber,
        });
        surface += 1;
    }
}

/// Extrude the section through the three stages (solid base, chambered part, cap) in layers of
/// `axial_size` `[m]`; returns the volumes of the body, the skin and the cap (gmsh
/// expressions `exK[i]`). The skin ring is skin in the chambered part only; in the base it is
/// body material.
fn write_extrusions(
    g: &mut String,
    design: &Design,
    axial_size: f64,
    surfaces: &[SectionSurface],
) -> [Vec<String>; 3] {
    let (zb, zc) = design.chambered_range();
    let stages = [
        (0.0, zb, Stage::Base),
        (zb, zc, Stage::Chambered),
        (zc, design.length, Stage::Cap),
    ];
    let mut current: Vec<String> = surfaces.iter().map(|s| s.tag.to_string()).collect();
    let mut groups: [Vec<String>; 3] = Default::default(); // body, skin, cap
    for (k, &(z0, z1, stage)) in stages.iter().enumerate() {
        if z1 - z0 <= 0.0 {
            continue;
        }
        let layers = ((z1 - z0) / axial_size - 1e-9).ceil().max(1.0) as usize;
        let name = format!("ex{k}");
        let _ = writeln!(
            g,
            "{name}[] = Extrude{{0, 0, {}}}{{ Surface{{{}}}; Layers{{{layers}}}; Recombine; }};",
            mm(z1 - z0),
            current.join(", ")
        );
        // Extrude returns, per surface, [top, volume, one lateral surface per boundary curve].
        let mut offset = 0;
        let mut next = Vec::with_capacity(surfaces.len());
        for s in surfaces {
            let vol = format!("{name}[{}]", offset + 1);
            next.push(format!("{name}[{offset}]"));
            match (stage, s.region) {
                (Stage::Cap, _) => groups[2].push(vol),
                (Stage::Chambered, Region::Chamber) => {}
                // The hoop skin covers the chambered part only: over the solid base it has no
                // wall to hold, and its St Venant-Kirchhoff law, compressed at the base's edge
                // under the body's weight, stalled the solve (designs/bending-actuator.toml).
                (Stage::Chambered, Region::Skin) => groups[1].push(vol),
                (_, _) => groups[0].push(vol),
            }
            offset += 2 + s.curves;
        }
        current = next;
    }
    groups
}
