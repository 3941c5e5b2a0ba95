"""softkin: kinematic models of soft pneumatic actuators, on NumPy arrays.

After Wiese, Rüstmann and Raatz, "Kinematic Modeling of a Soft Pneumatic Actuator Using Cubic
Hermite Splines" (IROS 2019). Surface paths ``(k, n, 3)`` (or a backbone ``(n, 3)``) are
condensed to a backbone, fitted with conventional PCC, extended PCC or the cubic Hermite
spline, and judged by the mean deviation and the tip angle errors of tangent, normal and
binormal; the spline's frames are rotation-minimising (double reflection).

Conventions (docs/architecture.md): SI units everywhere (m, rad, Pa, m/s², N); the actuator is
clamped at the origin with its undeformed axis along +z; frames are 4×4 ``[[n b t, x], [0, 1]]``;
arrays are float64 (other dtypes and non-contiguous arrays are copied); NaN in all three coordinates
of a path point is a missing marker. Errors raise :class:`SoftkinError`, a ``ValueError``.
"""

from __future__ import annotations

from typing import Any, List, Optional

import numpy as np

from ._native import (
    Chain,
    Configuration,
    Dataset,
    Design,
    Fit,
    TrainedModel,
    RobotModel,
    Prediction,
    RobotFit,
    Sample,
    Simulation,
    SoftkinError,
    __version__,
    backbone,
    double_reflection,
    fit,
    fit_robot,
    mounting,
    reference_frame,
    simulate,
)
from . import _native

#: The older name of ``TrainedModel`` (a model ``softkin train`` wrote), kept for scripts.
Model = TrainedModel

__all__ = [
    "BatchFit",
    "Chain",
    "Configuration",
    "Dataset",
    "Design",
    "Fit",
    "TrainedModel",
    "Model",
    "RobotModel",
    "Prediction",
    "RobotFit",
    "Sample",
    "Simulation",
    "SoftkinError",
    "__version__",
    "backbone",
    "double_reflection",
    "fit",
    "fit_batch",
    "fit_robot",
    "mounting",
    "reference_frame",
    "simulate",
]

# The structured dtype of each model's parameters (SI units), in the fits files' order.
PARAM_DTYPES = {
    "pcc": np.dtype([("kappa", "f8"), ("phi", "f8"), ("length", "f8")]),
    "epcc": np.dtype(
        [
            ("kappa", "f8"),
            ("phi", "f8"),
            ("arc_length", "f8"),
            ("base_length", "f8"),
            ("tip_length", "f8"),
        ]
    ),
    "hermite": np.dtype(
        [("tip", "f8", (3,)), ("tip_tangent", "f8", (3,)), ("m0", "f8"), ("m1", "f8")]
    ),
}


class BatchFit:
    """The fits of a batch of N samples (:func:`fit_batch`).

    Arrays of shape ``(N,)`` unless said: ``mean_deviation``, ``max_deviation`` and
    ``tip_position_error`` [m]; ``tip_tangent_error_deg``, ``tip_normal_error_deg``,
    ``tip_binormal_error_deg`` [deg]; ``iterations``; ``converged`` (bool); ``tip_frame``
    ``(N, 4, 4)``; ``params``, a structured array (fields as in fits files). A sample whose fit
    failed has NaN in every number, ``converged`` False, and its message in ``errors[i]``
    (``None`` for the others); ``warnings[i]`` lists the fit's warnings; ``ok`` is the mask of
    the samples fitted.
    """

    model: str
    mean_deviation: np.ndarray
    max_deviation: np.ndarray
    tip_position_error: np.ndarray
    tip_tangent_error_deg: np.ndarray
    tip_normal_error_deg: np.ndarray
    tip_binormal_error_deg: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    tip_frame: np.ndarray
    params: np.ndarray
    errors: List[Optional[str]]
    warnings: List[List[str]]
    ok: np.ndarray

    def __init__(self, columns: dict) -> None:
        self.model = columns["model"]
        for name in (
            "mean_deviation",
            "max_deviation",
            "tip_position_error",
            "tip_tangent_error_deg",
            "tip_normal_error_deg",
            "tip_binormal_error_deg",
            "tip_frame",
        ):
            setattr(self, name, columns[name])
        self.iterations = columns["iterations"]
        self.converged = np.asarray(columns["converged"], dtype=bool)
        n = len(self.converged)
        params = np.empty(n, dtype=PARAM_DTYPES[self.model])
        for field, values in columns["params"].items():
            params[field] = values
        self.params = params
        self.errors = columns["errors"]
        self.warnings = columns["warnings"]
        self.ok = np.array([e is None for e in self.errors], dtype=bool)

    def __len__(self) -> int:
        return len(self.converged)

    def __repr__(self) -> str:
        failed = int((~self.ok).sum())
        mean = float(np.nanmean(self.mean_deviation)) if self.ok.any() else float("nan")
        return (
            f"BatchFit({self.model!r}, {len(self)} samples, {failed} failed, "
            f"mean deviation {mean:.3e} m)"
        )


def fit_batch(
    data: Any,
    model: Optional[str] = None,
    *,
    representation: Optional[str] = None,
    threads: Optional[int] = None,
    **options: Any,
) -> BatchFit:
    """Fit ``model`` to a batch on all cores (or ``threads``), with the GIL released.

    ``data``: surface paths ``(N, k, n, 3)`` (NaN for a missing marker) or backbones
    ``(N, n, 3)`` [m], or a :class:`Dataset` (its samples as they are: their own backbones and
    tip frames included). A sample that cannot be fitted does not raise: its error is in
    ``errors[i]``. Options as for :func:`fit`.
    """
    columns = _native.fit_batch_arrays(
        data, model, representation=representation, threads=threads, **options
    )
    return BatchFit(columns)
