//! Forward kinematics of a chain of segments (`softkin fk`'s library call): `Chain` and
//! `mounting`.

use pyo3::prelude::*;
use pyo3::types::PyList;
use softkin::{Chain, Frame, Mounting, Station};

use crate::fit::{PyConfiguration, PyFit};
use crate::{error, frame_array, frame_rows, to_array};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyChain>()?;
    m.add_function(wrap_pyfunction!(mounting, m)?)?;
    Ok(())
}

/// The mounting between two segments as a 4×4 frame in the previous segment's tip frame: a
/// connector `offset` [m] along its tip tangent, then a turn by `twist` [rad] about it.
#[pyfunction]
#[pyo3(signature = (twist=0.0, offset=0.0))]
fn mounting<'py>(py: Python<'py>, twist: f64, offset: f64) -> PyResult<Bound<'py, PyAny>> {
    if !(twist.is_finite() && offset.is_finite()) {
        return Err(error(format!(
            "twist ({twist}) and offset ({offset}) must be finite numbers (rad, m)"
        )));
    }
    Ok(frame_array(py, &Mounting { twist, offset }.frame()).into_any())
}

/// A configuration from a `Configuration` or a `Fit`.
fn configuration(obj: &Bound<'_, PyAny>, k: usize) -> PyResult<softkin::Configuration> {
    if let Ok(c) = obj.cast::<PyConfiguration>() {
        return Ok(c.get().config);
    }
    if let Ok(f) = obj.cast::<PyFit>() {
        return Ok(f.get().configuration_value());
    }
    Err(error(format!(
        "segments[{k}] must be a softkin.Configuration or a softkin.Fit, found {}",
        obj.get_type().name()?
    )))
}

/// A robot: segments (any mix of pcc / epcc / hermite configurations, base first) joined by
/// mountings (4×4 frames, one fewer than the segments; see `mounting`), on a base frame.
/// Poses are 4×4 `[[n b t, x], [0, 1]]` in the robot's base frame.
#[pyclass(name = "Chain", module = "softkin", frozen)]
pub(crate) struct PyChain {
    pub(crate) chain: Chain,
}

#[pymethods]
impl PyChain {
    #[new]
    #[pyo3(signature = (segments, mountings=None, *, base=None, frame_steps=softkin::CHAIN_FRAME_STEPS))]
    fn new(
        segments: &Bound<'_, PyList>,
        mountings: Option<&Bound<'_, PyList>>,
        base: Option<&Bound<'_, PyAny>>,
        frame_steps: usize,
    ) -> PyResult<PyChain> {
        let configs = segments
            .iter()
            .enumerate()
            .map(|(k, s)| configuration(&s, k))
            .collect::<PyResult<Vec<_>>>()?;
        let frames: Vec<Frame> = match mountings {
            None => vec![Frame::identity(); configs.len().saturating_sub(1)],
            Some(list) => list
                .iter()
                .enumerate()
                .map(|(k, m)| crate::frame_from_py(&m, &format!("mountings[{k}]")))
                .collect::<PyResult<_>>()?,
        };
        if !(1..=1_000_000).contains(&frame_steps) {
            return Err(error(format!(
                "frame_steps is {frame_steps}; it must be 1 to 1000000"
            )));
        }
        let mut chain = Chain::new(configs, frames)
            .map_err(|e| error(e.to_string()))?
            .with_frame_steps(frame_steps);
        if let Some(b) = base.filter(|b| !b.is_none()) {
            chain = chain
                .with_base(crate::frame_from_py(b, "base")?)
                .map_err(|e| error(e.to_string()))?;
        }
        Ok(PyChain { chain })
    }

    /// The number of segments.
    fn __len__(&self) -> usize {
        self.chain.segments().len()
    }

    /// The segments' configurations, base first (each in its own base frame).
    #[getter]
    fn segments(&self) -> Vec<crate::fit::PyConfiguration> {
        self.chain
            .segments()
            .iter()
            .map(|c| crate::fit::PyConfiguration {
                config: *c,
                frame_steps: softkin::DEFAULT_FRAME_STEPS,
            })
            .collect()
    }

    /// The robot's end pose, 4×4.
    #[getter]
    fn end_pose<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        frame_array(py, &self.chain.end_pose()).into_any()
    }

    /// Each segment's base frame `(S, 4, 4)`.
    #[getter]
    fn base_frames<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let frames = self.chain.base_frames();
        let data: Vec<f64> = frames.iter().flat_map(frame_rows).collect();
        to_array(py, &[frames.len(), 4, 4], data).into_any()
    }

    /// The pose on segment `index` at its curve parameter `u`, or at the arc-length fraction
    /// `f` of the segment (give one), 4×4.
    #[pyo3(signature = (index, u=None, *, f=None))]
    fn pose<'py>(
        &self,
        py: Python<'py>,
        index: usize,
        u: Option<f64>,
        f: Option<f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let station = match (u, f) {
            (Some(u), None) => Station::Parameter(u),
            (None, Some(f)) => Station::LengthFraction(f),
            _ => {
                return Err(error(
                    "give u (the curve parameter) or f (the arc-length fraction)",
                ))
            }
        };
        let x = match station {
            Station::Parameter(x) | Station::LengthFraction(x) => x,
        };
        if !(0.0..=1.0).contains(&x) {
            return Err(error(format!("{x} must lie in [0, 1]")));
        }
        let p = self
            .chain
            .pose(index, station)
            .map_err(|e| error(e.to_string()))?;
        Ok(frame_array(py, &p).into_any())
    }

    /// Frames along the whole robot, `per_segment` stations per segment at equal arc-length
    /// fractions, base first: `(segment (m,), f (m,), frames (m, 4, 4))` (a segment's tip and
    /// the next one's base are both listed: they differ by the mounting).
    #[pyo3(signature = (per_segment=20))]
    fn frames_along<'py>(
        &self,
        py: Python<'py>,
        per_segment: usize,
    ) -> PyResult<(Vec<usize>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        if per_segment < 2 {
            return Err(error("per_segment must be at least 2"));
        }
        let along = self.chain.frames_along(per_segment);
        let segs = along.iter().map(|a| a.0).collect();
        let us = along.iter().map(|a| a.1).collect();
        let data: Vec<f64> = along.iter().flat_map(|a| frame_rows(&a.2)).collect();
        Ok((
            segs,
            to_array(py, &[along.len()], us).into_any(),
            to_array(py, &[along.len(), 4, 4], data).into_any(),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "Chain({})",
            self.chain
                .segments()
                .iter()
                .map(|c| c.model().name())
                .collect::<Vec<_>>()
                .join(", ")
        )
    }
}
