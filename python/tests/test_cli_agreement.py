"""The Python answers equal the command line's, number for number."""

import json

import numpy as np
import pytest

import gaitd
from conftest import ROBOT

TOL = 1e-12


def assert_orbits_equal(py_orbits, cli_orbits):
    assert len(py_orbits) == len(cli_orbits)
    for o, c in zip(py_orbits, cli_orbits):
        assert o.gait == c["gait"]
        np.testing.assert_allclose(o.vector, np.asarray(c["orbit"]), rtol=0, atol=TOL)
        for name in ("speed", "mean_speed", "period", "dphi"):
            assert getattr(o, name) == pytest.approx(c[name], abs=TOL), name
        assert o.stable == c["stable"]
        if c["spectral_radius"] is None:
            assert o.spectral_radius is None
        else:
            assert o.spectral_radius == pytest.approx(c["spectral_radius"], abs=1e-9)
        assert o.footfalls == c["footfalls"]
        assert o.suspension == c["suspension"]
        assert o.branch == c["branch"]
        assert o.max_abs_residual == pytest.approx(c["max_abs_residual"], abs=1e-12)
        assert o.symmetries == c["symmetries"]


@pytest.fixture(scope="module")
def bg5(cli):
    return cli("solve", "--gait", "BG", "--speed", "5", "--no-cache")


def test_solve_reference_model_bg(cli, bg5):
    orbits = gaitd.solve(gaitd.Model(), "BG", 5.0)
    assert_orbits_equal(orbits, bg5["orbits"])
    o = orbits[0]
    assert o.vector.dtype == np.float64 and o.vector.shape == (22,)
    assert o.layout == list(gaitd.layout()) and len(o.layout) == 22
    assert o.layout[0] == "dx" and o.layout[-1] == "T"
    assert o.si is None
    assert gaitd.Model().to_dict() == bg5["parameters_used"]
    # Read-only numbers.
    with pytest.raises(ValueError):
        o.vector[0] = 1.0
    with pytest.raises(AttributeError):
        o.speed = 1.0


def test_solve_off_centre_model_be(cli):
    model = gaitd.Model(lb=0.45)
    assert model.com_from_hind_hip == 0.45
    c = cli("solve", "--gait", "BE", "--speed", "2.5", "--model", json.dumps({"lb": 0.45}), "--no-cache")
    orbits = gaitd.solve(model, "BE", 2.5)
    assert_orbits_equal(orbits, c["orbits"])
    assert model.to_dict() == c["parameters_used"]
    # A dict of parameters is a model too.
    assert_orbits_equal(gaitd.solve({"lb": 0.45}, "BE", 2.5), c["orbits"])


def test_solve_robot_in_m_per_s(cli):
    robot = gaitd.Robot(**ROBOT)
    c = cli("solve", "--gait", "BG", "--speed", "8", "--robot", json.dumps(ROBOT), "--no-cache")
    orbits = gaitd.solve(robot, "BG", 8.0)
    assert_orbits_equal(orbits, c["orbits"])
    assert robot.model().to_dict() == c["parameters_used"]
    assert robot.to_dict() == c["robot"]
    si = orbits[0].si
    for name in ("period_s", "speed_m_per_s", "mean_speed_m_per_s"):
        assert si[name] == pytest.approx(c["si"][name], abs=TOL)
    assert si["units"] == pytest.approx(c["si"]["units"], abs=TOL)
    assert orbits[0].robot == robot


def assert_trajectory_equal(t, body):
    names = [col["name"] for col in body["columns"]]
    assert t.columns == names
    assert t.units == {col["name"]: col["unit"] for col in body["columns"]}
    rows = np.asarray(body["rows"], dtype=np.float64)
    assert rows.shape == (t.samples, len(names))
    for i, name in enumerate(names):
        assert t[name].dtype == np.float64
        np.testing.assert_allclose(t[name], rows[:, i], rtol=0, atol=TOL, err_msg=name)
    assert t.events == body["events"]
    for key in ("rate_hz", "strides", "grid", "loop", "scaled", "time_unit"):
        assert getattr(t, key) == body[key], key
    for key in ("sample_interval", "period", "stride_displacement"):
        assert getattr(t, key) == pytest.approx(body[key], abs=TOL), key
    if body["wrap_interval"] is None:
        assert t.wrap_interval is None
    else:
        assert t.wrap_interval == pytest.approx(body["wrap_interval"], abs=TOL)


def test_trajectory_model_units(cli, bg5):
    orbit = gaitd.solve(None, "BG", 5.0)[0]
    body = cli("trajectory", "--gait", "BG", "--speed", "5", "--rate-hz", "200", "--strides", "2",
               "--format", "json", "--no-cache")
    t = orbit.trajectory(rate_hz=200, strides=2)
    assert isinstance(t, dict) and isinstance(t, gaitd.Trajectory)
    assert_trajectory_equal(t, body)
    assert t.units["t"] == "sqrt(l0/g)" and not t.scaled


def test_trajectory_robot_si_exact_loop_joints(cli):
    robot = gaitd.Robot(**ROBOT)
    orbit = gaitd.solve(robot, "BG", 8.0)[0]
    body = cli("trajectory", "--gait", "BG", "--speed", "8", "--robot", json.dumps(ROBOT),
               "--rate-hz", "500", "--grid", "exact", "--loop", "--thigh", "0.16", "--shank", "0.16",
               "--format", "json", "--no-cache")
    t = orbit.trajectory(rate_hz=500, strides=1, grid="exact", loop=True, thigh=0.16, shank=0.16)
    assert_trajectory_equal(t, body)
    assert t.units["t"] == "s" and t.units["grf_y_BL"] == "N" and t.scaled
    assert "hip_angle_BL" in t
    # The model's units on request.
    assert orbit.trajectory(rate_hz=100, robot=False).units["t"] == "sqrt(l0/g)"


def test_trajectory_to_pandas_and_numpy():
    orbit = gaitd.solve(None, "BG", 5.0)[0]
    t = orbit.trajectory(rate_hz=50)
    table = t.to_numpy()
    assert table.shape == (t.samples, len(t.columns))
    pd = pytest.importorskip("pandas")
    frame = t.to_pandas()
    assert list(frame.columns) == t.columns and len(frame) == t.samples
    assert frame.attrs["units"]["x"] == "l0"
    assert isinstance(frame, pd.DataFrame)


def test_residual_and_correct_match_the_cli(cli, bg5):
    vector = bg5["orbit"]
    request = json.dumps({"model": {}, "orbit": vector})
    r = cli("residual", stdin=request)
    res = gaitd.residual(gaitd.Model(), vector)
    assert res.shape == (22,) and res.dtype == np.float64
    np.testing.assert_allclose(res, np.asarray(r["residual"]), rtol=0, atol=TOL)
    assert gaitd.check(gaitd.Model(), vector) == r
    guess = list(np.asarray(vector) * (1 + 1e-5))
    c = cli("correct", "--speed", "5.2", stdin=json.dumps({"model": {}, "orbit": guess}))
    o = gaitd.correct(gaitd.Model(), guess, speed=5.2)
    np.testing.assert_allclose(o.vector, np.asarray(c["orbit"]), rtol=0, atol=TOL)
    assert o.iterations == c["iterations"]
    for name in ("speed", "mean_speed", "period", "max_abs_residual"):
        assert getattr(o, name) == pytest.approx(c[name], abs=TOL), name


def test_atlas_matches_the_cli(cli):
    body = cli("atlas", "--max-speed", "6", "--no-cache")
    a = gaitd.atlas(gaitd.Model(), max_speed=6.0)
    intervals = a.gait_intervals()
    assert set(intervals) == set(body["gaits"])
    for gait, spans in body["gaits"].items():
        np.testing.assert_allclose(np.asarray(intervals[gait]), np.asarray(spans), rtol=0, atol=TOL)
    assert len(a.branches) == len(body["branches"])
    for b, c in zip(a.branches, body["branches"]):
        assert (b.index, b.gait, b.gaits, b.subspace, b.parent) == (c["id"], c["gait"], c["gaits"], c["subspace"], c["parent"])
        assert b.speed_folds == c["speed_folds"]
        assert b.stop_reason == c["stop_reason"]
        np.testing.assert_allclose(b.speeds, [o["speed"] for o in c["orbits"]], rtol=0, atol=TOL)
        np.testing.assert_allclose(np.asarray([o.vector for o in b.orbits]).reshape(-1, 22),
                                   np.asarray([o["orbit"] for o in c["orbits"]]).reshape(-1, 22), rtol=0, atol=TOL)
    assert [(p.label, p.on_branch, p.into) for p in a.bifurcations] == [
        (p["label"], p["on_branch"], p["into"]) for p in body["bifurcations"]]
