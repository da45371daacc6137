"""gaitd.Client against a live `gaitd serve` (free port, temporary database)."""

import socket
import subprocess
import time
import urllib.request

import numpy as np
import pytest

import gaitd
from conftest import ROBOT


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(cli, tmp_path_factory):
    port = free_port()
    db = tmp_path_factory.mktemp("serve") / "gaitd.db"
    proc = subprocess.Popen([str(cli.path), "serve", "--addr", f"127.0.0.1:{port}", "--db", str(db)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(200):
            try:
                with urllib.request.urlopen(url + "/healthz", timeout=1):
                    break
            except OSError:
                if proc.poll() is not None:
                    pytest.fail("gaitd serve exited")
                time.sleep(0.05)
        else:
            pytest.fail("gaitd serve did not become healthy")
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


def test_client_solve_and_trajectory_equal_the_binding(server):
    client = gaitd.Client(server, poll_interval=0.05)
    seen = []
    remote = client.solve({}, "BG", 5.0, progress=lambda f, m: seen.append((f, m)), timeout=300)
    local = gaitd.solve(gaitd.Model(), "BG", 5.0)
    assert remote.gait == "BG" and isinstance(remote.id, int)
    np.testing.assert_allclose(remote.vector, local[0].vector, rtol=0, atol=1e-12)
    assert len(remote.orbits) == len(local)
    assert all(0.0 <= f <= 1.0 for f, _ in seen)
    t = client.trajectory(remote, rate_hz=200, strides=2)
    mine = local[0].trajectory(rate_hz=200, strides=2)
    assert t.columns == mine.columns and t.units == mine.units and t.events == mine.events
    for name in mine.columns:
        np.testing.assert_allclose(t[name], mine[name], rtol=0, atol=1e-12, err_msg=name)
    # A second ask is answered from the store.
    again = client.solve(gaitd.Model(), "BG", 5.0, timeout=60)
    assert again.id == remote.id


def test_client_robot_in_si(server):
    client = gaitd.Client(server, poll_interval=0.05)
    robot = gaitd.Robot(**ROBOT)
    remote = client.solve(robot, "BG", 8.0, timeout=300)
    local = gaitd.solve(robot, "BG", 8.0)[0]
    np.testing.assert_allclose(remote.vector, local.vector, rtol=0, atol=1e-12)
    assert remote.si["speed_m_per_s"] == pytest.approx(local.si["speed_m_per_s"], abs=1e-12)
    t = client.trajectory(remote.id, rate_hz=500, strides=1, robot=robot)
    mine = local.trajectory(rate_hz=500, strides=1)
    assert t.units["t"] == "s" and t.columns == mine.columns
    np.testing.assert_allclose(t["x"], mine["x"], rtol=0, atol=1e-12)


def test_client_gait_absent(server):
    client = gaitd.Client(server, poll_interval=0.05)
    with pytest.raises(gaitd.GaitAbsent) as e:
        client.solve({}, "HG", 8.0, timeout=300)
    assert e.value.intervals and all(lo < hi for lo, hi in e.value.intervals)


def test_client_bad_request(server):
    client = gaitd.Client(server)
    with pytest.raises(gaitd.ClientError) as e:
        client.solve({"k": -1}, "BG", 5.0)
    assert e.value.status in (400, 422) and "k" in str(e.value)
