"""One trial of the paper's experiment: grasped ply, transport by one method, placement.

The robot starts at "close to pick" holding the ply's short-edge middle; the simulated
operator holds the far corners. The trial runs on the simulated clock until the TCP has
settled at the placement point (within 2 cm, < 1 cm/s for 0.5 s), then the gripper opens
(not timed, as in the paper), or until the time limit. Sampled at 100 Hz into a
TrialRecord; metrics come from `comanip.experiments.metrics`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from comanip.control.loop import ControlLoop
from comanip.control.manager import ControllerManager
from comanip.control.safety import SafetyConfig, SafetyLayer
from comanip.coordinator.config import NodeConfig
from comanip.coordinator.node import ControllerNode
from comanip.errors import ComanipError
from comanip.experiments.faults import (
    FaultHarness,
    FaultReport,
    FaultSpec,
    build_cell,
    check_faults,
    parse_fault,
)
from comanip.experiments.metrics import (
    METHODS,
    SETTLE_RADIUS_M,
    TrialMetrics,
    compute_trial_metrics,
    settled_by_end,
)
from comanip.experiments.operator.config import OperatorConfig, load_operator_config
from comanip.experiments.operator.methods import make_operator
from comanip.experiments.record import TrialRecord
from comanip.sim.backend import SimRobot
from comanip.sim.cosim import robot_for
from comanip.sim.workcell.config import SCENES, WorkcellConfig
from comanip.sim.workcell.loader import load_workcell_config
from comanip.sim.workcell.runtime import Workcell
from comanip.sim.world import robot_spec

if TYPE_CHECKING:
    from comanip.perception.speech.inloop import VoiceConfig
    from comanip.recording.tap import TrialTap

SPEECH_MODES = ("typed", "audio")  # typed: text after a fixed delay; audio: real recognition
SAMPLE_PERIOD_TICKS = 10  # 100 Hz recording
WARM_UP_S = 1.0


class TrialError(ComanipError, ValueError):
    """A trial request that cannot be run (unknown method or scene)."""


@dataclass
class TrialResult:
    """A trial's record, its metrics and how fast it ran."""

    record: TrialRecord
    metrics: TrialMetrics
    wall_s: float
    sim_s: float
    faults: list[FaultReport] = field(default_factory=list)  # one per injected fault
    build_s: float = 0.0  # wall seconds building the workcell, robot and operator
    stepped_s: float = 0.0  # all simulated seconds: warm-up, trial and placing

    @property
    def real_time_factor(self) -> float:
        """Trial seconds per wall second of the whole call (building included)."""
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def stepping_real_time_factor(self) -> float:
        """Simulated seconds per wall second of stepping the scene (building excluded)."""
        stepping = self.wall_s - self.build_s
        return self.stepped_s / stepping if stepping > 0 else float("inf")

    def to_json(self) -> dict[str, Any]:
        """Metrics plus run figures, JSON-ready."""
        out = self.metrics.to_json()
        out.update(wall_s=round(self.wall_s, 3), sim_s=round(self.sim_s, 3),
                   real_time_factor=round(self.real_time_factor, 3),
                   stepping_real_time_factor=round(self.stepping_real_time_factor, 3))
        if self.faults:  # only then: a plain trial's JSON stays TrialMetrics' own
            out["faults"] = [f.to_json() for f in self.faults]
        return out


def node_config_for(cell_cfg: WorkcellConfig, operator: OperatorConfig) -> NodeConfig:
    """The controller node's configuration for a workcell (obstacle known to APPROACH)."""
    obstacle: dict[str, Any] = {}
    if cell_cfg.has_obstacle:
        ob = cell_cfg.obstacle
        obstacle = {
            # The ply hangs from the gripper towards +x: the region it sweeps over the bar.
            "obstacle_center_m": (ob.bar_center[0] - cell_cfg.ply.length / 2,
                                  ob.bar_center[1], ob.bar_center[2]),
            "obstacle_size_m": (ob.length + cell_cfg.ply.length, ob.profile, ob.profile),
            "obstacle_clearance_m": operator.obstacle_clearance_m,
        }
    # from_mapping already makes the config's lists the declared 3-tuples.
    return NodeConfig(approach_goal_m=cell_cfg.goal_position,
                      approach_via_m=cell_cfg.via_position, **obstacle)


class _Recorder:
    """Samples t, TCP and the estimated end-effector force norm at 100 Hz; notes how each
    robot-led move ends (every tick, so that none is missed)."""

    def __init__(self, robot: SimRobot, cell: Workcell, manager: ControllerManager) -> None:
        self.robot, self.cell, self.manager = robot, cell, manager
        self.steps: list[tuple[str, float]] = []
        self._result = manager.last_result
        self.t: list[float] = []
        self.tcp: list[np.ndarray] = []
        self.force: list[float] = []
        self.peak_strain = 0.0
        self.obstacle_contacts = 0
        self._in_contact = False
        self._count = 0

    def __call__(self, state: Any, command: Any) -> None:
        result = self.manager.last_result
        if result is not self._result:
            self._result = result
            if result is not None and result.residual_m is not None:
                self.steps.append((result.status.value, result.residual_m))
        self._count += 1
        if self._count % SAMPLE_PERIOD_TICKS:
            return
        self.t.append(state.t)
        self.tcp.append(state.tcp_position.copy())
        self.force.append(float(np.linalg.norm(self.robot.external_wrench()[:3])))
        self.peak_strain = max(self.peak_strain, self.cell.max_strain())
        touching = self.cell.ply_obstacle_contacts() > 0
        if touching and not self._in_contact:
            self.obstacle_contacts += 1  # count contact episodes, not contact points
        self._in_contact = touching

    def settled(self, goal: np.ndarray) -> bool:
        """The metrics' own settle test, once its window is complete (the last 3 s first)."""
        return settled_by_end(self.t, self.tcp, goal,
                              round(3.0 / (SAMPLE_PERIOD_TICKS * self.robot.dt)))


def run_trial(method: str, scene: str, seed: int = 0, *,
              operator_config: OperatorConfig | None = None,
              workcell_config: WorkcellConfig | None = None,
              safety_config: SafetyConfig | None = None,
              speech: str = "typed", voice: VoiceConfig | None = None,
              faults: Sequence[FaultSpec | str] = (),
              taps: Sequence[TrialTap] = ()) -> TrialResult:
    """Run one trial on the simulated workcell; never raises for a failed trial.

    operator_config, workcell_config, safety_config: the trial's sections (default: the
    packaged ones; see comanip.experiments.config.trial_config).

    taps: attached after the warm-up, closed with the result (recording, replay, Rerun,
    video; see comanip.recording.tap).

    faults: FaultSpecs or "NAME@T_S" strings, injected at trial time T_S (see
    comanip.experiments.faults); each gets a report in TrialResult.faults.

    speech="audio" sends the operator's commands through speech synthesis and the real
    recogniser (voice: how the person sounds) instead of as text after a fixed delay.
    """
    if method not in METHODS:
        raise TrialError(f"unknown method {method!r}; known: {list(METHODS)}")
    if scene not in SCENES:
        raise TrialError(f"unknown scene {scene!r}; known: {list(SCENES)}")
    if speech not in SPEECH_MODES:
        raise TrialError(f"unknown speech mode {speech!r}; known: {list(SPEECH_MODES)}")
    wall0 = time.perf_counter()
    op_cfg = operator_config or load_operator_config()
    specs = [f if isinstance(f, FaultSpec) else parse_fault(f) for f in faults]
    check_faults(specs, method, op_cfg.time_limit_s)
    cell_cfg = workcell_config or load_workcell_config(scene=scene)
    spec = robot_spec()
    cell = build_cell(cell_cfg, spec, specs)
    robot = robot_for(cell, spec)
    loop = ControlLoop(robot, ControllerManager(dt=robot.dt, active="position"),
                       SafetyLayer(safety_config, dt=robot.dt, tau_max=robot.tau_max))
    node = ControllerNode(loop, node_config_for(cell_cfg, op_cfg))
    node.holding_ply = True  # the trial starts with the ply in the gripper
    goal = np.asarray(cell_cfg.goal_position, dtype=np.float64)
    events: list[tuple[float, str]] = []
    node.subscribers.append(lambda r: events.append((r.t, f"tts: {r.text}")))
    rng = np.random.default_rng(seed)
    delivery = None
    if speech == "audio":
        from comanip.perception.speech.inloop import AudioSpeech, VoiceConfig

        delivery = AudioSpeech(voice or VoiceConfig(), seed)
    operator = make_operator(method, op_cfg, cell, node, goal, rng,
                             lambda t, text: events.append((t, text)), speech=delivery)
    build_s = time.perf_counter() - wall0
    # Warm-up (not part of the trial): the ply starts flat and taut at its rest length;
    # the person takes it up with a little slack and the scene comes to rest.
    operator.take_up(loop.state)
    loop.run_for(WARM_UP_S)
    for tap in taps:
        tap.attach(loop, node, cell)
    loop.pre_tick.append(operator.tick)
    recorder = _Recorder(robot, cell, loop.manager)
    loop.observers.append(recorder)

    failure = None
    settled = False
    t0 = loop.time
    harness = FaultHarness(loop, node, cell, operator, op_cfg, specs,
                           np.random.default_rng((seed, 1)), t0)
    limit = t0 + op_cfg.time_limit_s
    while loop.time < limit:
        loop.run_for(0.1)
        if recorder.settled(goal):
            settled = True
            break
    if settled:
        events.append((loop.time, "place: open the gripper"))
        cell.set_grip(False)  # placing: the ply is released (not timed)
        loop.run_for(0.2)
    else:
        closest = float(np.min(np.linalg.norm(np.array(recorder.tcp) - goal, axis=1)))
        failure = (f"did not settle within {SETTLE_RADIUS_M * 100:.0f} cm of the goal in "
                   f"{op_cfg.time_limit_s:.0f} s (closest {closest:.3f} m)")
    record = TrialRecord(
        method=method, scene=scene, seed=seed, goal=goal,
        t=np.array(recorder.t) - t0, tcp=np.array(recorder.tcp),
        force_norm=np.array(recorder.force),
        events=[(t - t0, text) for t, text in events if t >= t0],
        obstacle_contacts=recorder.obstacle_contacts,
        peak_ply_strain=recorder.peak_strain, failure_reason=failure,
        extra={**loop.safety.summary(), **operator.delivery.summary()},
        steps=recorder.steps,
    )
    metrics = compute_trial_metrics(record)
    result = TrialResult(record, metrics, time.perf_counter() - wall0, loop.time - t0,
                         harness.reports(metrics.success), build_s, loop.time)
    for tap in taps:
        tap.close(result)
    return result
