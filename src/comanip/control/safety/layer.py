"""The safety layer: supervisor, torque filter and intervention log, in every mode.

`ControlLoop` calls it three times a tick:
  supervise(state, manager)  after the nodes' pre-tick hooks, before the controllers:
      watchdogs, speed and separation, singularity, the force guard's verdict -> one speed
      scale that the manager applies to motions (their clock runs at the scale) and the
      wrist follower to its reference; causes that need a motion to end stop it.
  filter(state, tau, out)    after the controllers: the compiled torque filter (kernel.py),
      whose TCP brake also enforces the scaled speed where no motion runs (hand guiding).
  after_step(backend, compute_s)  after the physics step: the force guard (the external
      wrench is only known once the step is solved) and the tick-overrun watchdog.

The safe state for every cause is the same: the speed scale goes to 0 at the configured
rate (a paused motion holds its current setpoint, the follower freezes its reference, a
hand-guided arm is braked), with the stiffness unchanged: nothing jumps. It comes back
when the cause clears, slower than it went. Every onset is logged with time, cause and
values, told to the listeners (the controller node says it aloud) and counted.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from comanip.control.safety import kernel as k
from comanip.control.safety.config import MODES, SafetyConfig, load_safety_config
from comanip.control.safety.ssm import SpeedSeparationMonitor
from comanip.core.messages import PersonTrack, SafetyEvent
from comanip.robot import fr3
from comanip.robot.backend import RobotBackend, RobotState

if TYPE_CHECKING:
    from comanip.control.manager import ControllerManager

Array = NDArray[np.float64]
Listener = Callable[[SafetyEvent], None]

# Names of the torque filter's bits, as logged and counted.
FILTER_CAUSES = {
    k.NONFINITE: "nonfinite_torque", k.JOINT_LIMIT: "joint_limit",
    k.JOINT_VELOCITY: "joint_velocity", k.TCP_SPEED: "tcp_speed", k.WORKSPACE: "workspace",
    k.TORQUE: "torque_limit", k.TORQUE_RATE: "torque_rate", k.NONFINITE_STATE: "nonfinite_state",
}
_FILTER_VALUE = {
    k.NONFINITE: ("entries", 0), k.JOINT_LIMIT: ("depth_rad", 1),
    k.JOINT_VELOCITY: ("velocity_ratio", 2), k.TCP_SPEED: ("tcp_speed_mps", 3),
    k.WORKSPACE: ("depth_m", 4), k.TORQUE: ("torque_ratio", 5), k.TORQUE_RATE: ("step_nm", 6),
    k.NONFINITE_STATE: ("entries", 0),
}
# What each pause cause says when it begins (the clearing text is "<what> cleared").
_SAY = {
    "ssm": "someone is too close, stopping",
    "force": "the pull is too strong, holding",
    "singularity": "too close to a singularity, stopping",
    "workspace": "at the edge of the workspace, stopping",
    "nonfinite": "controller fault, holding",
    "overrun": "the control loop is late, holding",
}
# Causes that a running motion cannot wait out (it drives into them).
_STOPS_MOTION = ("singularity", "workspace")
SMOOTH_S = 0.02  # time constant [s] of the speed scale's smoothing


@dataclass(frozen=True)
class Intervention:
    """One safety intervention: when, why, and the numbers behind it."""

    t: float
    cause: str
    values: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, object]:
        """JSON-ready dict."""
        return {"t": round(self.t, 4), "cause": self.cause,
                "values": {key: round(v, 6) for key, v in self.values.items()}}


class Watchdog:
    """A stream that must keep coming: expired when its newest stamp is too old."""

    def __init__(self, name: str, timeout_s: float, text: str) -> None:
        self.name, self.timeout_s, self.text = name, timeout_s, text
        self.last = -math.inf
        self.armed = False

    def feed(self, stamp: float) -> None:
        """The stream delivered data captured (or sent) at `stamp`; arms the watchdog."""
        self.last = max(self.last, stamp)
        self.armed = True

    def expired(self, t: float) -> bool:
        """True when armed and the newest data is older than the timeout at time t."""
        return self.armed and t - self.last > self.timeout_s


def _params(cfg: SafetyConfig, tau_max: Array, dt: float) -> Array:
    p = np.zeros(k.PARAM_SIZE)
    p[k.TAU_MAX:k.TAU_MAX + 7] = tau_max * cfg.torque.limit_fraction
    p[k.DTAU] = cfg.torque.rate_nm_per_s * dt
    j = cfg.joints
    p[k.Q_LO:k.Q_LO + 7] = fr3.Q_MIN + j.margin_rad
    p[k.Q_HI:k.Q_HI + 7] = fr3.Q_MAX - j.margin_rad
    # The repulsion reaches `repulsion_fraction` of the joint's torque limit at the limit.
    p[k.K_REP:k.K_REP + 7] = j.repulsion_fraction * tau_max / j.margin_rad
    p[k.D_REP] = j.repulsion_damping_nm_s_per_rad
    p[k.DQ_LIM:k.DQ_LIM + 7] = fr3.DQ_MAX * j.velocity_fraction
    p[k.C_DQ] = j.velocity_damping_nm_s_per_rad
    p[k.V_LIM] = cfg.tcp.robot_led_mps + cfg.tcp.margin_mps  # until the first supervise()
    p[k.C_V] = cfg.tcp.brake_n_s_per_m
    p[k.F_BRAKE] = cfg.tcp.brake_max_n
    w = cfg.workspace
    p[k.BOX_LO:k.BOX_LO + 3] = w.min_m
    p[k.BOX_HI:k.BOX_HI + 3] = w.max_m
    p[k.K_WALL] = w.wall_n_per_m
    p[k.D_WALL] = w.wall_damping_n_s_per_m
    p[k.F_WALL] = w.wall_max_n
    return p


class SafetyLayer:
    """Limits, watchdogs, speed and separation monitoring and the force guard of one arm."""

    def __init__(self, config: SafetyConfig | None = None, *, dt: float = 0.001,
                 tau_max: Array = fr3.TAU_MAX,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.cfg = config or load_safety_config()
        self.dt = dt
        self.clock = clock  # wall clock of the tick-overrun watchdog only
        self.params = _params(self.cfg, np.asarray(tau_max, dtype=np.float64), dt)
        self.last_torque = np.zeros(7)
        self.values = np.zeros(k.VALUES_SIZE)
        self._scratch = np.zeros(k.SCRATCH_SIZE)
        self.speed_scale = 1.0  # of the motions' clocks and the wrist reference
        self._ramped = 1.0  # the rate-limited scale before the smoothing
        self._smooth = 1.0 - math.exp(-dt / SMOOTH_S)
        self.safety_scale = 1.0  # of the TCP speed limit
        self.mode = "robot_led"
        self._limits = {mode: self.cfg.tcp.limit(mode) for mode in MODES}
        self.following = False  # set by the controller node while it follows the wrist
        self.listeners: list[Listener] = []
        self.log: list[Intervention] = []
        self.counts: dict[str, int] = {}
        self.limited_ticks = 0  # ticks on which the torque filter changed the torque
        self.causes: dict[str, float] = {}  # active pause causes -> onset time
        self.ssm = SpeedSeparationMonitor(self.cfg.ssm)
        self.ssm_speed_mps = math.inf
        self.force_n = 0.0
        self.peak_force_n = 0.0
        w = self.cfg.watchdogs
        self.watchdogs: dict[str, Watchdog] = {
            "commands": Watchdog("commands", w.commands_s, "the command stream stopped, holding"),
            "person_tracks": Watchdog("person_tracks", w.person_tracks_s,
                                      "I can't see the workspace, holding"),
        }
        self._mask = 0
        self._ticks = 0
        self._manip_prev = 0.0
        self._manip_rate = 0.0
        self._force_low_since: float | None = None
        self._resume_from: float | None = None
        self._ssm_reduced = False
        self._speed_scaled = False
        self._nonfinite_run = 0
        self._last_nonfinite = -math.inf
        self._overrun_run = 0
        self._good_run = 0
        self._t = 0.0

    # --- inputs ---------------------------------------------------------------------
    def on_people(self, stamp: float, tracks: Sequence[PersonTrack]) -> None:
        """One frame of the person tracker, captured at `stamp`, with everyone it saw (none
        is an answer too: the frame feeds the tracker's watchdog)."""
        for track in tracks:
            self.ssm.on_track(track)
        self.watchdogs["person_tracks"].feed(stamp)

    def feed_commands(self, t: float) -> None:
        """The command stream (the controller node's tick) is alive at t."""
        self.watchdogs["commands"].feed(t)

    def heartbeat(self, source: str, t: float) -> None:
        """A perception source (e.g. "speech") is alive at t; its first beat arms it."""
        name = f"heartbeat:{source}"
        wd = self.watchdogs.get(name)
        if wd is None:
            wd = self.watchdogs[name] = Watchdog(
                name, self.cfg.watchdogs.heartbeat_s, f"I lost the {source} input, holding")
        wd.feed(t)

    def release(self, name: str) -> bool:
        """Disarm an expired watchdog whose source another channel has taken over from (e.g.
        a typed command after the speech engine died); True if one was released."""
        wd = self.watchdogs.get(name)
        if wd is None or not wd.expired(self._t):
            return False
        wd.armed = False
        self.record(self._t, f"released:{name}")
        return True

    def record(self, t: float, cause: str, **values: float) -> None:
        """Log and count an intervention (also those made elsewhere, e.g. by the wrist
        follower rejecting a detection)."""
        self.log.append(Intervention(t, cause, values))
        self.counts[cause] = self.counts.get(cause, 0) + 1

    # --- state ------------------------------------------------------------------------
    @property
    def state(self) -> str:
        """"hold" with a pause cause active, "reduced" below full speed, else "normal"."""
        if self.causes:
            return "hold"
        return "reduced" if self.safety_scale < 1.0 else "normal"

    @property
    def interventions(self) -> int:
        """How many interventions were logged."""
        return len(self.log)

    def _cause(self, t: float, name: str, active: bool, text: str = "", **values: float) -> None:
        if active == (name in self.causes):
            return
        if active:
            self.causes[name] = t
            self.record(t, name, **values)
            self._emit(SafetyEvent(t, name, True, text or _SAY.get(name, name), True))
        else:
            del self.causes[name]
            what = name.split(":")[-1].replace("_", " ")
            self._emit(SafetyEvent(t, name, False, f"{what} cleared", False))

    def _emit(self, event: SafetyEvent) -> None:
        for listener in self.listeners:
            listener(event)

    # --- the tick ---------------------------------------------------------------------
    def supervise(self, state: RobotState, manager: ControllerManager) -> None:
        """Before the controllers: decide the speed scale and stop what must stop."""
        t = self._t = state.t
        cfg = self.cfg
        if self.following:
            mode = "following"
        elif manager.motion is not None or manager.active == "position":
            mode = "robot_led"
        else:
            mode = "hand_guided"
        self.mode = mode
        limit = self._limits[mode]
        for name, wd in self.watchdogs.items():
            expired = wd.expired(t)
            if expired != (name in self.causes):
                self._cause(t, name, expired, wd.text, age_s=t - wd.last)
                if expired and name == "commands":
                    # The feed-forwards assume a live node: drop them with it.
                    manager.feedforward[:] = 0.0
                    manager.impedance.apply_wrench(np.zeros(6))
        target = 1.0
        if self.ssm.tracks:
            allowed = self.ssm.update(t, float(state.tcp_position[0]),
                                      float(state.tcp_position[1]), mode == "hand_guided")
            target = self._ssm(t, allowed, limit)
        elif "ssm" in self.causes:
            self._cause(t, "ssm", False)
            self.ssm_speed_mps = math.inf
        target = min(target, self._singularity(t))
        target_free = target  # before the pause causes
        self._workspace(t, state)
        if self._nonfinite_run == 0 and "nonfinite" in self.causes and (
                t - self._last_nonfinite >= cfg.watchdogs.nonfinite_clear_s):
            self._cause(t, "nonfinite", False)
        if self.causes:
            target = 0.0
            force = self.causes.get("force")
            if (force is not None and self.force_n > cfg.force.limit_n
                    and t - force < cfg.force.yield_s):
                # Yield: back along the motion's own path, as long as the pull stays high
                # (for a while: a pull the motion did not cause is not undone by backing).
                target = -cfg.force.yield_scale
        self._stop_motion(t, manager)
        # Two ramps: the safety scale, which lowers the brake's limit, and below it the
        # motion's clock, slowed further where the planned motion is faster than the limit.
        # A hold for a pull does not brake: braking a hand-guided arm would pull harder on
        # the ply and the person (it yields instead, see the node).
        others = len(self.causes) > ("force" in self.causes)
        self.safety_scale = self._ramp(self.safety_scale, 0.0 if others else target_free)
        self._ramped = self._ramp(self._ramped, min(target, self._motion_speed(t, manager, limit)))
        # The ramp's corners, smoothed over SMOOTH_S: a linear ramp of the clock steps the
        # acceleration, and the position controller rebounds after it (2.6 cm/s from 0.2 m/s).
        scale = self.speed_scale + (self._ramped - self.speed_scale) * self._smooth
        if abs(scale - self._ramped) < 1e-3:
            scale = self._ramped  # lands on 0 (a paused motion) and 1 exactly
        self.speed_scale = scale
        manager.speed_scale = scale
        # The brake never undercuts a motion that is still slowing on its smoothed clock.
        brake = max(self.safety_scale, min(scale, 1.0))
        self.params[k.V_LIM] = limit * brake + cfg.tcp.margin_mps

    def _ramp(self, scale: float, target: float) -> float:
        s = self.cfg.scale
        if target < scale:
            return max(scale - s.down_per_s * self.dt, target)
        return min(scale + s.up_per_s * self.dt, target)

    def _ssm(self, t: float, allowed: float, limit: float) -> float:
        cfg = self.cfg
        self.ssm_speed_mps = allowed
        stop = allowed <= 0.0
        if stop:
            self._resume_from = None
            self._cause(t, "ssm", True, separation_m=self.ssm.separation_m)
        elif "ssm" in self.causes:
            # Resume only once the person is clearly out of the stop zone, for a while.
            clear = allowed * (cfg.ssm.reaction_time_s + 0.5 * cfg.ssm.stopping_time_s)
            if clear < cfg.ssm.resume_margin_m:
                self._resume_from = None
            elif self._resume_from is None:
                self._resume_from = t
            elif t - self._resume_from >= cfg.scale.resume_delay_s:
                self._cause(t, "ssm", False)
        reduced = allowed < limit
        if reduced and not self._ssm_reduced:
            self.record(t, "ssm_reduced", separation_m=self.ssm.separation_m,
                        allowed_mps=allowed)
        self._ssm_reduced = reduced
        return min(1.0, allowed / limit)

    def _motion_speed(self, t: float, manager: ControllerManager, limit: float) -> float:
        # A planned motion faster than the mode's TCP limit (a joint motion sweeps the TCP
        # at up to 0.6 m/s) runs on a slower clock instead of against the brake.
        # It aims 10 % under the limit: the scale's ramp and the tracking lag overshoot.
        nominal = manager.nominal_speed
        aim = 0.9 * limit
        scaled = manager.motion is not None and nominal > aim
        if scaled and not self._speed_scaled:
            self.record(t, "tcp_speed_scaled", nominal_mps=nominal, limit_mps=limit)
        self._speed_scaled = scaled
        return aim / nominal if scaled else 1.0

    def _singularity(self, t: float) -> float:
        if self._ticks == 0:
            return 1.0  # nothing measured yet
        s = self.cfg.singularity
        w = float(self.values[k.V_MANIPULABILITY])  # of the last tick
        rate = (w - self._manip_prev) / self.dt if self._ticks > 1 else 0.0
        self._manip_prev = w
        if w >= s.slow_below and "singularity" not in self.causes:
            self._manip_rate = 0.0  # far from any singularity: nothing to track
            return 1.0
        self._manip_rate += 0.05 * (rate - self._manip_rate)  # filtered dw/dt [1/s]
        deeper = self._manip_rate < -1e-4
        stop = deeper and w <= s.stop_below
        if stop != ("singularity" in self.causes):
            self._cause(t, "singularity", stop, manipulability=w)
        if w >= s.slow_below or not deeper:
            return 1.0
        return max(0.0, (w - s.stop_below) / (s.slow_below - s.stop_below))

    def _workspace(self, t: float, state: RobotState) -> None:
        # The torque filter saw the TCP outside the box last tick: is it moving further out?
        outward = False
        if self._mask & k.WORKSPACE:
            w = self.cfg.workspace
            p = state.tcp_position.tolist()
            v = (state.jacobian[:3] @ state.dq).tolist()
            for i in range(3):
                outward = outward or (p[i] < w.min_m[i] and v[i] < 0.0) or (
                    p[i] > w.max_m[i] and v[i] > 0.0)
        if outward != ("workspace" in self.causes):
            p = state.tcp_position
            self._cause(t, "workspace", outward, x=float(p[0]), y=float(p[1]), z=float(p[2]))

    def _stop_motion(self, t: float, manager: ControllerManager) -> None:
        # A motion that drives into the cause cannot wait it out: a jerk-limited stop, which
        # the manager ends once the speed scale has reached 0.
        if manager.motion is not None and any(c in self.causes for c in _STOPS_MOTION):
            manager.stop(t)

    def filter(self, state: RobotState, tau: Array, out: Array) -> int:
        """The torque filter: tau (the controllers' output) -> out (what may be sent)."""
        mask = k.filter_torque(tau, state.q, state.dq, state.jacobian, state.tcp_position,
                               self.last_torque, self.params, self._scratch, self.values, out)
        self._ticks += 1
        if mask:
            self._on_mask(state.t, mask)
        elif self._mask:
            self._mask = 0
        if self._nonfinite_run and not mask & (k.NONFINITE | k.NONFINITE_STATE):
            self._nonfinite_run = 0
        return mask

    def _on_mask(self, t: float, mask: int) -> None:
        self.limited_ticks += 1
        new = mask & ~self._mask
        self._mask = mask
        for bit in k.BITS:
            if new & bit:
                key, slot = _FILTER_VALUE[bit]
                self.record(t, FILTER_CAUSES[bit], **{key: float(self.values[slot])})
        if mask & (k.NONFINITE | k.NONFINITE_STATE):
            self._nonfinite_run += 1
            self._last_nonfinite = t
            if self._nonfinite_run >= self.cfg.watchdogs.nonfinite_trip_ticks:
                self._cause(t, "nonfinite", True, ticks=float(self._nonfinite_run))

    def after_step(self, backend: RobotBackend, compute_s: float) -> None:
        """After the physics step: the force guard, and the tick's compute time."""
        cfg = self.cfg
        t = self._t
        w = cfg.watchdogs
        if compute_s > w.tick_budget_s:
            self._overrun_run += 1
            self._good_run = 0
            if self._overrun_run == w.overrun_trip_ticks:
                self._cause(t, "overrun", True, compute_s=compute_s)
        else:
            self._overrun_run = 0
            self._good_run += 1
            if "overrun" in self.causes and self._good_run >= w.overrun_trip_ticks:
                self._cause(t, "overrun", False)
        if self._ticks % cfg.force.period_ticks:
            return
        wrench = backend.external_wrench()
        f = math.sqrt(float(wrench[0]) ** 2 + float(wrench[1]) ** 2 + float(wrench[2]) ** 2)
        if not math.isfinite(f):
            return
        self.force_n = f
        self.peak_force_n = max(self.peak_force_n, f)
        g = cfg.force
        if f > g.limit_n:
            self._force_low_since = None
            if "force" not in self.causes:
                self._cause(t, "force", True, f"the pull is too strong, {f:.0f} newtons, "
                            "holding", force_n=f)
        elif "force" in self.causes:
            if f > g.release_n:
                self._force_low_since = None
            elif self._force_low_since is None:
                self._force_low_since = t
            elif t - self._force_low_since >= g.release_hold_s:
                self._cause(t, "force", False)

    def summary(self) -> dict[str, float]:
        """Counts for the trial metrics: total, and per cause as "safety_<cause>"."""
        out = {"interventions": float(self.interventions),
               "safety_limited_ticks": float(self.limited_ticks),
               "safety_peak_force_n": self.peak_force_n}
        for cause, n in sorted(self.counts.items()):
            out[f"safety_{cause.replace(':', '_')}"] = float(n)
        return out
