"""What one simulated co-manipulation trial leaves behind: a validated, JSON-able record.

Conventions the trial runner follows:
- `t` are sample times [s] from the trial start (about 100 Hz), strictly increasing;
  `tcp` the TCP positions [m] in `fr3_link0`; `force_norm` the end-effector external
  force norm [N] at the same samples.
- `events` are (time [s], text) pairs. A command the operator said is written
  "say: <words>" (e.g. "say: move forward"); metrics count exactly those as commands.
  Anything else (e.g. "mode: wrist", "tts: moving up") is context, not a command.
- `steps` are the robot-led moves (a voice step, a segment of the predefined path) as
  (status, residual [m]): how each ended ("finished", "timeout") and how far the TCP was
  from its goal then.
- `failure_reason` is None unless the runner saw the trial fail (timeout, ply torn,
  collision...); whether the TCP settled at the goal is decided by the metrics.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comanip.errors import ComanipError

Array = NDArray[np.float64]

COMMAND_PREFIX = "say:"


class RecordError(ComanipError, ValueError):
    """A TrialRecord field has the wrong type or shape, or is not finite."""


def _array(value: ArrayLike, shape: tuple[int | None, ...], name: str) -> Array:
    """`value` as a finite float64 array whose shape matches `shape` (None: any length)."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise RecordError(f"`{name}` must be numeric, got {type(value).__name__}") from exc
    if arr.ndim != len(shape) or any(
        s is not None and s != n for s, n in zip(shape, arr.shape, strict=True)
    ):
        want = tuple("N" if s is None else s for s in shape)
        raise RecordError(f"`{name}` must have shape {want}, got {arr.shape}")
    if not np.isfinite(arr).all():
        where = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise RecordError(f"`{name}` must be finite, got a NaN or inf at index {where}")
    return arr


def _finite(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise RecordError(f"`{name}` must be a finite number, got {value!r}")
    return float(value)


@dataclass(eq=False)
class TrialRecord:
    """One trial: sampled TCP path and force, events, and the runner's verdict."""

    method: str
    scene: str
    seed: int
    goal: Array
    t: Array
    tcp: Array
    force_norm: Array
    t_motion_start: float | None = None
    events: list[tuple[float, str]] = field(default_factory=list)
    obstacle_contacts: int = 0
    peak_ply_strain: float = 0.0
    failure_reason: str | None = None
    extra: dict[str, float] = field(default_factory=dict)
    steps: list[tuple[str, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        for name in ("method", "scene"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise RecordError(f"`{name}` must be a non-empty string, got {value!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise RecordError(f"`seed` must be an int, got {self.seed!r}")
        self.seed = int(self.seed)
        self.goal = _array(self.goal, (3,), "goal")
        self.t = _array(self.t, (None,), "t")
        n = self.t.shape[0]
        if n < 2:
            raise RecordError(f"`t` must have at least 2 samples, got {n}")
        if not (np.diff(self.t) > 0.0).all():
            i = int(np.argmax(np.diff(self.t) <= 0.0))
            raise RecordError(
                f"`t` must be strictly increasing, t[{i}]={self.t[i]} >= t[{i + 1}]={self.t[i + 1]}"
            )
        self.tcp = _array(self.tcp, (n, 3), "tcp")
        self.force_norm = _array(self.force_norm, (n,), "force_norm")
        if (self.force_norm < 0.0).any():
            raise RecordError(f"`force_norm` must be >= 0, got min {self.force_norm.min()}")
        if self.t_motion_start is not None:
            self.t_motion_start = _finite(self.t_motion_start, "t_motion_start")
        events = []
        for i, ev in enumerate(self.events):
            if len(ev) != 2 or not isinstance(ev[1], str):
                raise RecordError(f"`events[{i}]` must be (time, text), got {ev!r}")
            events.append((_finite(ev[0], f"events[{i}]"), ev[1]))
        self.events = events
        c = self.obstacle_contacts
        if isinstance(c, bool) or not isinstance(c, int | np.integer) or c < 0:
            raise RecordError(f"`obstacle_contacts` must be an int >= 0, got {c!r}")
        self.obstacle_contacts = int(c)
        self.peak_ply_strain = _finite(self.peak_ply_strain, "peak_ply_strain")
        if self.failure_reason is not None and not isinstance(self.failure_reason, str):
            reason = self.failure_reason
            raise RecordError(f"`failure_reason` must be a str or None, got {reason!r}")
        self.extra = {str(k): _finite(v, f"extra[{k!r}]") for k, v in self.extra.items()}
        steps = []
        for i, step in enumerate(self.steps):
            if len(step) != 2 or not isinstance(step[0], str):
                raise RecordError(f"`steps[{i}]` must be (status, residual_m), got {step!r}")
            residual = _finite(step[1], f"steps[{i}]")
            if residual < 0.0:
                raise RecordError(f"`steps[{i}]` residual must be >= 0, got {residual}")
            steps.append((step[0], residual))
        self.steps = steps

    @property
    def n_commands(self) -> int:
        """Number of spoken commands (events whose text starts with "say:")."""
        return sum(1 for _, text in self.events if text.startswith(COMMAND_PREFIX))

    def to_json(self) -> dict[str, Any]:
        """A JSON-compatible dict (arrays as lists); `from_json` restores it exactly."""
        return {
            "method": self.method,
            "scene": self.scene,
            "seed": self.seed,
            "goal": self.goal.tolist(),
            "t": self.t.tolist(),
            "tcp": self.tcp.tolist(),
            "force_norm": self.force_norm.tolist(),
            "t_motion_start": self.t_motion_start,
            "events": [[t, text] for t, text in self.events],
            "obstacle_contacts": self.obstacle_contacts,
            "peak_ply_strain": self.peak_ply_strain,
            "failure_reason": self.failure_reason,
            "extra": dict(self.extra),
            "steps": [[status, residual] for status, residual in self.steps],
        }

    @classmethod
    def from_json(cls, data: dict[str, Any] | str) -> TrialRecord:
        """Rebuild a record from `to_json()` output (a dict or its JSON text)."""
        d = json.loads(data) if isinstance(data, str) else dict(data)
        required = ("method", "scene", "seed", "goal", "t", "tcp", "force_norm")
        missing = [k for k in required if k not in d]
        if missing:
            raise RecordError(f"trial record JSON lacks {missing}")
        unknown = sorted(set(d) - set(cls.__dataclass_fields__))
        if unknown:
            raise RecordError(f"trial record JSON has unknown keys {unknown}")
        d["events"] = [tuple(ev) for ev in d.get("events", [])]
        d["steps"] = [tuple(st) for st in d.get("steps", [])]
        return cls(**d)
