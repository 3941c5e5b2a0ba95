"""Shared fixtures: closed-form shapes and the CLI binary (for the comparisons with it)."""

import os
import pathlib
import shutil

import numpy as np
import pytest

import softkin

REPO = pathlib.Path(__file__).resolve().parents[3]


def path_angle(k, count):
    """Paths equally spaced from 180° (path 0 on −x), counter-clockwise about +z.

    The convention of docs/architecture.md, "Chambers and paths"."""
    return (np.pi + 2 * np.pi * k / count) % (2 * np.pi)


def arc(kappa, phi, length, s):
    """Points and frames [n b t] of the exact arc of curvature kappa in the plane at angle phi."""
    s = np.asarray(s, dtype=float)
    th = kappa * s
    c, si = np.cos(phi), np.sin(phi)
    if kappa == 0:
        x = np.stack([0 * s, 0 * s, s], axis=-1)
    else:
        r = (1 - np.cos(th)) / kappa
        x = np.stack([r * c, r * si, np.sin(th) / kappa], axis=-1)
    # R = Rz(phi) Ry(theta) Rz(-phi): the torsion-free frame of a planar arc.
    def rz(a):
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    frames = []
    for t in th:
        ry = np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
        frames.append(rz(phi) @ ry @ rz(-phi))
    return x, np.array(frames)


def surface_paths(x, frames, radius, count=3):
    """Paths around a centre line: x + r (cos a n + sin a b)."""
    out = []
    for k in range(count):
        a = path_angle(k, count)
        out.append(x + radius * (np.cos(a) * frames[:, :, 0] + np.sin(a) * frames[:, :, 1]))
    return np.array(out)


@pytest.fixture
def arc_paths():
    """An exact arc (κ = 5 /m, φ = 0.7 rad, 0.1 m) with 3 paths at 8 mm, 50 points each."""
    s = np.linspace(0, 0.1, 50)
    x, frames = arc(5.0, 0.7, 0.1, s)
    return surface_paths(x, frames, 0.008), x, frames


@pytest.fixture
def cli():
    """The softkin binary: $SOFTKIN_BIN, else target/{debug,release}/softkin, else on PATH."""
    candidates = [os.environ.get("SOFTKIN_BIN") and os.path.abspath(os.environ["SOFTKIN_BIN"])]
    candidates += [str(REPO / "target" / p / "softkin") for p in ("debug", "release")]
    candidates.append(shutil.which("softkin"))
    for c in candidates:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    pytest.skip("no softkin binary (build it: cargo build -p softkin-cli, or set SOFTKIN_BIN)")


def pytest_report_header(config):
    return f"softkin {softkin.__version__} from {softkin.__file__}"


_expected = os.environ.get("SOFTKIN_EXPECT_PACKAGE")
if _expected:
    # The Rust runner stages the freshly built module; an installed wheel must not shadow it.
    assert softkin.__file__.startswith(_expected), (softkin.__file__, _expected)
