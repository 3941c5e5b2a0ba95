"""Type stubs of softkin's extension module (re-exported by ``softkin``).

Units are SI throughout: m, rad, Pa, m/s², N, N·m; angles named ``*_deg`` are degrees. Frames
are 4×4 homogeneous matrices ``[[n b t, x], [0, 1]]`` (columns: normal, binormal, tangent,
origin). Array arguments accept anything ``numpy.asarray`` turns into float64; other dtypes and
non-contiguous arrays are copied.
"""

from os import PathLike
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple, Union, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

Array = NDArray[np.float64]
Params = Dict[str, Union[float, List[float]]]

class SoftkinError(ValueError):
    """An error softkin reports: bad input (it names the array, axis, sample or field and what
    would be valid), a fit or simulation that cannot be done, a file that cannot be read."""

def backbone(paths: Union[ArrayLike, "Sample"]) -> Array:
    """The backbone of surface paths ``(k, n, 3)`` [m] (paper eq. 1): the mean of the paths'
    points at each index, shape ``(n', 3)``; indices where every marker is missing (NaN) are
    left out. A backbone ``(n, 3)`` is returned as it is."""

def reference_frame(paths: Union[ArrayLike, "Sample"]) -> Array:
    """The reference tip frame of surface paths ``(k, n, 3)`` (paper eqs. 14–16), 4×4: tangent
    normal to the plane of the paths' tip points, normal toward path 0's tip point, origin at
    the backbone's tip [m]. For a backbone ``(n, 3)`` only the tangent is known (n, b NaN)."""

def fit(
    data: Union[ArrayLike, "Sample"],
    model: Optional[str] = None,
    *,
    representation: Optional[str] = None,
    tip_frame: Optional[ArrayLike] = None,
    relative_accuracy: float = ...,
    frame_steps: int = ...,
    objective: str = ...,
) -> "Fit":
    """Fit ``model`` ("pcc", "epcc" or "hermite", the default; ``representation=`` is an alias)
    to one sample: surface paths ``(k, n, 3)`` with k ≥ 3 (NaN in all three coordinates: a
    missing marker), a backbone ``(n, 3)`` [m] (then ``tip_frame``, a measured 4×4 tip pose,
    gives the reference normal), or a :class:`Sample`.

    Options: ``relative_accuracy`` of distances relative to the backbone's length, in
    (0, 1e-3] (default 1e-9); ``frame_steps``, double-reflection steps per unit parameter
    (default 64); ``objective`` of the spline, "mean_deviation" (default) or "least_squares".
    Raises :class:`SoftkinError` for bad input or a fit that cannot be done."""

def fit_robot(
    sample: "Sample",
    model: Optional[str] = None,
    *,
    representation: Optional[str] = None,
    relative_accuracy: float = ...,
    frame_steps: int = ...,
    objective: str = ...,
) -> "RobotFit":
    """Fit ``model`` to every segment of a robot sample in its own base frame and judge the
    chain rebuilt from the fits (docs/robot.md, "Fitting a robot sample")."""

class RobotFit:
    """A robot sample's fits."""

    @property
    def segments(self) -> List["Fit"]:
        """Per segment, base first, its fit in its own base frame."""
    @property
    def base_frames(self) -> Array:
        """The segments' measured base frames ``(S, 4, 4)`` in the robot's base frame."""
    @property
    def mountings(self) -> List[Optional[Array]]:
        """The measured mounting M_k (4×4) below each segment (None for segment 0)."""
    @property
    def chained_frames(self) -> Array:
        """Each segment's chained base frame, then the robot's end frame ``(S + 1, 4, 4)``."""
    @property
    def chain(self) -> Dict[str, Optional[float]]:
        """``tip_position_error``, ``mean_deviation``, ``max_deviation`` [m],
        ``tip_tangent_error_deg``, ``tip_normal_error_deg``, ``tip_binormal_error_deg``."""
    def to_dict(self) -> Dict[str, Any]:
        """The fits file's record."""

def fit_batch_arrays(
    data: ArrayLike,
    model: Optional[str] = None,
    *,
    representation: Optional[str] = None,
    threads: Optional[int] = None,
    **options: Any,
) -> Dict[str, Any]:
    """The columns behind :func:`softkin.fit_batch` (use that)."""

def double_reflection(
    points: ArrayLike, tangents: ArrayLike, frame0: Optional[ArrayLike] = None
) -> Array:
    """Rotation-minimising frames by the double reflection method (paper eqs. 9–13): points
    ``(n, 3)`` [m], tangents ``(n, 3)`` (normalised here), the first frame ``frame0`` (4×4 or a
    3×3 rotation ``[n b t]`` whose tangent is the first tangent; default identity). Returns
    ``(n, 4, 4)``; frame i has origin ``points[i]``."""

class Configuration:
    """A configuration of one representation, with its curve and frames.

    ``Configuration(model, params)`` builds one from parameters as in fits files: pcc
    ``kappa`` [1/m], ``phi`` [rad], ``length`` [m]; epcc ``kappa``, ``phi``, ``arc_length``,
    ``base_length``, ``tip_length`` [m]; hermite ``tip`` [m] (3), ``tip_tangent`` (3, unit),
    ``m0``, ``m1`` [m]. The curve parameter u runs 0 (base) → 1 (tip); it is uniform in arc
    length for the arcs, not for the spline (``*_at_length`` take arc-length fractions)."""

    def __init__(self, model: str, params: Params, *, frame_steps: int = 64) -> None: ...
    @property
    def model(self) -> str: ...
    @property
    def params(self) -> Params: ...
    @property
    def length(self) -> float:
        """The curve's length [m]."""
    @property
    def tip_frame(self) -> Array:
        """The tip frame, 4×4 (the spline's by double reflection)."""
    @overload
    def curve(self, u: float) -> Array: ...
    @overload
    def curve(self, u: ArrayLike) -> Array: ...
    def curve(self, u: Any) -> Array:
        """Points [m] at parameters u in [0, 1]: ``(3,)`` for a number, ``(m, 3)`` for an array."""
    def frames(self, u: Any) -> Array:
        """Frames at parameters u in [0, 1]: ``(4, 4)`` for a number, ``(m, 4, 4)`` for an
        array (closed form for the arcs; rotation-minimising for the spline)."""
    def parameter_at_length(self, f: Any) -> Any:
        """The curve parameter at arc-length fractions f in [0, 1]."""
    def curve_at_length(self, f: Any) -> Array:
        """Points [m] at arc-length fractions f in [0, 1]."""
    def frames_at_length(self, f: Any) -> Array:
        """Frames at arc-length fractions f in [0, 1]."""

class Fit:
    """The fit of one sample (paper Sec. V): configuration, deviations, tip errors."""

    @property
    def model(self) -> str: ...
    @property
    def params(self) -> Params:
        """Fitted parameters (SI units), as in fits files."""
    @property
    def configuration(self) -> Configuration: ...
    @property
    def mean_deviation(self) -> float:
        """Mean distance of the backbone points to the curve [m]."""
    @property
    def max_deviation(self) -> float:
        """Largest distance of a backbone point to the curve [m]."""
    @property
    def tip_position_error(self) -> float:
        """Distance between the curve's tip and the backbone's tip [m]."""
    @property
    def tip_tangent_error_deg(self) -> float: ...
    @property
    def tip_normal_error_deg(self) -> Optional[float]:
        """None when the data give no reference normal (a backbone without tip frame)."""
    @property
    def tip_binormal_error_deg(self) -> Optional[float]: ...
    @property
    def tip_error_deg(self) -> Dict[str, Optional[float]]:
        """{"tangent", "normal", "binormal"} [deg]."""
    @property
    def tip_frame(self) -> Array:
        """The model's tip frame, 4×4 (the files' 16 numbers are this matrix column-major)."""
    @property
    def converged(self) -> bool:
        """Whether the optimiser converged and the data keep the conventions."""
    @property
    def termination(self) -> str:
        """How the optimiser stopped, as in fits files."""
    @property
    def iterations(self) -> int: ...
    @property
    def warnings(self) -> List[str]: ...
    def to_dict(self) -> Dict[str, Any]:
        """The fit as the record of a fits file."""
    def curve(self, u: Any) -> Array: ...
    def frames(self, u: Any) -> Array: ...
    def curve_at_length(self, f: Any) -> Array: ...
    def frames_at_length(self, f: Any) -> Array: ...

def mounting(twist: float = 0.0, offset: float = 0.0) -> Array:
    """The mounting between two segments, 4×4 in the previous segment's tip frame: a connector
    ``offset`` [m] along its tip tangent, then a turn by ``twist`` [rad] about it."""

class Chain:
    """A robot for forward kinematics: segments (``Configuration`` or ``Fit``, any mix of
    representations, base first) joined by ``mountings`` (4×4, one fewer; default identity)
    on a ``base`` frame (default identity). Poses are 4×4 in the robot's base frame."""

    def __init__(
        self,
        segments: List[Union[Configuration, "Fit"]],
        mountings: Optional[List[ArrayLike]] = None,
        *,
        base: Optional[ArrayLike] = None,
        frame_steps: int = 4,
    ) -> None: ...
    def __len__(self) -> int: ...
    @property
    def segments(self) -> List[Configuration]:
        """The segments' configurations, base first (each in its own base frame)."""
    @property
    def end_pose(self) -> Array:
        """The robot's end pose, 4×4."""
    @property
    def base_frames(self) -> Array:
        """Each segment's base frame ``(S, 4, 4)``."""
    def pose(self, index: int, u: Optional[float] = None, *, f: Optional[float] = None) -> Array:
        """The pose on segment ``index`` at its curve parameter ``u`` or arc-length fraction ``f``."""
    def frames_along(self, per_segment: int = 20) -> Tuple[List[int], Array, Array]:
        """``(segment, f, frames (m, 4, 4))`` at equal arc-length fractions of each segment."""

class Design:
    """An actuator design (docs/formats.md, "Designs")."""

    @staticmethod
    def from_toml(source: Union[str, "PathLike[str]"]) -> "Design":
        """From a TOML file, or TOML text (a str holding a newline or '=')."""
    @staticmethod
    def default() -> "Design":
        """The built-in design, ``designs/bending-actuator.toml``."""
    @property
    def name(self) -> str: ...
    @property
    def length(self) -> float:
        """Undeformed length [m]."""
    @property
    def chambers(self) -> int: ...
    @property
    def mass(self) -> float:
        """[kg]"""
    @property
    def pressure_bound(self) -> float:
        """The largest pressure solved without ``allow_beyond_range`` [Pa]."""
    @property
    def physics_hash(self) -> str: ...
    def to_toml(self) -> str: ...

class Simulation:
    """A solved load case of the rod model."""

    @property
    def paths(self) -> Array:
        """Surface paths ``(k, n, 3)`` [m]."""
    @property
    def backbone(self) -> Array:
        """Centre line ``(n, 3)`` [m], base first."""
    @property
    def s(self) -> Array:
        """Undeformed arc length of each point ``(n,)`` [m]."""
    @property
    def curvature(self) -> Array:
        """Curvature and twist in the section frame ``(n, 3)`` [1/m]."""
    @property
    def tip_frame(self) -> Array: ...
    @property
    def tip_position(self) -> Array: ...
    @property
    def tip_angle_deg(self) -> float: ...
    @property
    def base_force(self) -> Array:
        """[N]"""
    @property
    def base_moment(self) -> Array:
        """[N·m]"""
    @property
    def fibre_strain(self) -> Tuple[float, float]: ...
    @property
    def residual(self) -> float: ...
    @property
    def iterations(self) -> int: ...

def simulate(
    design: Optional[Design],
    pressure: ArrayLike,
    *,
    gravity: Optional[ArrayLike] = None,
    tip_force: Optional[ArrayLike] = None,
    tip_moment: Optional[ArrayLike] = None,
    points: int = 50,
    paths: int = 3,
    steps: int = 100,
    allow_beyond_range: bool = False,
) -> Simulation:
    """Solve one load case in the built-in Cosserat-rod model (as ``softkin simulate``):
    ``pressure`` one gauge pressure per chamber [Pa], ``gravity`` [m/s²] (e.g. [0, -9.81, 0]),
    a dead ``tip_force`` [N] and ``tip_moment`` [N·m]. ``design=None`` is the built-in design.
    Pressures beyond the design's bound, gravity beyond 100 g and fibre strains beyond the
    material law's range are refused unless ``allow_beyond_range``."""

class Sample:
    """One sample of a dataset."""

    def __init__(
        self,
        id: str,
        *,
        paths: Optional[ArrayLike] = None,
        backbone: Optional[ArrayLike] = None,
        tip_frame: Optional[ArrayLike] = None,
        pressure: Optional[ArrayLike] = None,
        inputs: Optional[ArrayLike] = None,
        gravity: Optional[ArrayLike] = None,
    ) -> None: ...
    @property
    def id(self) -> str: ...
    @property
    def paths(self) -> Optional[Array]:
        """``(k, n, 3)`` [m], NaN for a missing marker."""
    @property
    def backbone(self) -> Optional[Array]: ...
    @property
    def tip_frame(self) -> Optional[Array]: ...
    @property
    def pressure(self) -> Array:
        """``(c,)`` [Pa]"""
    @property
    def inputs(self) -> Array: ...
    @property
    def gravity(self) -> Array:
        """``(3,)`` [m/s²]"""
    @property
    def is_robot(self) -> bool: ...
    @property
    def segments(self) -> List[Dict[str, Optional[Array]]]:
        """A robot sample's segments: ``paths``, ``backbone``, ``tip_frame``, ``base_frame``."""

class Dataset:
    """A dataset: samples, provenance, failed cases, rejected samples."""

    def __init__(self, samples: Sequence[Sample], *, source: Optional[Dict[str, Any]] = None) -> None: ...
    @staticmethod
    def load(path: Union[str, "PathLike[str]"]) -> "Dataset":
        """JSON, ``.npz``, or the CSV pair (a folder or a ``.csv`` path), as ``softkin fit``."""
    def save(self, path: Union[str, "PathLike[str]"]) -> None:
        """In the form the path names; replaced atomically."""
    def __len__(self) -> int: ...
    def __getitem__(self, index: int) -> Sample: ...
    def __iter__(self) -> Iterator[Sample]: ...
    @property
    def ids(self) -> List[str]: ...
    @property
    def source(self) -> Dict[str, Any]: ...
    @property
    def rejected(self) -> List[Dict[str, Any]]:
        """``index``, ``id``, ``reason`` of each sample the reader rejected."""
    @property
    def failed(self) -> List[Dict[str, Any]]: ...
    @property
    def paths(self) -> Array:
        """All samples' paths ``(N, k, n, 3)`` (same shape for all)."""
    @property
    def pressure(self) -> Array:
        """``(N, c)`` [Pa]"""
    @property
    def gravity(self) -> Array:
        """``(N, 3)`` [m/s²]"""

class Prediction:
    """Predicted configurations; leading axis N unless one row ``(c,)`` was given."""

    @property
    def configuration(self) -> Union[Configuration, List[Configuration]]: ...
    @property
    def params(self) -> Union[Params, List[Params]]: ...
    @property
    def inputs(self) -> Array: ...
    @property
    def tip_frame(self) -> Array:
        """``(N, 4, 4)`` or ``(4, 4)``"""
    @property
    def tip_position(self) -> Array:
        """``(N, 3)`` or ``(3,)`` [m]"""
    @property
    def backbone(self) -> Array:
        """``(N, points, 3)`` or ``(points, 3)`` [m], uniform in the curve parameter."""
    def __len__(self) -> int: ...

class RobotModel:
    """A robot model trained by ``softkin train`` on a robot dataset (docs/robot.md)."""

    @staticmethod
    def load(folder: Union[str, "PathLike[str]"]) -> "RobotModel": ...
    @property
    def representation(self) -> str: ...
    @property
    def segments(self) -> int: ...
    @property
    def networks(self) -> str:
        """``"one"`` or ``"per_segment"``."""
    @property
    def input_names(self) -> List[str]: ...
    @property
    def mountings(self) -> Array:
        """The mean measured mounting of each joint ``(S − 1, 4, 4)``."""
    def predict(
        self,
        pressure: Optional[ArrayLike] = None,
        gravity: Optional[ArrayLike] = None,
        *,
        inputs: Optional[ArrayLike] = None,
    ) -> Chain:
        """The predicted robot for every chamber's pressure [Pa] ``(c,)`` (or ``inputs=`` for
        a model of other actuation): a ``Chain`` of the predicted configurations on the model's
        mountings, base at the identity."""

class TrainedModel:
    """A model trained by ``softkin train`` (``softkin.Model`` is its older name)."""

    @staticmethod
    def load(folder: Union[str, "PathLike[str]"]) -> "TrainedModel": ...
    @property
    def representation(self) -> str: ...
    @property
    def input_names(self) -> List[str]: ...
    @property
    def takes_pressure(self) -> bool: ...
    @property
    def gravity_input(self) -> bool: ...
    @property
    def training_gravity(self) -> Optional[Tuple[float, float, float]]: ...
    @property
    def training_range(self) -> List[Tuple[float, float]]: ...
    @property
    def dropped_inputs(self) -> List[str]: ...
    def predict(
        self,
        pressure: Optional[ArrayLike] = None,
        gravity: Optional[ArrayLike] = None,
        *,
        inputs: Optional[ArrayLike] = None,
        points: int = 50,
    ) -> Prediction:
        """Pressures [Pa] ``(c,)`` or ``(N, c)`` (or ``inputs=`` for a model trained on other
        actuation), gravity [m/s²] when the model takes it. Inputs outside the training range
        give a ``UserWarning``."""
    def inverse(
        self,
        position: ArrayLike,
        tangent: Optional[ArrayLike] = None,
        *,
        tangent_weight: float = ...,
        gravity: Optional[ArrayLike] = None,
        bounds: Optional[List[Tuple[float, float]]] = None,
        tolerance: float = 1e-6,
        starts: int = 8,
        max_iterations: int = 100,
    ) -> Union[Dict[str, Any], List[Dict[str, Any]]]:
        """Inverse kinematics (``softkin ik``): the actuation inside the training range (or
        ``bounds``) that puts the predicted tip at ``position`` [m] ``(3,)`` — or a trajectory
        ``(N, 3)``, warm-started point to point — optionally with a tip ``tangent`` weighted by
        ``tangent_weight`` [m/rad]. Returns a dict per target: ``actuation``, ``position``,
        ``tangent``, ``position_error`` [m], ``tangent_error`` [rad], ``error``, ``reached``,
        ``at_bound``, ``iterations``, ``starts``."""
