//! Writing a design as TOML text, the canonical form that [`Design::physics_hash`] fingerprints.

use std::fmt::Write as _;

use toml::Value;

use super::{Calibration, Design, Material, MaterialModel, Mesh, MeshKind};

impl Calibration {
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

impl Design {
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
        write_material(&mut t, "body", &self.body);
        if let Some(cap) = &self.cap {
            write_material(&mut t, "cap", cap);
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
        write_mesh(&mut t, &self.mesh);
        t
    }
}

/// A material table `[name]`.
fn write_material(t: &mut String, name: &str, m: &Material) {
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
}

/// The `[mesh]` table: size and order always, the other keys when set.
fn write_mesh(t: &mut String, mesh: &Mesh) {
    let _ = writeln!(t, "\n[mesh]");
    let _ = writeln!(t, "size = {:?}", mesh.size);
    let _ = writeln!(t, "order = {}", mesh.order);
    if mesh.kind != MeshKind::default() {
        let _ = writeln!(t, "kind = \"{}\"", mesh.kind.name());
    }
    if let Some(a) = mesh.axial_size {
        let _ = writeln!(t, "axial_size = {a:?}");
    }
    if let Some(m) = mesh.max_increment {
        let _ = writeln!(t, "max_increment = {m:?}");
    }
    if let Some(m) = mesh.min_increment {
        let _ = writeln!(t, "min_increment = {m:?}");
    }
}
