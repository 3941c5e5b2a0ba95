"""Fits through the Python API, against closed forms and NumPy evaluations of the paper's eqs."""

import numpy as np
import pytest

import softkin
from conftest import arc, surface_paths


def test_an_exact_arc_is_fitted_exactly_by_pcc(arc_paths):
    paths, x, frames = arc_paths
    f = softkin.fit(paths, "pcc")
    assert f.model == "pcc" and f.converged
    assert f.params["kappa"] == pytest.approx(5.0, rel=1e-9)
    assert f.params["phi"] == pytest.approx(0.7, abs=1e-9)
    assert f.params["length"] == pytest.approx(0.1, rel=1e-9)
    assert f.mean_deviation < 1e-12 and f.max_deviation < 1e-12
    assert f.tip_tangent_error_deg < 1e-7
    assert f.tip_normal_error_deg < 1e-7 and f.tip_binormal_error_deg < 1e-7
    # The backbone of three equally spaced paths is the centre line (eq. 1).
    np.testing.assert_allclose(softkin.backbone(paths), x, atol=1e-15)
    # Frames along the arc: the closed-form torsion-free frame.
    u = np.linspace(0, 1, 7)
    got = f.frames(u)
    s = u * 0.1
    xs, rs = arc(5.0, 0.7, 0.1, s)
    np.testing.assert_allclose(got[:, :3, :3], rs, atol=1e-12)
    np.testing.assert_allclose(got[:, :3, 3], xs, atol=1e-15)
    np.testing.assert_allclose(got[:, 3], np.tile([0, 0, 0, 1.0], (7, 1)))
    np.testing.assert_allclose(f.tip_frame, got[-1], atol=1e-12)
    # Arc-length fractions are the parameter for arcs.
    np.testing.assert_allclose(f.curve_at_length(u), f.curve(u), atol=1e-15)
    # The reference frame of the paths is the arc's tip frame.
    np.testing.assert_allclose(softkin.reference_frame(paths), got[-1], atol=1e-12)


def test_a_backbone_alone_has_no_reference_normal(arc_paths):
    _, x, frames = arc_paths
    f = softkin.fit(x, "pcc")
    assert f.mean_deviation < 1e-12
    assert f.tip_normal_error_deg is None and f.tip_binormal_error_deg is None
    # A measured tip frame gives the normal back.
    tip = np.eye(4)
    tip[:3, :3] = frames[-1]
    tip[:3, 3] = x[-1]
    g = softkin.fit(x, "pcc", tip_frame=tip)
    assert g.tip_normal_error_deg < 1e-7


def hermite_numpy(p, u):
    """Paper eqs. 2–3: H(u) = h00 p0 + h10 m0 t0 + h01 p1 + h11 m1 t1, p0 = 0, t0 = +z."""
    u = np.asarray(u)[:, None]
    h10 = u**3 - 2 * u**2 + u
    h01 = -2 * u**3 + 3 * u**2
    h11 = u**3 - u**2
    t0 = np.array([0.0, 0.0, 1.0])
    return h10 * p["m0"] * t0 + h01 * np.array(p["tip"]) + h11 * p["m1"] * np.array(p["tip_tangent"])


def hermite_deriv(p, u):
    u = np.asarray(u)[:, None]
    d10 = 3 * u**2 - 4 * u + 1
    d01 = -6 * u**2 + 6 * u
    d11 = 3 * u**2 - 2 * u
    t0 = np.array([0.0, 0.0, 1.0])
    return d10 * p["m0"] * t0 + d01 * np.array(p["tip"]) + d11 * p["m1"] * np.array(p["tip_tangent"])


def double_reflection_numpy(x, t, r0):
    """Wang et al.'s double reflection (paper eqs. 9–13) on points x and unit tangents t."""
    r = [r0[:, 0]]
    for i in range(len(x) - 1):
        v1 = x[i + 1] - x[i]
        c1 = v1 @ v1
        rl = r[-1] - 2 / c1 * (v1 @ r[-1]) * v1
        tl = t[i] - 2 / c1 * (v1 @ t[i]) * v1
        v2 = t[i + 1] - tl
        c2 = v2 @ v2
        r.append(rl - 2 / c2 * (v2 @ rl) * v2 if c2 > 0 else rl)
    n = np.array(r)
    b = np.cross(t, n)
    return n, b


def test_the_hermite_fit_matches_a_numpy_evaluation_of_the_paper():
    sim = softkin.simulate(None, [23e3, 0, 0], gravity=[0, -9.81, 0])
    f = softkin.fit(sim.paths, "hermite")
    assert f.converged and f.model == "hermite"
    p = f.params
    u = np.linspace(0, 1, 101)
    np.testing.assert_allclose(f.curve(u), hermite_numpy(p, u), atol=1e-15)
    # The mean deviation: each backbone point's distance to the spline, by Newton from the
    # nearest of a dense sampling.
    b = softkin.backbone(sim.paths)
    dense = np.linspace(0, 1, 4001)
    h = hermite_numpy(p, dense)
    us = dense[np.argmin(((b[:, None, :] - h[None]) ** 2).sum(-1), axis=1)]
    for _ in range(8):
        d = hermite_numpy(p, us) - b
        dh = hermite_deriv(p, us)
        # Second derivative by central difference is enough for Newton's convergence here.
        e = 1e-6
        d2 = (hermite_deriv(p, np.clip(us + e, 0, 1)) - hermite_deriv(p, np.clip(us - e, 0, 1))) / (2 * e)
        g = (d * dh).sum(1)
        gg = (dh * dh).sum(1) + (d * d2).sum(1)
        us = np.clip(us - g / gg, 0, 1)
    dist = np.linalg.norm(hermite_numpy(p, us) - b, axis=1)
    assert f.mean_deviation == pytest.approx(dist.mean(), rel=1e-8)
    assert f.max_deviation == pytest.approx(dist.max(), rel=1e-8)
    # The tip frame: double reflection along the spline with 4096 steps, in NumPy.
    uu = np.linspace(0, 1, 4097)
    x = hermite_numpy(p, uu)
    t = hermite_deriv(p, uu)
    t /= np.linalg.norm(t, axis=1)[:, None]
    n, bn = double_reflection_numpy(x, t, np.eye(3))
    tip = f.tip_frame
    angle = np.arctan2(np.linalg.norm(np.cross(tip[:3, 0], n[-1])), tip[:3, 0] @ n[-1])
    assert angle < 1e-8, angle
    np.testing.assert_allclose(tip[:3, 2], t[-1], atol=1e-12)
    np.testing.assert_allclose(tip[:3, 3], p["tip"], atol=1e-15)
    # softkin.double_reflection on the same points is the same recurrence.
    frames = softkin.double_reflection(x, t, np.eye(3))
    np.testing.assert_allclose(frames[:, :3, 0], n, atol=1e-12)
    np.testing.assert_allclose(frames[:, :3, 1], bn, atol=1e-12)
    np.testing.assert_allclose(frames[:, :3, 3], x)


def test_arc_length_fractions_of_the_spline():
    sim = softkin.simulate(None, [25e3, 0, 0], gravity=[0, -9.81, 0])
    f = softkin.fit(sim.paths, "hermite")
    dense = f.curve(np.linspace(0, 1, 200001))
    seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)
    cum = np.concatenate([[0], np.cumsum(seg)])
    assert f.configuration.length == pytest.approx(cum[-1], rel=1e-9)
    for frac in (0.25, 0.5, 0.9):
        u = f.configuration.parameter_at_length(frac)
        i = np.searchsorted(cum, frac * cum[-1])
        assert u == pytest.approx(i / 200000, abs=2e-5)
        np.testing.assert_allclose(f.curve_at_length(frac), f.curve(u), atol=1e-15)


def test_fit_batch_equals_one_fit_per_sample_and_reports_a_bad_sample():
    sims = [softkin.simulate(None, [p, 0.3 * p, 0]) for p in (5e3, 12e3, 20e3)]
    batch = np.stack([s.paths for s in sims] * 2)
    batch[4, 1, 7, 2] = np.inf  # one bad sample
    for model in ("pcc", "epcc", "hermite"):
        r = softkin.fit_batch(batch, model)
        assert len(r) == 6 and r.model == model
        assert r.errors[4] is not None and "sample 4" in r.errors[4] and "paths[1, 7][2]" in r.errors[4]
        assert not r.converged[4] and not r.ok[4] and np.isnan(r.mean_deviation[4])
        for i in (0, 1, 2, 3, 5):
            one = softkin.fit(batch[i], model)
            assert r.errors[i] is None and r.ok[i]
            assert r.mean_deviation[i] == one.mean_deviation
            assert r.max_deviation[i] == one.max_deviation
            assert r.converged[i] == one.converged
            np.testing.assert_array_equal(r.tip_frame[i], one.tip_frame)
            for name, value in one.params.items():
                np.testing.assert_array_equal(r.params[name][i], value)
    # One thread gives the same numbers.
    r1 = softkin.fit_batch(batch, "hermite", threads=1)
    np.testing.assert_array_equal(r1.mean_deviation, softkin.fit_batch(batch, "hermite").mean_deviation)


def test_a_configuration_from_parameters_is_the_fitted_one():
    sim = softkin.simulate(None, [20e3, 0, 5e3])
    for model in ("pcc", "epcc", "hermite"):
        f = softkin.fit(sim.paths, model)
        c = softkin.Configuration(model, f.params)
        u = np.linspace(0, 1, 11)
        np.testing.assert_array_equal(c.curve(u), f.curve(u))
        np.testing.assert_array_equal(c.frames(u), f.frames(u))
        assert c.model == model and c.params.keys() == f.params.keys()
        # The configuration holds its tip tangent normalised: the same curve to the last digit
        # (above), the parameters to the last ulp or so.
        for k, v in f.params.items():
            np.testing.assert_allclose(c.params[k], v, rtol=1e-15, atol=0, err_msg=k)


def test_a_chain_of_two_quarter_arcs_ends_where_geometry_says():
    quarter = softkin.Configuration("pcc", {"kappa": 10.0, "phi": 0.0, "length": 0.1 * np.pi / 2})
    chain = softkin.Chain([quarter, quarter])
    end = chain.end_pose
    np.testing.assert_allclose(end[:3, 3], [0.2, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(end[:3, 2], [0.0, 0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(chain.pose(1, u=0.0)[:3, 3], [0.1, 0.0, 0.1], atol=1e-15)
    np.testing.assert_allclose(chain.pose(0, f=0.5)[:3, 3], quarter.curve_at_length(0.5), atol=1e-15)
    # A connector 10 mm long turned by 90°: the second arc bends toward +y instead.
    m = softkin.mounting(np.pi / 2, 0.01)
    np.testing.assert_allclose(m[:3, 3], [0, 0, 0.01])
    np.testing.assert_allclose(m[:3, 0], [0, 1, 0], atol=1e-15)
    bent = softkin.Chain([quarter, quarter], [m])
    np.testing.assert_allclose(bent.end_pose[:3, 3], [0.21, 0.1, 0.1], atol=1e-15)
    seg, f, frames = bent.frames_along(5)
    assert seg == [0] * 5 + [1] * 5 and frames.shape == (10, 4, 4)
    np.testing.assert_allclose(frames[-1], bent.end_pose, atol=1e-15)
    with pytest.raises(softkin.SoftkinError, match="mountings"):
        softkin.Chain([quarter, quarter], [m, m])
    with pytest.raises(softkin.SoftkinError, match="segments\\[1\\]"):
        softkin.Chain([quarter, "arc"])
