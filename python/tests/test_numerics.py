"""Residuals, corrections, the atlas, progress."""

import numpy as np
import pytest

import gaitd


@pytest.fixture(scope="module")
def bg():
    return gaitd.solve(gaitd.Model(), "BG", 5.0)[0]


def test_residual_of_a_solved_orbit_is_tiny(bg):
    assert np.max(np.abs(gaitd.residual(gaitd.Model(), bg.vector))) <= 1e-9
    assert bg.max_abs_residual <= 1e-9


def test_correct_returns_a_perturbed_orbit_to_it(bg):
    guess = bg.vector + 1e-6 * np.linspace(-1.0, 1.0, 22)
    guess[0] = bg.vector[0]
    o = gaitd.correct(gaitd.Model(), guess)
    assert o.max_abs_residual <= 1e-9
    assert o.gait == "BG" and o.iterations >= 1
    # Unconstrained, it lands on the branch next to the orbit (the branch is
    # a one-parameter family): the same orbit to the perturbation's size.
    np.testing.assert_allclose(o.vector, bg.vector, rtol=0, atol=1e-6)
    assert np.max(np.abs(gaitd.residual(None, o.vector))) <= 1e-9
    # Moved along the branch away and back to the speed: the orbit itself.
    away = gaitd.correct(gaitd.Model(), guess, speed=5.05)
    assert abs(away.speed - 5.05) < 1e-12
    back = gaitd.correct(gaitd.Model(), away.vector, speed=bg.speed)
    assert abs(back.speed - bg.speed) < 1e-12
    np.testing.assert_allclose(back.vector, bg.vector, rtol=0, atol=1e-8)


def test_correct_to_a_speed_next_to_the_guess(bg):
    guess = bg.vector + 1e-6 * np.linspace(-1.0, 1.0, 22)
    guess[0] = bg.vector[0]
    o = gaitd.correct(gaitd.Model(), guess, speed=bg.speed)
    np.testing.assert_allclose(o.vector, bg.vector, rtol=0, atol=1e-8)


def test_correct_refuses_bad_input():
    with pytest.raises(ValueError, match="22"):
        gaitd.correct(None, [1.0, 2.0])
    with pytest.raises(ValueError, match="speed"):
        gaitd.correct(None, [0.0] * 22, speed=30.0)


def test_atlas_branches_bifurcations_intervals():
    seen = []
    a = gaitd.atlas(gaitd.Model(), max_speed=6.0, progress=lambda f, m: seen.append((f, m)))
    assert a.window == (0.0, 6.0)
    branches = a.branches
    assert branches[0].index == 0 and branches[0].parent is None and branches[0].gait == "PF"
    for b in branches:
        assert isinstance(b.speeds, np.ndarray) and len(b.speeds) == len(b.orbits) == len(b)
        assert b.gait in b.gaits
        assert isinstance(b.subspace, str)
        if b.parent is not None:
            assert 0 <= b.parent < len(branches)
        np.testing.assert_array_equal(b.speeds, [o.speed for o in b.orbits])
    labels = {p.label: p for p in a.bifurcations}
    assert "A" in labels and abs(labels["A"].speed - 4.43) < 0.01
    assert isinstance(labels["A"].into, str) and 0 <= labels["A"].on_branch < len(branches)
    intervals = a.gait_intervals()
    assert "BG" in intervals and "PF" in intervals
    assert all(lo < hi for lo, hi in intervals["BG"])
    # The same answer as solve on its own atlas (the targeted atlas).
    on_atlas = a.solve("BG", 5.0)[0]
    assert on_atlas.gait == "BG" and abs(on_atlas.speed - 5.0) < 1e-12
    # Progress: called, fractions in [0, 1], messages strings.
    assert seen and all(0.0 <= f <= 1.0 and isinstance(m, str) for f, m in seen)


def test_atlas_refuses_a_bad_window():
    with pytest.raises(ValueError, match="max_speed"):
        gaitd.atlas(None, max_speed=-1.0)


def test_an_exception_in_progress_cancels_and_is_raised():
    class Stop(Exception):
        pass

    def progress(fraction, message):
        raise Stop(message)

    with pytest.raises(Stop):
        gaitd.atlas(gaitd.Model(), max_speed=10.0, progress=progress)


def test_solve_reports_progress():
    seen = []
    gaitd.solve(gaitd.Model(lb=0.45), "BE", 2.5, progress=lambda f, m: seen.append((f, m)))
    assert seen and all(0.0 <= f <= 1.0 and isinstance(m, str) for f, m in seen)
    with pytest.raises(TypeError, match="callable"):
        gaitd.solve(None, "BG", 5.0, progress=42)


def test_to_pandas_without_pandas_says_so(monkeypatch):
    import sys

    orbit = gaitd.solve(None, "BG", 5.0)[0]
    t = orbit.trajectory(rate_hz=20)
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="needs pandas"):
        t.to_pandas()
