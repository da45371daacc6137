"""Shared fixtures: the command line the answers are compared with."""

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def gaitd_bin() -> Path:
    path = Path(os.environ.get("GAITD_BIN", REPO / "target" / "release" / "gaitd"))
    if not path.is_absolute():
        path = (Path.cwd() / path).resolve()
    return path


@pytest.fixture(scope="session")
def cli():
    """Runs the gaitd command line (no cache) and parses its JSON output."""
    path = gaitd_bin()
    if not path.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"the gaitd binary {path} is missing (cargo build --release --bin gaitd)")
        pytest.skip(f"the gaitd binary {path} is missing (cargo build --release --bin gaitd)")

    def run(*args: str, stdin: str = None):
        done = subprocess.run(
            [str(path), *args], input=stdin, capture_output=True, text=True, timeout=600
        )
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout)

    run.path = path
    return run


ROBOT = {
    "mass_kg": 12,
    "leg_length_m": 0.3,
    "leg_stiffness_n_per_m": 3924,
    "pitch_inertia_kg_m2": 2.16,
    "com_from_hind_hip_m": 0.15,
    "swing_frequency_hz": 4.1,
}
