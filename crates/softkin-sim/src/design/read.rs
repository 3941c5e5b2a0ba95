//! Reading a design file: typed access to the parsed TOML with the key path in every error.

use toml::{Table, Value};

use super::validate::{finite, positive};
use super::{
    invalid, Calibration, CalibrationProvenance, Chamber, Design, DesignError, Material,
    MaterialModel, Mesh, MeshKind, Reinforcement, WorkingRange,
};

impl Design {
    /// Parse and validate a design file (TOML text, format in the [module docs](super)).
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
}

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
