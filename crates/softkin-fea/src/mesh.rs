//! The finite-element mesh: reading gmsh's Abaqus-style `.inp` export, and the node, element and
//! face sets the model needs (clamped base, chamber walls, surface paths).

use std::collections::HashMap;

use softkin_sim::Design;

use crate::error::FeaError;
use crate::geometry::{BODY_SET, CAP_SET, SKIN_SET};

/// Element type of a mesh (one type per mesh).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ElementType {
    /// 4-node linear tetrahedron (locks in bending; for checks only).
    C3D4,
    /// 10-node quadratic tetrahedron (the default of a tetrahedral mesh).
    C3D10,
    /// 8-node linear hexahedron of an extruded mesh, solved as C3D8I (incompatible modes,
    /// which removes the shear locking of plain C3D8 in bending).
    C3D8,
    /// 20-node quadratic hexahedron of an extruded mesh (the default there), solved as C3D20R
    /// (reduced integration: no volumetric locking of the nearly incompressible silicone).
    C3D20,
}

impl ElementType {
    /// Nodes per element.
    pub fn node_count(self) -> usize {
        match self {
            ElementType::C3D4 => 4,
            ElementType::C3D10 => 10,
            ElementType::C3D8 => 8,
            ElementType::C3D20 => 20,
        }
    }

    /// The name in the mesh file (gmsh's `.inp` export).
    pub fn mesh_name(self) -> &'static str {
        match self {
            ElementType::C3D4 => "C3D4",
            ElementType::C3D10 => "C3D10",
            ElementType::C3D8 => "C3D8",
            ElementType::C3D20 => "C3D20",
        }
    }

    /// The CalculiX element the deck uses (see the variants).
    pub fn name(self) -> &'static str {
        match self {
            ElementType::C3D4 => "C3D4",
            ElementType::C3D10 => "C3D10",
            ElementType::C3D8 => "C3D8I",
            ElementType::C3D20 => "C3D20R",
        }
    }

    /// Number of faces (4 for tetrahedra, 6 for hexahedra).
    pub fn face_count(self) -> usize {
        match self {
            ElementType::C3D4 | ElementType::C3D10 => 4,
            ElementType::C3D8 | ElementType::C3D20 => 6,
        }
    }

    /// Number of corner nodes of a face (3 or 4).
    pub fn face_corners(self) -> usize {
        match self {
            ElementType::C3D4 | ElementType::C3D10 => 3,
            ElementType::C3D8 | ElementType::C3D20 => 4,
        }
    }

    /// Local (0-based) node indices of face `f` (0-based; CalculiX's face `f + 1`), corners
    /// first, then the midside nodes for C3D10. CalculiX numbers tetrahedron faces
    /// 1: 1-2-3, 2: 1-4-2, 3: 2-4-3, 4: 3-4-1 (1-based nodes; midside nodes 5..10 on the edges
    /// 1-2, 2-3, 3-1, 1-4, 2-4, 3-4).
    ///
    /// Hexahedron faces (CalculiX): 1: 1-2-3-4, 2: 5-8-7-6, 3: 1-5-6-2, 4: 2-6-7-3, 5: 3-7-8-4,
    /// 6: 4-8-5-1 (midside nodes 9..20 on the edges 1-2, 2-3, 3-4, 4-1, 5-6, 6-7, 7-8, 8-5,
    /// 1-5, 2-6, 3-7, 4-8).
    pub fn face_nodes(self, f: usize) -> &'static [usize] {
        const LIN: [[usize; 3]; 4] = [[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]];
        const QUAD: [[usize; 6]; 4] = [
            [0, 1, 2, 4, 5, 6],
            [0, 3, 1, 7, 8, 4],
            [1, 3, 2, 8, 9, 5],
            [2, 3, 0, 9, 7, 6],
        ];
        const HEX8: [[usize; 4]; 6] = [
            [0, 1, 2, 3],
            [4, 7, 6, 5],
            [0, 4, 5, 1],
            [1, 5, 6, 2],
            [2, 6, 7, 3],
            [3, 7, 4, 0],
        ];
        const HEX20: [[usize; 8]; 6] = [
            [0, 1, 2, 3, 8, 9, 10, 11],
            [4, 7, 6, 5, 15, 14, 13, 12],
            [0, 4, 5, 1, 16, 12, 17, 8],
            [1, 5, 6, 2, 17, 13, 18, 9],
            [2, 6, 7, 3, 18, 14, 19, 10],
            [3, 7, 4, 0, 19, 15, 16, 11],
        ];
        match self {
            ElementType::C3D4 => &LIN[f % 4],
            ElementType::C3D10 => &QUAD[f % 4],
            ElementType::C3D8 => &HEX8[f % 6],
            ElementType::C3D20 => &HEX20[f % 6],
        }
    }
}

/// Which part of the actuator an element belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// The body (solid base and chambered part), body material.
    Body,
    /// The tip cap, cap material.
    Cap,
    /// The hoop-reinforced skin of the body (orthotropic, see `softkin_sim::Reinforcement`).
    Skin,
}

/// A tetrahedral or hexahedral mesh in SI units (coordinates in m), as read from gmsh's `.inp` export.
#[derive(Debug, Clone, PartialEq)]
pub struct FeMesh {
    /// Node ids, in file order.
    pub node_ids: Vec<u32>,
    /// Undeformed node coordinates `[m]`, same order as `node_ids`.
    pub coordinates: Vec<[f64; 3]>,
    /// The element type (one type per mesh).
    pub element_type: ElementType,
    /// Element ids.
    pub element_ids: Vec<u32>,
    /// Element connectivity as indices into `node_ids` (not ids), `element_type.node_count()`
    /// per element, in CalculiX order.
    pub connectivity: Vec<Vec<usize>>,
    /// The part of each element.
    pub parts: Vec<Part>,
}

fn parse_num<T: std::str::FromStr>(
    s: &str,
    file: &str,
    line: usize,
    what: &str,
) -> Result<T, FeaError> {
    s.trim().parse::<T>().map_err(|_| {
        FeaError::parse(
            file,
            line,
            format!("{what}: `{}` is not a number", s.trim()),
        )
    })
}

fn keyword_param(line: &str, name: &str) -> Option<String> {
    line.split(',').skip(1).find_map(|p| {
        let (k, v) = p.split_once('=')?;
        (k.trim().eq_ignore_ascii_case(name)).then(|| v.trim().to_owned())
    })
}

/// The keyword block an `.inp` data line belongs to.
#[derive(PartialEq)]
enum Block {
    None,
    Node,
    Element,
    Elset(Part),
    OtherSet,
}

/// The element type a `*ELEMENT` line's `type=` names.
fn element_type_of(line: &str, file: &str, line_no: usize) -> Result<ElementType, FeaError> {
    let ty = keyword_param(line, "type").unwrap_or_default();
    match ty.to_ascii_uppercase().as_str() {
        "C3D10" => Ok(ElementType::C3D10),
        "C3D4" => Ok(ElementType::C3D4),
        "C3D20" => Ok(ElementType::C3D20),
        "C3D8" => Ok(ElementType::C3D8),
        other => Err(FeaError::parse(
            file,
            line_no,
            format!(
                "element type `{other}` is not supported; the mesh must hold tetrahedra (C3D4, \
                 C3D10) or hexahedra (C3D8, C3D20) of one type: export physical volumes only"
            ),
        )),
    }
}

/// The part a `*ELSET` line's `elset=` names, or [`Block::OtherSet`].
fn elset_block(line: &str) -> Block {
    match keyword_param(line, "elset")
        .unwrap_or_default()
        .to_ascii_uppercase()
        .as_str()
    {
        BODY_SET => Block::Elset(Part::Body),
        CAP_SET => Block::Elset(Part::Cap),
        SKIN_SET => Block::Elset(Part::Skin),
        _ => Block::OtherSet,
    }
}

/// What [`FeMesh::from_inp_str`] has read so far, line by line.
struct InpReader<'a> {
    file: &'a str,
    block: Block,
    node_ids: Vec<u32>,
    coordinates: Vec<[f64; 3]>,
    element_type: Option<ElementType>,
    /// `(id, node ids, line)` of each element.
    elements: Vec<(u32, Vec<u32>, usize)>,
    part_of: HashMap<u32, Part>,
    /// Ids of an element not complete yet (continued on the next line).
    pending: Vec<u32>,
}

impl<'a> InpReader<'a> {
    /// An empty reader of `file`.
    fn new(file: &'a str) -> InpReader<'a> {
        InpReader {
            file,
            block: Block::None,
            node_ids: Vec::new(),
            coordinates: Vec::new(),
            element_type: None,
            elements: Vec::new(),
            part_of: HashMap::new(),
            pending: Vec::new(),
        }
    }

    /// Read one trimmed, non-empty, non-comment line.
    fn line(&mut self, line: &str, line_no: usize) -> Result<(), FeaError> {
        if line.starts_with('*') {
            return self.keyword(line, line_no);
        }
        match self.block {
            Block::Node => self.node(line, line_no),
            Block::Element => self.element(line, line_no),
            Block::Elset(part) => self.elset(line, line_no, part),
            Block::None | Block::OtherSet => Ok(()),
        }
    }

    /// A keyword line: start the block it opens.
    fn keyword(&mut self, line: &str, line_no: usize) -> Result<(), FeaError> {
        let kw = line
            .split(',')
            .next()
            .unwrap_or("")
            .trim()
            .to_ascii_uppercase();
        self.block = match kw.as_str() {
            "*NODE" => Block::Node,
            "*ELEMENT" => {
                let ty = element_type_of(line, self.file, line_no)?;
                if let Some(t) = self.element_type.filter(|&t| t != ty) {
                    return Err(FeaError::parse(
                        self.file,
                        line_no,
                        format!(
                            "mixed element types ({} and {}) in one mesh",
                            t.mesh_name(),
                            ty.mesh_name()
                        ),
                    ));
                }
                self.element_type = Some(ty);
                Block::Element
            }
            "*ELSET" => elset_block(line),
            _ => Block::None,
        };
        Ok(())
    }

    /// A `*NODE` data line: id and three coordinates.
    fn node(&mut self, line: &str, line_no: usize) -> Result<(), FeaError> {
        let file = self.file;
        let f: Vec<&str> = line.split(',').collect();
        if f.len() < 4 {
            return Err(FeaError::parse(
                file,
                line_no,
                "a *NODE line needs an id and three coordinates",
            ));
        }
        let id: u32 = parse_num(f[0], file, line_no, "node id")?;
        let mut x = [0.0; 3];
        for (k, v) in x.iter_mut().enumerate() {
            let c: f64 = parse_num(f[k + 1], file, line_no, "node coordinate")?;
            *v = c;
            if !c.is_finite() {
                return Err(FeaError::parse(file, line_no, "non-finite coordinate"));
            }
        }
        self.node_ids.push(id);
        self.coordinates.push(x);
        Ok(())
    }

    /// A `*ELEMENT` data line: id and nodes, an element possibly continued over lines.
    fn element(&mut self, line: &str, line_no: usize) -> Result<(), FeaError> {
        let n = self.element_type.map_or(10, ElementType::node_count);
        for v in line.split(',').filter(|s| !s.trim().is_empty()) {
            self.pending
                .push(parse_num(v, self.file, line_no, "element id or node")?);
        }
        // Abaqus allows continuation lines; gmsh writes one element per line.
        while self.pending.len() > n {
            let rest = self.pending.split_off(n + 1);
            let id = self.pending[0];
            self.elements
                .push((id, self.pending[1..].to_vec(), line_no));
            self.pending = rest;
        }
        Ok(())
    }

    /// A `*ELSET` data line of a part's set: its element ids.
    fn elset(&mut self, line: &str, line_no: usize, part: Part) -> Result<(), FeaError> {
        for v in line.split(',').filter(|s| !s.trim().is_empty()) {
            let id: u32 = parse_num(v, self.file, line_no, "element id")?;
            self.part_of.insert(id, part);
        }
        Ok(())
    }

    /// Check that the file was complete and assemble the mesh.
    fn finish(self) -> Result<FeMesh, FeaError> {
        let file = self.file;
        if !self.pending.is_empty() {
            return Err(FeaError::parse(
                file,
                0,
                "the last element has too few nodes (truncated file?)",
            ));
        }
        let element_type = self
            .element_type
            .ok_or_else(|| FeaError::parse(file, 0, "no *ELEMENT block"))?;
        if self.node_ids.is_empty() {
            return Err(FeaError::parse(file, 0, "no *NODE block"));
        }
        let index: HashMap<u32, usize> = self
            .node_ids
            .iter()
            .enumerate()
            .map(|(i, &id)| (id, i))
            .collect();
        if index.len() != self.node_ids.len() {
            return Err(FeaError::parse(file, 0, "duplicate node ids"));
        }
        let n = self.elements.len();
        let (mut element_ids, mut connectivity, mut parts) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for (id, nodes, line_no) in &self.elements {
            connectivity.push(element_indices(*id, nodes, &index, file, *line_no)?);
            parts.push(self.part(*id, *line_no)?);
            element_ids.push(*id);
        }
        let (node_ids, coordinates) =
            drop_free_nodes(self.node_ids, self.coordinates, &mut connectivity);
        Ok(FeMesh {
            node_ids,
            coordinates,
            element_type,
            element_ids,
            connectivity,
            parts,
        })
    }

    /// The part of element `id`, which must be in one of the part sets.
    fn part(&self, id: u32, line_no: usize) -> Result<Part, FeaError> {
        self.part_of.get(&id).copied().ok_or_else(|| {
            FeaError::parse(
                self.file,
                line_no,
                format!("element {id} is in none of the {BODY_SET}, {SKIN_SET} and {CAP_SET} sets"),
            )
        })
    }
}

/// Element `id`'s node ids as indices into the node list (`index`: id → index).
fn element_indices(
    id: u32,
    nodes: &[u32],
    index: &HashMap<u32, usize>,
    file: &str,
    line_no: usize,
) -> Result<Vec<usize>, FeaError> {
    nodes
        .iter()
        .map(|n| {
            index.get(n).copied().ok_or_else(|| {
                FeaError::parse(file, line_no, format!("element {id} uses unknown node {n}"))
            })
        })
        .collect()
}

impl FeMesh {
    /// Parse gmsh's `.inp` export (`*NODE`, `*ELEMENT, type=C3D10|C3D4`, `*ELSET` for the
    /// physical volumes `BODY` and `CAP`). `file` names the file in errors. Elements in no
    /// physical volume set are rejected (export physical volumes only: `Mesh.SaveAll = 0`).
    pub fn from_inp_str(text: &str, file: &str) -> Result<FeMesh, FeaError> {
        let mut reader = InpReader::new(file);
        for (i, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with("**") {
                continue;
            }
            reader.line(line, i + 1)?;
        }
        reader.finish()
    }

    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.node_ids.len()
    }

    /// Number of elements.
    pub fn element_count(&self) -> usize {
        self.element_ids.len()
    }

    /// Boundary faces: `(element index, face index)` of the faces that belong to exactly one
    /// element.
    pub fn boundary_faces(&self) -> Vec<(usize, usize)> {
        let ty = self.element_type;
        let mut count: HashMap<[usize; 4], (usize, usize, u32)> = HashMap::new();
        for (e, conn) in self.connectivity.iter().enumerate() {
            for f in 0..ty.face_count() {
                let nodes = ty.face_nodes(f);
                let mut key = [usize::MAX; 4];
                for (k, &n) in nodes[..ty.face_corners()].iter().enumerate() {
                    key[k] = conn[n];
                }
                key.sort_unstable();
                count
                    .entry(key)
                    .and_modify(|c| c.2 += 1)
                    .or_insert((e, f, 1));
            }
        }
        let mut faces: Vec<(usize, usize)> = count
            .into_values()
            .filter(|c| c.2 == 1)
            .map(|c| (c.0, c.1))
            .collect();
        faces.sort_unstable();
        faces
    }
}

/// Remove the nodes that no element uses (gmsh writes the nodes of unsaved volumes too: the
/// cavities of an extruded mesh), renumbering the connectivity.
fn drop_free_nodes(
    node_ids: Vec<u32>,
    coordinates: Vec<[f64; 3]>,
    connectivity: &mut [Vec<usize>],
) -> (Vec<u32>, Vec<[f64; 3]>) {
    let mut used = vec![false; node_ids.len()];
    for &n in connectivity.iter().flatten() {
        used[n] = true;
    }
    if used.iter().all(|&u| u) {
        return (node_ids, coordinates);
    }
    let mut new_index = vec![usize::MAX; node_ids.len()];
    let mut ids = Vec::new();
    let mut xs = Vec::new();
    for (i, (&id, &x)) in node_ids.iter().zip(&coordinates).enumerate() {
        if used[i] {
            new_index[i] = ids.len();
            ids.push(id);
            xs.push(x);
        }
    }
    for n in connectivity.iter_mut().flatten() {
        *n = new_index[*n];
    }
    (ids, xs)
}

/// The sets the CalculiX model needs, built from the geometry of the design.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSets {
    /// Node indices on the clamped base (z = 0).
    pub base: Vec<usize>,
    /// Per chamber, the wall faces `(element index, face index)`.
    pub chamber_faces: Vec<Vec<(usize, usize)>>,
    /// Per surface path, the node indices on it ordered base → tip (by z).
    pub paths: Vec<Vec<usize>>,
}

impl ModelSets {
    /// Find the sets of a design's mesh with `paths` surface paths. Points count as on a
    /// surface when within 1e-6 of the length (gmsh puts them there to ~1e-12).
    ///
    /// Errors if the base, a chamber or a path gets no node/face, or a path is missing its base
    /// or tip node (the mesh does not belong to the design, or the lines were not fragmented in).
    pub fn build(design: &Design, mesh: &FeMesh, paths: usize) -> Result<ModelSets, FeaError> {
        let tol = 1e-6 * design.length;
        let base: Vec<usize> = (0..mesh.node_count())
            .filter(|&i| mesh.coordinates[i][2].abs() <= tol)
            .collect();
        if base.is_empty() {
            return Err(FeaError::Mesh("no node at z = 0 to clamp".into()));
        }
        let (zb, zc) = design.chambered_range();
        let boundary = mesh.boundary_faces();
        let mut chamber_faces = Vec::with_capacity(design.chambers.len());
        for (ci, c) in design.chambers.iter().enumerate() {
            let inside = |p: &[f64; 3]| {
                if p[2] < zb - tol || p[2] > zc + tol {
                    return false;
                }
                c.contains_within(p[0].hypot(p[1]), p[1].atan2(p[0]), tol)
            };
            let faces: Vec<(usize, usize)> = boundary
                .iter()
                .copied()
                .filter(|&(e, f)| {
                    mesh.element_type
                        .face_nodes(f)
                        .iter()
                        .all(|&k| inside(&mesh.coordinates[mesh.connectivity[e][k]]))
                })
                .collect();
            if faces.is_empty() {
                return Err(FeaError::Mesh(format!(
                    "no boundary face found on the wall of chamber {ci}"
                )));
            }
            chamber_faces.push(faces);
        }
        let mut path_sets = Vec::with_capacity(paths);
        for k in 0..paths {
            let phi = softkin_sim::path_angle(k, paths);
            let (s, c) = phi.sin_cos();
            let mut on: Vec<usize> = (0..mesh.node_count())
                .filter(|&i| {
                    let p = &mesh.coordinates[i];
                    if p[2] < -tol || p[2] > design.length + tol {
                        return false;
                    }
                    let r = design.outer_radius_at(p[2]);
                    (p[0] - r * c).hypot(p[1] - r * s) <= tol
                })
                .collect();
            on.sort_by(|&a, &b| mesh.coordinates[a][2].total_cmp(&mesh.coordinates[b][2]));
            let ok = on.len() >= 2
                && mesh.coordinates[on[0]][2].abs() <= tol
                && (mesh.coordinates[on[on.len() - 1]][2] - design.length).abs() <= tol;
            if !ok {
                return Err(FeaError::Mesh(format!(
                    "surface path {k} (at {:.1}°) has {} mesh nodes and does not run from the \
                     base to the tip; was the path line fragmented into the geometry?",
                    phi.to_degrees(),
                    on.len()
                )));
            }
            path_sets.push(on);
        }
        Ok(ModelSets {
            base,
            chamber_faces,
            paths: path_sets,
        })
    }
}
