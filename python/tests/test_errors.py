"""Structured errors: ValueError naming the field, GaitAbsent with intervals."""

import pytest

import gaitd
from conftest import ROBOT


def test_model_defaults_are_the_reference_model():
    m = gaitd.Model()
    assert (m.leg_stiffness, m.swing_stiffness, m.pitch_inertia, m.leg_length,
            m.com_from_hind_hip, m.stiffness_ratio) == (10.0, 20.0, 2.0, 1.0, 0.5, 1.0)
    assert m.is_fore_aft_symmetric
    assert gaitd.Model(k=12, ks=18, J=1.5, l=0.9, lb=0.45, kr=1.2) == gaitd.Model(
        leg_stiffness=12, swing_stiffness=18, pitch_inertia=1.5, leg_length=0.9,
        com_from_hind_hip=0.45, stiffness_ratio=1.2)


@pytest.mark.parametrize("kwargs, field", [
    ({"k": -1}, "leg_stiffness"),
    ({"leg_stiffness": float("nan")}, "leg_stiffness"),
    ({"lb": 1.0}, "com_from_hind_hip"),
    ({"J": 0}, "pitch_inertia"),
    ({"ks": -0.5}, "swing_stiffness"),
])
def test_model_value_errors_name_the_field_and_range(kwargs, field):
    with pytest.raises(ValueError) as e:
        gaitd.Model(**kwargs)
    assert f"`{field}`" in str(e.value)
    assert "must be" in str(e.value)


def test_model_unknown_or_duplicate_keyword():
    with pytest.raises(TypeError, match="not a model parameter"):
        gaitd.Model(K=3)
    with pytest.raises(TypeError, match="again"):
        gaitd.Model(k=3, leg_stiffness=4)
    with pytest.raises(TypeError, match="not a number"):
        gaitd.Model(k="ten")


def test_robot_errors_name_the_field():
    r = gaitd.Robot(**ROBOT)
    assert r.mass_kg == 12 and r.gravity == 9.81 and r.torso_length_m is None
    assert r.model().leg_length == 1.0
    with pytest.raises(ValueError, match="`mass_kg`.*must be"):
        gaitd.Robot(**{**ROBOT, "mass_kg": -1})
    with pytest.raises(ValueError, match="`leg_length_m` is missing"):
        gaitd.Robot(**{k: v for k, v in ROBOT.items() if k != "leg_length_m"})
    with pytest.raises(ValueError, match="`gravity`"):
        gaitd.Robot(**ROBOT, gravity=float("inf"))
    with pytest.raises(ValueError, match="`wheels`"):
        gaitd.Robot(**ROBOT, wheels=4)


def test_gait_absent_has_intervals():
    with pytest.raises(gaitd.GaitAbsent) as e:
        gaitd.solve(gaitd.Model(), "HG", 8.0)
    err = e.value
    assert isinstance(err, Exception)
    assert "HG" in str(err) and "does not exist" in str(err)
    assert err.gait == "HG" and err.speed == 8.0
    assert err.intervals and all(isinstance(i, tuple) and i[0] < i[1] for i in err.intervals)
    assert not any(lo <= 8.0 <= hi for lo, hi in err.intervals)
    assert err.intervals == err.apex_intervals


def test_gait_absent_for_a_robot_is_in_m_per_s():
    robot = gaitd.Robot(**ROBOT)
    speed = robot.units["speed"]
    with pytest.raises(gaitd.GaitAbsent) as e:
        gaitd.solve(robot, "HG", 8.0 * speed)
    err = e.value
    assert "m/s" in str(err)
    for (lo, hi), (alo, ahi) in zip(err.intervals, err.apex_intervals):
        assert lo == pytest.approx(alo * speed) and hi == pytest.approx(ahi * speed)


def test_bad_gait_and_speed():
    with pytest.raises(ValueError, match="gait"):
        gaitd.solve(None, "XX", 5.0)
    with pytest.raises(ValueError, match="`speed`"):
        gaitd.solve(None, "BG", 25.0)
    with pytest.raises(ValueError, match="m/s"):
        gaitd.solve(gaitd.Robot(**ROBOT), "BG", 1e4)
    with pytest.raises(TypeError):
        gaitd.solve("not a model", "BG", 5.0)


def test_trajectory_errors():
    orbit = gaitd.solve(None, "BG", 5.0)[0]
    with pytest.raises(ValueError, match="rate_hz"):
        orbit.trajectory(rate_hz=-1)
    with pytest.raises(ValueError, match="grid"):
        orbit.trajectory(grid="random")
    with pytest.raises(ValueError, match="loop"):
        orbit.trajectory(loop=True, strides=2)
