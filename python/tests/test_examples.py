"""The examples under python/examples run and give what they say."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(script, *args):
    done = subprocess.run([sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    return done


def test_the_bounding_reference_is_a_500_hz_csv_in_si_units(tmp_path):
    out = tmp_path / "bg.csv"
    done = run("bounding_reference_csv.py", "--speed", "2.0", "-o", str(out))
    # BG does not exist at 2 m/s for this robot: the script says where it
    # does and takes the nearest speed there.
    assert "does not exist at 2.0 m/s" in done.stderr, done.stderr
    with open(out) as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    assert header[0] == "t [s]" and header[1] == "x [m]", header[:3]
    t = data[:, 0]
    np.testing.assert_allclose(np.diff(t), 0.002, rtol=0, atol=1e-12)
    assert t[0] == 0.0 and len(t) > 100
    # Every column is finite, and the stride moves forward.
    assert np.isfinite(data).all()
    assert data[-1, 1] > data[0, 1]


def test_the_plot_example_draws_the_atlas_and_a_footfall_diagram(tmp_path):
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        if os.environ.get("CI") == "true":
            pytest.fail("matplotlib is needed for the plot example (.ci/run installs it)")
        pytest.skip("matplotlib is not installed")
    out = tmp_path / "atlas.png"
    run("plot_atlas.py", "--gait", "BG", "--speed", "5", "-o", str(out))
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
