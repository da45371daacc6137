"""Ctrl-C stops a long computation: KeyboardInterrupt, promptly."""

import os
import signal
import subprocess
import sys
import time

SCRIPT = r"""
import signal, sys, time
import gaitd
# Python turns SIGINT into KeyboardInterrupt only where it was not ignored
# at startup (a CI job in the background inherits SIG_IGN): ask for it.
signal.signal(signal.SIGINT, signal.default_int_handler)
print("started", flush=True)
t = time.monotonic()
try:
    gaitd.atlas(gaitd.Model(lb=0.4), max_speed=10.0)
except KeyboardInterrupt:
    print("interrupted after %.2f s" % (time.monotonic() - t), flush=True)
    raise
print("finished after %.2f s" % (time.monotonic() - t), flush=True)
"""


def test_sigint_cancels_an_atlas_with_keyboard_interrupt():
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "started"
        time.sleep(1.0)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
        elapsed = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "KeyboardInterrupt" in err, (out, err)
    assert "interrupted after" in out, (out, err)
    assert "finished" not in out
    assert proc.returncode != 0
    # The atlas takes several seconds; a cancelled one stops well before.
    assert elapsed < 2.0, elapsed
