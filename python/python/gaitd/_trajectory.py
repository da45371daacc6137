"""The sampled reference trajectory: a dict of numpy columns."""

from __future__ import annotations

from typing import Any, Dict, List, Optional

import numpy as np


class Trajectory(dict):
    """A sampled reference trajectory of an orbit: a dict from column name
    (``t``, ``x``, ``y``, ``phi``, ``alpha_BL``, ..., in the order of
    ``columns``) to a numpy float64 array with one value per sample.

    The columns, units and numbers are those of ``gaitd trajectory
    --format json`` (and of the service's trajectory route): ``units``
    maps each column to its unit label (``s``, ``m``, ``N``, ... in SI, or
    ``sqrt(l0/g)``, ``l0``, ``M*g``, ... in the model's units), ``events``
    lists the touchdowns and liftoffs (dicts of ``leg``, ``kind``,
    ``stride``, ``time``, ``phase``), and the attributes ``rate_hz``,
    ``sample_interval``, ``strides``, ``grid``, ``loop``,
    ``wrap_interval``, ``period``, ``stride_displacement``, ``scaled`` and
    ``time_unit`` are the JSON body's members.
    """

    units: Dict[str, str]
    events: List[Dict[str, Any]]
    rate_hz: float
    sample_interval: float
    strides: int
    grid: str
    loop: bool
    wrap_interval: Optional[float]
    period: float
    stride_displacement: float
    scaled: bool
    time_unit: str

    def __init__(self, columns: Dict[str, Any] = (), units: Optional[Dict[str, str]] = None,
                 events: Optional[List[Dict[str, Any]]] = None, **meta: Any) -> None:
        super().__init__(columns)
        self.units = dict(units or {})
        self.events = list(events or [])
        self.rate_hz = meta.get("rate_hz", float("nan"))
        self.sample_interval = meta.get("sample_interval", float("nan"))
        self.strides = meta.get("strides", 0)
        self.grid = meta.get("grid", "uniform")
        self.loop = meta.get("loop", False)
        self.wrap_interval = meta.get("wrap_interval")
        self.period = meta.get("period", float("nan"))
        self.stride_displacement = meta.get("stride_displacement", float("nan"))
        self.scaled = meta.get("scaled", False)
        self.time_unit = meta.get("time_unit", self.units.get("t", ""))

    @classmethod
    def _from_table(cls, names: List[str], units: List[str], table: np.ndarray,
                    head: Dict[str, Any]) -> "Trajectory":
        """From the native part: column names, units, a (samples, columns)
        table and the JSON body's other members."""
        columns = {name: np.ascontiguousarray(table[:, i]) for i, name in enumerate(names)}
        head = dict(head)
        events = head.pop("events", [])
        return cls(columns, dict(zip(names, units)), events, **head)

    @classmethod
    def from_json(cls, body: Dict[str, Any]) -> "Trajectory":
        """From the JSON body of ``gaitd trajectory --format json`` or of
        ``GET /v1/orbits/{id}/trajectory`` (already parsed)."""
        names = [c["name"] for c in body["columns"]]
        units = [c["unit"] for c in body["columns"]]
        rows = body["rows"]
        table = np.asarray(rows, dtype=np.float64).reshape(len(rows), len(names))
        head = {k: v for k, v in body.items() if k not in ("columns", "rows")}
        return cls._from_table(names, units, table, head)

    @property
    def columns(self) -> List[str]:
        """The column names, in order."""
        return list(self.keys())

    @property
    def samples(self) -> int:
        """The number of samples."""
        t = self.get("t")
        return 0 if t is None else int(t.shape[0])

    def to_numpy(self) -> np.ndarray:
        """The samples as one (samples, columns) float64 array, columns in order."""
        return np.column_stack([self[c] for c in self.columns]) if self else np.empty((0, 0))

    def to_pandas(self):
        """The samples as a pandas DataFrame (one column per column; the
        units in ``DataFrame.attrs["units"]``). Needs pandas."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError(
                "Trajectory.to_pandas() needs pandas, which is not installed: "
                "pip install pandas (or pip install 'gaitd[pandas]')"
            ) from e
        frame = pd.DataFrame({c: self[c] for c in self.columns})
        frame.attrs["units"] = dict(self.units)
        return frame

    def __repr__(self) -> str:
        return (f"Trajectory(samples={self.samples}, columns={len(self)}, strides={self.strides}, "
                f"rate_hz={self.rate_hz!r}, scaled={self.scaled})")
