"""The Python API against the CLI on the same design and data: the same numbers."""

import json
import subprocess
import warnings

import numpy as np
import pytest

import softkin
from conftest import REPO


def run(cli, *args, cwd):
    r = subprocess.run([cli, *args], cwd=cwd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r


def test_a_simulator_case_is_the_clis(cli, tmp_path):
    design = REPO / "designs" / "bending-actuator.toml"
    run(cli, "simulate", "--design", str(design), "--pressure", "230mbar,0,0",
        "--gravity", "0,-9.81,0", "--output", "one.json", cwd=tmp_path)
    data = softkin.Dataset.load(tmp_path / "one.json")
    assert len(data) == 1
    sim = softkin.simulate(softkin.Design.from_toml(design), [23000.0, 0, 0], gravity=[0, -9.81, 0])
    s = data[0]
    np.testing.assert_array_equal(s.paths, sim.paths)
    np.testing.assert_array_equal(s.backbone, sim.backbone)
    np.testing.assert_array_equal(s.pressure, [23000.0, 0, 0])
    np.testing.assert_array_equal(s.gravity, [0, -9.81, 0])
    # The design from TOML text is the same design.
    text = design.read_text()
    assert softkin.Design.from_toml(text).physics_hash == softkin.Design.default().physics_hash


def test_fits_are_the_clis(cli, tmp_path):
    run(cli, "simulate", "--cases", "12", "--seed", "3", "--gravity", "0,-9.81,0",
        "--output", "sweep.json", cwd=tmp_path)
    data = softkin.Dataset.load(tmp_path / "sweep.json")
    for model in ("pcc", "epcc", "hermite"):
        run(cli, "fit", "--representation", model, "--dataset", "sweep.json", "--output", f"{model}.json",
            cwd=tmp_path)
        fits = json.loads((tmp_path / f"{model}.json").read_text())["samples"]
        batch = softkin.fit_batch(data, model)
        for i, (sample, record) in enumerate(zip(data, fits)):
            assert record["id"] == sample.id
            f = softkin.fit(sample, model)
            assert f.mean_deviation == record["mean_deviation"]
            assert f.max_deviation == record["max_deviation"]
            assert f.converged == record["converged"]
            assert f.params == record["params"]
            # The spline's tip frame agrees to a few ulp: the CLI binary and the extension
            # module are compiled apart, and the double-reflection steps come out of the two
            # builds a rounding apart (parameters and deviations are bit-identical).
            np.testing.assert_allclose(f.tip_frame.T.ravel(), record["tip_frame"], rtol=0, atol=1e-15)
            assert batch.mean_deviation[i] == record["mean_deviation"]
            np.testing.assert_array_equal(batch.tip_frame[i], f.tip_frame)
            d = f.to_dict()
            d.pop("tip_frame")
            record.pop("tip_frame")
            assert d == record


@pytest.mark.parametrize("name", ["d.json", "d.npz", "csv"])
def test_datasets_round_trip_in_every_form(tmp_path, name):
    sims = [softkin.simulate(None, [p, 0, 0]) for p in (0.0, 1e4, 2e4)]
    samples = []
    for i, s in enumerate(sims):
        paths = s.paths.copy()
        if i == 1:
            paths[0, 7] = np.nan  # a missing marker survives the round trip
        samples.append(softkin.Sample(f"s{i}", paths=paths, pressure=[1e4 * i, 0, 0]))
    d = softkin.Dataset(samples, source={"kind": "test"})
    target = tmp_path / name
    if name == "csv":
        target.mkdir()
    d.save(target)
    back = softkin.Dataset.load(target)
    assert back.ids == ["s0", "s1", "s2"] and back.rejected == []
    np.testing.assert_array_equal(back.paths, d.paths)
    np.testing.assert_array_equal(back.pressure, d.pressure)
    assert np.isnan(back[1].paths[0, 7]).all()
    assert [s.id for s in back] == back.ids


def test_a_dataset_with_a_bad_sample_lists_it_as_rejected(tmp_path):
    sim = softkin.simulate(None, [1e4, 0, 0])
    good = {"id": "good", "pressure": [1e4, 0, 0], "paths": sim.paths.tolist()}
    bad = {"id": "bad", "pressure": [1e4, 0, 0], "paths": sim.paths[:2].tolist()}
    text = json.dumps({"format": "softkin-dataset", "version": 1, "samples": [good, bad]})
    (tmp_path / "d.json").write_text(text)
    d = softkin.Dataset.load(tmp_path / "d.json")
    assert d.ids == ["good"]
    assert d.rejected[0]["id"] == "bad" and d.rejected[0]["index"] == 1
    with pytest.raises(softkin.SoftkinError, match="no such file"):
        softkin.Dataset.load(tmp_path / "missing.json")
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(softkin.SoftkinError, match="broken.json"):
        softkin.Dataset.load(tmp_path / "broken.json")


def test_a_learned_model_predicts_as_the_cli_and_warns_out_of_range(cli, tmp_path):
    run(cli, "simulate", "--cases", "60", "--seed", "5", "--pressure", "250mbar,250mbar,250mbar",
        "--output", "train.json", cwd=tmp_path)
    run(cli, "train", "--representation", "hermite", "--dataset", "train.json", "--output", "model",
        "--epochs", "40", "--seed", "1", cwd=tmp_path)
    run(cli, "predict", "--model", "model", "--pressure", "150mbar,50mbar,50mbar",
        "--output", "p.json", cwd=tmp_path)
    cli_prediction = json.loads((tmp_path / "p.json").read_text())
    m = softkin.Model.load(tmp_path / "model")
    # Model is the older name of TrainedModel.
    assert softkin.Model is softkin.TrainedModel
    assert isinstance(softkin.TrainedModel.load(tmp_path / "model"), softkin.Model)
    assert m.representation == "hermite" and m.takes_pressure
    assert m.input_names == ["p0", "p1", "p2"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = m.predict([15000.0, 5000.0, 5000.0])
    assert p.params == cli_prediction["params"]
    np.testing.assert_allclose(p.tip_frame.T.ravel(), cli_prediction["tip_frame"], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(p.backbone, cli_prediction["backbone"])
    many = m.predict(np.array([[15000.0, 5000.0, 5000.0], [0.0, 1e4, 2e4]]))
    assert many.tip_frame.shape == (2, 4, 4) and many.backbone.shape == (2, 50, 3)
    np.testing.assert_array_equal(many.tip_frame[0], p.tip_frame)
    with pytest.warns(UserWarning, match="outside the training range"):
        m.predict([2e5, 0.0, 0.0])
    with pytest.raises(softkin.SoftkinError, match="give pressure, not inputs"):
        m.predict(inputs=[1.0, 2.0, 3.0])
    with pytest.raises(softkin.SoftkinError, match="the model takes 3"):
        m.predict([1.0, 2.0])
    with pytest.raises(softkin.SoftkinError, match="cannot load the model"):
        softkin.Model.load(tmp_path / "nothing")
    # Inverse kinematics: back to the pressures of a predicted tip, one target and a path.
    target = m.predict([12000.0, 3000.0, 1000.0]).tip_position
    found = m.inverse(target)
    assert found["reached"] and found["position_error"] <= 1e-6
    np.testing.assert_allclose(m.predict(found["actuation"]).tip_position, target, atol=1e-6)
    path = m.predict(np.array([[8000.0, 2000.0, 1500.0], [9000.0, 2500.0, 1500.0], [10000.0, 3000.0, 1500.0]])).tip_position
    steps = m.inverse(path)
    assert len(steps) == 3 and all(s["reached"] for s in steps)
    with pytest.raises(softkin.SoftkinError, match=r"position\[0\] must be a finite number"):
        m.inverse([np.nan, 0.0, 0.1])


def test_a_robot_sample_is_fitted_as_the_cli_fits_it(cli, tmp_path):
    run(cli, "simulate", "--robot", "--pressure", "150mbar,0,0,0,120mbar,0,0,0,90mbar",
        "--output", "robot.json", cwd=tmp_path)
    run(cli, "fit", "--representation", "hermite", "--dataset", "robot.json",
        "--output", "fits.json", cwd=tmp_path)
    record = json.loads((tmp_path / "fits.json").read_text())["samples"][0]
    s = softkin.Dataset.load(tmp_path / "robot.json")[0]
    assert s.is_robot and len(s.segments) == 3 and s.segments[0]["paths"].shape == (3, 50, 3)
    with pytest.raises(softkin.SoftkinError, match="fit_robot"):
        softkin.fit(s, "hermite")
    r = softkin.fit_robot(s, "hermite")
    d = r.to_dict()
    assert d["chain"]["mean_deviation"] == record["chain"]["mean_deviation"]
    assert d["chain"]["tip_position_error"] == pytest.approx(record["chain"]["tip_position_error"], rel=1e-12)
    for got, want in zip(d["segments"], record["segments"]):
        assert got["params"] == want["params"] and got["mean_deviation"] == want["mean_deviation"]
    assert r.chained_frames.shape == (4, 4, 4) and len(r.segments) == 3
    # The chain: segment 0 on its measured base, then chained base · fitted tip · mounting.
    c, m = r.chained_frames, r.mountings
    assert m[0] is None
    np.testing.assert_allclose(c[0], r.base_frames[0], atol=1e-12)
    for k in (1, 2):
        np.testing.assert_allclose(c[k], c[k - 1] @ r.segments[k - 1].tip_frame @ m[k], atol=1e-12)
    np.testing.assert_allclose(c[3], c[2] @ r.segments[2].tip_frame, atol=1e-12)
    assert r.chain["tip_position_error"] < 2e-3
    # Forward kinematics of the fitted segments and measured mountings is the chained end.
    chain = softkin.Chain(r.segments, m[1:], base=r.base_frames[0])
    np.testing.assert_allclose(chain.end_pose, c[3], atol=1e-9)
    batch = softkin.fit_batch(softkin.Dataset.load(tmp_path / "robot.json"), "pcc")
    assert not batch.ok[0] and "is a robot of 3 segment(s)" in batch.errors[0]


def test_a_robot_model_predicts_the_robot_the_cli_predicts(cli, tmp_path):
    run(cli, "simulate", "--robot", "--cases", "40", "--seed", "1", "--gravity", "0,0,9.81",
        "--points", "12", "--output", "arm.json", cwd=tmp_path)
    run(cli, "train", "--dataset", "arm.json", "--representation", "hermite", "--epochs", "30",
        "--output", "arm-model", cwd=tmp_path)
    p = "100mbar,20mbar,50mbar,20mbar,120mbar,20mbar,80mbar,20mbar,20mbar"
    run(cli, "predict", "--model", "arm-model", "--pressure", p, "--output", "pred.json",
        cwd=tmp_path)
    pred = json.loads((tmp_path / "pred.json").read_text())
    m = softkin.RobotModel.load(tmp_path / "arm-model")
    assert (m.representation, m.segments, m.networks) == ("hermite", 3, "one")
    assert m.input_names == [f"p{i}" for i in range(9)]
    assert m.mountings.shape == (2, 4, 4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        chain = m.predict([10000.0, 2000.0, 5000.0, 2000.0, 12000.0, 2000.0, 8000.0, 2000.0, 2000.0])
    assert len(chain) == 3
    for k, (config, seg) in enumerate(zip(chain.segments, pred["segments"])):
        # The same numbers but for a rounding in places (the CLI binary and the extension module
        # are compiled apart; the tip tangent's normalisation came out 1 ulp apart here).
        assert set(config.params) == set(seg["params"]), k
        for key, value in seg["params"].items():
            np.testing.assert_allclose(config.params[key], value, rtol=0, atol=1e-15)
        np.testing.assert_allclose(chain.base_frames[k].T.ravel(), seg["base_frame"], rtol=0,
                                   atol=1e-12)
    np.testing.assert_allclose(chain.end_pose.T.ravel(), pred["tip_frame"], rtol=0, atol=1e-12)
    with pytest.warns(UserWarning, match="outside the training range"):
        m.predict([1e6] + [0.0] * 8)
    with pytest.raises(softkin.SoftkinError, match="9"):
        m.predict([0.0, 0.0, 0.0])
    with pytest.raises(softkin.SoftkinError, match="no robot.json"):
        softkin.RobotModel.load(tmp_path)
    # Inverse kinematics of the robot, as `softkin ik` solves it: the model's own end at the
    # pressures above is reached, its frame too; each segment's pressures are listed.
    end = chain.end_pose
    found = m.inverse(end[:3, 3], end[:3, 2], normal=end[:3, 0])
    assert found["reached"] and found["normal_error"] < 1e-4, found
    assert [len(s) for s in found["segments"]] == [3, 3, 3]
    np.testing.assert_allclose(m.predict(found["actuation"]).end_pose[:3, 3], end[:3, 3],
                               atol=2e-6)
    run(cli, "ik", "--model", "arm-model", "--target", ",".join(repr(float(v)) for v in end[:3, 3]),
        "--output", "ik.json", cwd=tmp_path)
    cli_found = json.loads((tmp_path / "ik.json").read_text())["results"][0]
    np.testing.assert_allclose(found["position"], cli_found["position"], atol=2e-6)
    # A trajectory, warm-started, nearest to a given rest.
    path = np.array([end[:3, 3] + [1e-4 * i, 0.0, 0.0] for i in range(4)])
    steps = m.inverse(path, rest=[5000.0] * 9)
    assert len(steps) == 4 and all(s["reached"] for s in steps)
    with pytest.raises(softkin.SoftkinError, match="needs a tangent"):
        m.inverse(end[:3, 3], normal=[1.0, 0.0, 0.0])
    with pytest.raises(softkin.SoftkinError, match=r"position\[0\] must be a finite number"):
        m.inverse([np.nan, 0.0, 0.3])
