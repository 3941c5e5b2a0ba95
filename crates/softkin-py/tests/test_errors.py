"""Bad input raises SoftkinError (a ValueError) naming the axis, point or sample."""

import numpy as np
import pytest

import softkin


def paths():
    return softkin.simulate(None, [15e3, 0, 0]).paths


def test_softkin_error_is_a_value_error():
    assert issubclass(softkin.SoftkinError, ValueError)


@pytest.mark.parametrize(
    "shape, words",
    [
        ((2, 50, 3), "2 path(s) on axis 0"),
        ((3, 1, 3), "1 point(s) per path on axis 1"),
        ((3, 50, 2), "(3, 50, 2)"),
        ((50,), "(50,)"),
        ((1, 3), "1 point(s)"),
        ((2, 3, 50, 3), "(2, 3, 50, 3)"),
    ],
)
def test_wrong_shapes_are_refused_naming_them(shape, words):
    with pytest.raises(softkin.SoftkinError) as e:
        softkin.fit(np.zeros(shape))
    assert words in str(e.value)


def test_infinite_and_partly_nan_points_are_refused_by_name():
    p = paths()
    p[2, 10, 0] = -np.inf
    with pytest.raises(softkin.SoftkinError, match=r"paths\[2, 10\]\[0\] must be a finite number"):
        softkin.fit(p)
    p = paths()
    p[1, 5, 1] = np.nan
    with pytest.raises(softkin.SoftkinError, match=r"paths\[1, 5\]\[1\] is NaN while"):
        softkin.fit(p)
    b = softkin.backbone(paths())
    b[3, 2] = np.nan
    with pytest.raises(softkin.SoftkinError, match=r"backbone\[3\]\[2\]"):
        softkin.fit(b)


def test_nan_in_all_three_coordinates_is_a_missing_marker():
    p = paths()
    full = softkin.fit(p, "hermite")
    p[0, 20] = np.nan
    p[2, 33] = np.nan
    f = softkin.fit(p, "hermite")
    assert f.converged
    assert abs(f.mean_deviation - full.mean_deviation) < 1e-5


def test_other_dtypes_and_strided_arrays_are_copied_not_refused():
    p = paths()
    f = softkin.fit(p, "pcc")
    g = softkin.fit(p.astype(np.float32), "pcc")
    assert g.params["length"] == pytest.approx(f.params["length"], rel=1e-6)
    wide = np.zeros((3, 100, 3))
    wide[:, ::2] = p
    h = softkin.fit(wide[:, ::2], "pcc")
    assert h.params == f.params
    assert softkin.fit(p.tolist(), "pcc").params == f.params
    with pytest.raises(softkin.SoftkinError, match="array of numbers"):
        softkin.fit("not an array")


def test_bad_options_and_models_are_named():
    p = paths()
    with pytest.raises(softkin.SoftkinError, match="unknown model"):
        softkin.fit(p, "spline")
    with pytest.raises(softkin.SoftkinError, match="unknown fit option \"tolerance\""):
        softkin.fit(p, tolerance=1e-3)
    with pytest.raises(softkin.SoftkinError, match="relative_accuracy"):
        softkin.fit(p, relative_accuracy=0.5)
    with pytest.raises(softkin.SoftkinError, match="disagree"):
        softkin.fit(p, "pcc", representation="hermite")
    assert softkin.fit(p, representation="epcc").model == "epcc"
    with pytest.raises(softkin.SoftkinError, match="objective"):
        softkin.fit(p, objective="median")
    # The objective's name, and its older spellings.
    for name in ["least_squares", "least-squares"]:
        assert softkin.fit(p, objective=name).mean_deviation >= 0
    with pytest.raises(softkin.SoftkinError, match="relative_accuracy must be a number"):
        softkin.fit(p, relative_accuracy="fine")
    with pytest.raises(softkin.SoftkinError, match="frame_steps must be a positive integer"):
        softkin.fit(p, frame_steps=2.5)


def test_a_batch_of_the_wrong_shape_raises_and_bad_samples_do_not():
    with pytest.raises(softkin.SoftkinError, match=r"\(N, k, n, 3\)"):
        softkin.fit_batch(np.zeros((4, 3, 50)))
    b = np.stack([paths()] * 3)
    b[1] = np.nan  # every marker missing
    r = softkin.fit_batch(b, "pcc")
    assert r.ok.tolist() == [True, False, True]
    assert "sample 1" in r.errors[1]
    with pytest.raises(softkin.SoftkinError, match="threads is 0"):
        softkin.fit_batch(b, threads=0)
    with pytest.raises(softkin.SoftkinError, match="threads is 1000000"):
        softkin.fit_batch(b, threads=10**6)
    empty = softkin.fit_batch(np.zeros((0, 3, 50, 3)))
    assert len(empty) == 0 and empty.params.shape == (0,)


def test_curve_parameters_outside_0_1_are_refused():
    f = softkin.fit(paths(), "pcc")
    with pytest.raises(softkin.SoftkinError, match=r"u\[1\] is 1.5"):
        f.curve([0.5, 1.5])
    with pytest.raises(softkin.SoftkinError, match="u is NaN"):
        f.frames(np.nan)


def test_simulate_refuses_bad_loads_by_name():
    with pytest.raises(softkin.SoftkinError, match="3 chambers"):
        softkin.simulate(None, [1e3, 0])
    with pytest.raises(softkin.SoftkinError, match="below vacuum"):
        softkin.simulate(None, [-2e5, 0, 0])
    with pytest.raises(softkin.SoftkinError, match="beyond what the design"):
        softkin.simulate(None, [1e12, 0, 0])
    with pytest.raises(softkin.SoftkinError, match="100 g"):
        softkin.simulate(None, [0, 0, 0], gravity=[0, -1e4, 0])
    # A tip load in the wrong unit, as the CLI refuses it.
    with pytest.raises(softkin.SoftkinError, match=r"tip_force .* is 1\.000e6 N.*mN"):
        softkin.simulate(None, [0, 0, 0], tip_force=[1e6, 0, 0])
    with pytest.raises(softkin.SoftkinError, match=r"tip_moment .* beyond the 10 N·m"):
        softkin.simulate(None, [0, 0, 0], tip_moment=[0, 1e9, 0])
    # Sizes that could only exhaust the memory are refused, as the CLI's flags are.
    with pytest.raises(softkin.SoftkinError, match="points is at most 100000"):
        softkin.simulate(None, [0, 0, 0], points=10**9)
    with pytest.raises(softkin.SoftkinError, match="must be at least 2"):
        softkin.simulate(None, [0, 0, 0], points=1)
    with pytest.raises(softkin.SoftkinError, match=r"gravity\[1\]"):
        softkin.simulate(None, [0, 0, 0], gravity=[0, np.nan, 0])


def test_frames_must_be_rigid():
    with pytest.raises(softkin.SoftkinError, match="not a rigid frame"):
        softkin.fit(softkin.backbone(paths()), tip_frame=2 * np.eye(4))
    with pytest.raises(softkin.SoftkinError, match="4×4"):
        softkin.double_reflection(np.zeros((2, 3)), [[0, 0, 1]] * 2, np.eye(2))
