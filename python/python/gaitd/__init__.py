"""gaitd: natural gaits of a spring-mass quadruped, from Python.

The numbers come from the Rust core (gaitd-core) through the native module
``gaitd._gaitd``; the answers are those of the ``gaitd`` command line:

>>> import gaitd
>>> orbits = gaitd.solve(gaitd.Model(), "BG", 5.0)   # most stable first
>>> orbit = orbits[0]
>>> orbit.vector.shape, orbit.gait
((22,), 'BG')
>>> t = orbit.trajectory(rate_hz=200, strides=2)     # dict: column -> numpy array
>>> bool(t["x"][-1] > 0), t.units["t"]
(True, 'sqrt(l0/g)')

``Model`` (dimensionless parameters, the paper's symbols as aliases) and
``Robot`` (SI units; ``solve`` then takes m/s and trajectories are in SI)
name the model. ``atlas`` computes every branch and bifurcation point,
``residual`` and ``correct`` work on any 22 numbers, and ``Client`` asks a
running ``gaitd serve`` the same questions over HTTP.

Long calls (``solve``, ``atlas``) release the GIL, report to an optional
``progress(fraction, message)`` callable, and stop on Ctrl-C with
KeyboardInterrupt.
"""

from ._gaitd import (
    DEFAULT_MAX_SPEED,
    ORBIT_DIM,
    Atlas,
    Bifurcation,
    Branch,
    GaitAbsent,
    Model,
    Orbit,
    Robot,
    atlas,
    check,
    correct,
    gaits,
    layout,
    residual,
    solve,
)
from ._trajectory import Trajectory
from ._client import Client, ClientError, RemoteOrbit

__all__ = [
    "Atlas",
    "Bifurcation",
    "Branch",
    "Client",
    "ClientError",
    "DEFAULT_MAX_SPEED",
    "GaitAbsent",
    "Model",
    "ORBIT_DIM",
    "Orbit",
    "RemoteOrbit",
    "Robot",
    "Trajectory",
    "atlas",
    "check",
    "correct",
    "gaits",
    "layout",
    "residual",
    "solve",
]

__version__ = "0.1.0"
