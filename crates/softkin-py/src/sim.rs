//! The built-in Cosserat-rod simulator: `Design` and `simulate`.

use numpy::PyUntypedArrayMethods;
use pyo3::prelude::*;
use softkin_sim::{Design, LoadCase, Simulator, SolveOptions};

use crate::{c_order, error, float_array, shape_text, to_array, vec3};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDesign>()?;
    m.add_class::<PySimulation>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    Ok(())
}

/// An actuator design (docs/formats.md, "Designs"): geometry, materials, chambers.
#[pyclass(name = "Design", module = "softkin", frozen)]
#[derive(Clone)]
pub(crate) struct PyDesign {
    pub(crate) design: Design,
}

#[pymethods]
impl PyDesign {
    /// A design from a TOML file (a path, `str` or `os.PathLike`) or from TOML text (a `str`
    /// holding a newline or `=`). Errors name the file and the field.
    #[staticmethod]
    fn from_toml(py: Python<'_>, source: &Bound<'_, PyAny>) -> PyResult<PyDesign> {
        let text_given = source
            .extract::<String>()
            .ok()
            .filter(|s| s.contains('\n') || s.contains('='));
        let (text, origin) = match text_given {
            Some(t) => (t, None),
            None => {
                let path: std::path::PathBuf = source
                    .extract()
                    .map_err(|_| error("Design.from_toml takes a path or TOML text".to_string()))?;
                let bytes = std::fs::read(&path)
                    .map_err(|e| error(format!("cannot read design {}: {e}", path.display())))?;
                let text = String::from_utf8(bytes).map_err(|e| {
                    error(format!(
                        "{}: byte {} is not UTF-8; softkin reads UTF-8 text",
                        path.display(),
                        e.utf8_error().valid_up_to()
                    ))
                })?;
                (text, Some(path))
            }
        };
        let design = py
            .detach(|| Design::from_toml_str(&text))
            .map_err(|e| match &origin {
                Some(p) => error(format!("{}: {e}", p.display())),
                None => error(format!("the design's TOML: {e}")),
            })?;
        Ok(PyDesign { design })
    }

    /// The built-in design (`designs/bending-actuator.toml`).
    #[staticmethod]
    fn default() -> PyDesign {
        PyDesign {
            design: softkin_sim::default_design(),
        }
    }

    /// The design's name.
    #[getter]
    fn name(&self) -> String {
        self.design.name.clone()
    }
    /// Undeformed length `[m]`.
    #[getter]
    fn length(&self) -> f64 {
        self.design.length
    }
    /// Number of chambers (the length of a pressure vector).
    #[getter]
    fn chambers(&self) -> usize {
        self.design.chambers.len()
    }
    /// Mass `[kg]`.
    #[getter]
    fn mass(&self) -> f64 {
        self.design.mass()
    }
    /// The largest pressure solved without `allow_beyond_range` `[Pa]`.
    #[getter]
    fn pressure_bound(&self) -> f64 {
        self.design.pressure_bound()
    }
    /// The hash of the design's physics (the datasets' `design_hash`).
    #[getter]
    fn physics_hash(&self) -> String {
        self.design.physics_hash()
    }
    /// The design as TOML text.
    fn to_toml(&self) -> String {
        self.design.to_toml_string()
    }
    fn __repr__(&self) -> String {
        format!(
            "Design({:?}, length={} m, chambers={})",
            self.design.name,
            self.design.length,
            self.design.chambers.len()
        )
    }
}

/// A solved load case: the rod's centre line, the surface paths, the tip frame.
#[pyclass(name = "Simulation", module = "softkin", frozen)]
pub(crate) struct PySimulation {
    sol: softkin_sim::Solution,
}

#[pymethods]
impl PySimulation {
    /// Surface paths `(k, n, 3)` `[m]` (path 0 on −x at the base, counter-clockwise seen from
    /// +z).
    #[getter]
    fn paths<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let k = self.sol.paths.len();
        let n = self.sol.paths.first().map_or(0, Vec::len);
        let data = self.sol.paths.iter().flatten().flatten().copied().collect();
        to_array(py, &[k, n, 3], data).into_any()
    }
    /// The centre line `(n, 3)` `[m]`, base first.
    #[getter]
    fn backbone<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let data = self.sol.backbone.iter().flatten().copied().collect();
        to_array(py, &[self.sol.backbone.len(), 3], data).into_any()
    }
    /// Undeformed arc length of each output point `(n,)` `[m]`.
    #[getter]
    fn s<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        to_array(py, &[self.sol.s.len()], self.sol.s.clone()).into_any()
    }
    /// Curvature and twist in the section frame at each output point `(n, 3)` `[1/m]`.
    #[getter]
    fn curvature<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let data = self.sol.curvature.iter().flatten().copied().collect();
        to_array(py, &[self.sol.curvature.len(), 3], data).into_any()
    }
    /// The tip frame, 4×4 `[[n b t, x], [0, 1]]`.
    #[getter]
    fn tip_frame<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        to_array(
            py,
            &[4, 4],
            crate::column_major_rows(&self.sol.tip_frame).to_vec(),
        )
        .into_any()
    }
    /// The tip position `[m]`.
    #[getter]
    fn tip_position<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        to_array(py, &[3], self.sol.tip_position().to_vec()).into_any()
    }
    /// Angle of the tip tangent from +z `[deg]`.
    #[getter]
    fn tip_angle_deg(&self) -> f64 {
        self.sol.tip_angle().to_degrees()
    }
    /// The reaction force at the base `[N]`.
    #[getter]
    fn base_force<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        to_array(py, &[3], self.sol.base_force.to_vec()).into_any()
    }
    /// The reaction moment at the base `[N·m]`.
    #[getter]
    fn base_moment<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        to_array(py, &[3], self.sol.base_moment.to_vec()).into_any()
    }
    /// The smallest and largest fibre strain.
    #[getter]
    fn fibre_strain(&self) -> (f64, f64) {
        (self.sol.fibre_strain[0], self.sol.fibre_strain[1])
    }
    /// The dimensionless tip residual of the shooting solve.
    #[getter]
    fn residual(&self) -> f64 {
        self.sol.residual
    }
    /// Shooting iterations.
    #[getter]
    fn iterations(&self) -> usize {
        self.sol.iterations
    }
    fn __repr__(&self) -> String {
        let p = self.sol.tip_position();
        format!(
            "Simulation(tip=({:.3}, {:.3}, {:.3}) mm, tip angle {:.2}°)",
            p[0] * 1e3,
            p[1] * 1e3,
            p[2] * 1e3,
            self.sol.tip_angle().to_degrees()
        )
    }
}

/// The chamber pressures `[Pa]` of `simulate`: one per chamber of `design`, within what it
/// can take unless `allow_beyond_range`.
fn design_pressures(
    pressure: &Bound<'_, PyAny>,
    design: &Design,
    allow_beyond_range: bool,
) -> PyResult<Vec<f64>> {
    let p = float_array(pressure, "pressure")?;
    if p.ndim() > 1 {
        return Err(error(format!(
            "pressure must be one number per chamber [Pa] ({} for {:?}), found shape {}",
            design.chambers.len(),
            design.name,
            shape_text(p.shape())
        )));
    }
    let pressure = c_order(&p).into_owned();
    if pressure.len() != design.chambers.len() {
        return Err(error(format!(
            "pressure has {} value(s); the design {:?} has {} chambers (one pressure each, in Pa)",
            pressure.len(),
            design.name,
            design.chambers.len()
        )));
    }
    // A pressure below vacuum is left to the solver, which names it.
    if let Some(p) = softkin_sim::plausible::pressure(&pressure, design, allow_beyond_range) {
        if let softkin_sim::plausible::PressureIssue::BeyondBound(bound) = p.issue {
            return Err(error(format!(
                "pressure[{}] = {} Pa is beyond what the design {:?} can take ({bound} Pa); \
                 allow_beyond_range=True solves it anyway",
                p.chamber, p.value, design.name
            )));
        }
    }
    Ok(pressure)
}

/// The load beside the pressures within the plausible (gravity at most 100 g, tip loads
/// bounded).
fn check_load(gravity: [f64; 3], tip_force: [f64; 3], tip_moment: [f64; 3]) -> PyResult<()> {
    if let Some(norm) = softkin_sim::plausible::gravity(gravity) {
        return Err(error(format!(
            "|gravity| = {norm:e} m/s² is beyond 100 g; gravity is in m/s² (Earth: [0, -9.81, 0]); \
             allow_beyond_range=True solves it anyway"
        )));
    }
    let names = ("gravity", "tip_force", "tip_moment");
    if let Some(why) = softkin_sim::plausible::load(gravity, tip_force, tip_moment, names) {
        return Err(error(format!(
            "{why}; allow_beyond_range=True solves it anyway"
        )));
    }
    Ok(())
}

/// Solve one load case of `design` in the built-in rod model.
#[pyfunction]
#[pyo3(signature = (design, pressure, *, gravity=None, tip_force=None, tip_moment=None, points=50, paths=3, steps=100, allow_beyond_range=false))]
#[allow(clippy::too_many_arguments)]
fn simulate(
    py: Python<'_>,
    design: Option<&PyDesign>,
    pressure: &Bound<'_, PyAny>,
    gravity: Option<&Bound<'_, PyAny>>,
    tip_force: Option<&Bound<'_, PyAny>>,
    tip_moment: Option<&Bound<'_, PyAny>>,
    points: usize,
    paths: usize,
    steps: usize,
    allow_beyond_range: bool,
) -> PyResult<PySimulation> {
    // As `softkin simulate` bounds its flags: beyond these a solve only runs out of memory.
    if points > 100_000 || steps > 1_000_000 || paths > 1_000 {
        return Err(error(format!(
            "points is at most 100000 (got {points}), steps at most 1000000 (got {steps}) and \
             paths at most 1000 (got {paths})"
        )));
    }
    let design = design.map_or_else(softkin_sim::default_design, |d| d.design.clone());
    let pressure = design_pressures(pressure, &design, allow_beyond_range)?;
    let (gravity, tip_force, tip_moment) = (
        vec3(gravity, "gravity")?,
        vec3(tip_force, "tip_force")?,
        vec3(tip_moment, "tip_moment")?,
    );
    if !allow_beyond_range {
        check_load(gravity, tip_force, tip_moment)?;
    }
    let case = LoadCase {
        pressure,
        gravity,
        tip_force,
        tip_moment,
    };
    let opts = SolveOptions {
        points,
        paths,
        steps,
        ..SolveOptions::default()
    };
    let sol = py
        .detach(|| -> Result<_, softkin_sim::SimError> {
            let sol = Simulator::new(&design, &opts)?.solve(&case)?;
            if !allow_beyond_range {
                sol.within_strain_range()?;
            }
            Ok(sol)
        })
        .map_err(|e| error(e.to_string()))?;
    Ok(PySimulation { sol })
}
