"""A client of a running ``gaitd serve`` (the JSON API of openapi.yaml), in
pure Python (urllib): the same questions as the native calls, answered by
the service."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.parse
import urllib.request
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np

from ._gaitd import GaitAbsent
from ._trajectory import Trajectory

ProgressCallback = Callable[[float, str], Any]


class ClientError(RuntimeError):
    """The service answered with an error: ``status`` (HTTP), ``problem``
    (the RFC 9457 problem document, a dict, or None)."""

    def __init__(self, message: str, status: int = 0, problem: Optional[Dict[str, Any]] = None) -> None:
        super().__init__(message)
        self.status = status
        self.problem = problem


class RemoteOrbit:
    """An orbit as the service returns it (``POST /v1/gaits``): the JSON
    document in ``json``, and the attributes of ``gaitd.Orbit``
    (``gait``, ``speed``, ``mean_speed``, ``period``, ``dphi``, ``stable``,
    ``spectral_radius``, ``footfalls``, ``suspension``, ``vector``,
    ``layout``, ``max_abs_residual``), plus ``id``, the orbit's id in the
    service's store, and ``orbits``, every orbit of the answer."""

    def __init__(self, document: Dict[str, Any]) -> None:
        self.json: Dict[str, Any] = document

    def __getattr__(self, name: str) -> Any:
        document = self.__dict__.get("json", {})
        if name in document:
            return document[name]
        raise AttributeError(name)

    @property
    def id(self) -> int:
        """The orbit's id in the service's store."""
        return self.json["id"]

    @property
    def vector(self) -> np.ndarray:
        """The 22 numbers (numpy float64)."""
        return np.asarray(self.json["orbit"], dtype=np.float64)

    @property
    def orbits(self) -> List["RemoteOrbit"]:
        """Every orbit of the answer, most stable first."""
        return [RemoteOrbit(o) for o in self.json.get("orbits", [self.json])]

    def __repr__(self) -> str:
        return f"RemoteOrbit(id={self.json.get('id')}, gait={self.json.get('gait')}, speed={self.json.get('speed')!r})"


def _as_dict(value: Any) -> Dict[str, Any]:
    if value is None:
        return {}
    if isinstance(value, Mapping):
        return dict(value)
    to_dict = getattr(value, "to_dict", None)
    if to_dict is not None:
        return dict(to_dict())
    raise TypeError("expected a dict, a gaitd.Model or a gaitd.Robot")


class Client:
    """A client of ``gaitd serve`` at ``url`` (e.g. ``http://127.0.0.1:8080``).

    ``token``: a bearer token, if the service requires one. Every call
    takes a ``timeout`` in seconds (the whole call, jobs included).
    """

    def __init__(self, url: str, token: Optional[str] = None, poll_interval: float = 0.2) -> None:
        self.url = url.rstrip("/")
        self.token = token
        self.poll_interval = poll_interval

    # -- HTTP -----------------------------------------------------------------

    def _request(self, method: str, path: str, body: Any = None, timeout: float = 60.0) -> Tuple[int, Dict[str, str], Any]:
        url = path if path.startswith("http") else self.url + path
        data = None
        headers = {"accept": "application/json"}
        if body is not None:
            data = json.dumps(body).encode()
            headers["content-type"] = "application/json"
        if self.token:
            headers["authorization"] = f"Bearer {self.token}"
        request = urllib.request.Request(url, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(request, timeout=max(timeout, 0.1)) as response:
                raw = response.read()
                return response.status, dict(response.headers.items()), json.loads(raw) if raw else None
        except urllib.error.HTTPError as e:
            raw = e.read()
            try:
                problem = json.loads(raw) if raw else None
            except ValueError:
                problem = None
            return e.code, dict(e.headers.items()), problem

    @staticmethod
    def _raise(status: int, problem: Any, given_speed: Optional[float] = None) -> None:
        if isinstance(problem, dict) and str(problem.get("type", "")).endswith("/gait-absent"):
            err = GaitAbsent(problem.get("detail", "gait absent"))
            robot = "intervals_m_per_s" in problem
            err.apex_intervals = [tuple(i) for i in problem.get("intervals", [])]
            err.intervals = [tuple(i) for i in problem.get("intervals_m_per_s" if robot else "intervals", [])]
            err.speed = given_speed
            raise err
        detail = problem.get("detail") if isinstance(problem, dict) else None
        raise ClientError(f"HTTP {status}: {detail or problem}", status, problem if isinstance(problem, dict) else None)

    # -- calls ----------------------------------------------------------------

    def solve(self, model: Union[Mapping[str, Any], Any, None], gait: str, speed: float,
              progress: Optional[ProgressCallback] = None, timeout: float = 600.0,
              robot: Optional[bool] = None) -> RemoteOrbit:
        """The orbit of ``gait`` at ``speed`` (``POST /v1/gaits``), following
        the job if one is started and calling ``progress(fraction,
        message)`` as it advances. ``model`` is a dict of model parameters,
        a gaitd.Model, or a robot (a gaitd.Robot, or a dict with
        ``robot=True``): then ``speed`` is in m/s. Raises GaitAbsent (with
        ``intervals``) or ClientError."""
        from ._gaitd import Robot

        is_robot = isinstance(model, Robot) if robot is None else robot
        fields = _as_dict(model)
        if is_robot:
            fields = {k: v for k, v in fields.items() if v is not None}
            body = {"robot": fields, "gait": gait, "speed_m_per_s": speed}
        else:
            body = {"model": fields, "gait": gait, "speed": speed}
        deadline = time.monotonic() + timeout
        status, headers, document = self._request("POST", "/v1/gaits", body, timeout)
        if status == 200:
            return RemoteOrbit(document)
        if status != 202:
            self._raise(status, document, speed)
        location = headers.get("Location") or headers.get("location") or document["links"]["self"]
        job = document
        while True:
            p = job.get("progress") or {}
            if progress is not None and p:
                progress(float(p.get("fraction", 0.0)), str(p.get("current", "")))
            state = job.get("status")
            if state == "succeeded":
                break
            if state in ("failed", "cancelled"):
                self._raise(422 if job.get("error") else 500, job.get("error") or {"detail": f"job {state}"}, speed)
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f"the job {job.get('id')} did not finish within {timeout} s")
            time.sleep(min(self.poll_interval, remaining))
            status, _, job = self._request("GET", location, timeout=remaining)
            if status != 200:
                self._raise(status, job, speed)
        # The same POST now answers 200 from the store with every orbit.
        status, _, document = self._request("POST", "/v1/gaits", body, max(deadline - time.monotonic(), 1.0))
        if status != 200:
            self._raise(status, document, speed)
        return RemoteOrbit(document)

    def trajectory(self, orbit_id: Union[int, RemoteOrbit], rate_hz: float = 500.0, strides: int = 2,
                   grid: str = "uniform", loop: bool = False, robot: Any = None,
                   timeout: float = 120.0, **query: Any) -> Trajectory:
        """The sampled trajectory of a stored orbit (``GET
        /v1/orbits/{id}/trajectory?format=json``) as a Trajectory of numpy
        arrays. ``robot`` (a gaitd.Robot or a dict with ``mass_kg``,
        ``leg_length_m`` and optionally ``gravity``) asks for SI units;
        other keywords are passed as query parameters (``thigh``, ...)."""
        if isinstance(orbit_id, RemoteOrbit):
            orbit_id = orbit_id.id
        params: Dict[str, Any] = {"rate_hz": rate_hz, "strides": strides, "grid": grid,
                                  "loop": "true" if loop else "false", "format": "json"}
        if robot is not None:
            r = _as_dict(robot)
            params["mass_kg"] = r["mass_kg"]
            params["leg_length_m"] = r["leg_length_m"]
            if r.get("gravity") is not None:
                params["gravity"] = r["gravity"]
        params.update(query)
        path = f"/v1/orbits/{int(orbit_id)}/trajectory?" + urllib.parse.urlencode(params)
        status, _, document = self._request("GET", path, timeout=timeout)
        if status != 200:
            self._raise(status, document)
        return Trajectory.from_json(document)
