"""The simulated operator: one person, built from shared parts, steered by one method.

Every person has hands on the ply's far corners (`Hands`), a voice (`Voice`), eyes that
judge where the ply's edge is, and a plan of where the edge should go (`EdgePlan`); one
`Method` strategy per method of the paper's section V (operator.methods) decides what to
do and how the hands move, and adds the parts only it needs (steering, wrist tracking).
Decisions run at 100 Hz on the simulated clock, the hands at the ply world's rate.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from comanip.coordinator.node import ControllerNode
from comanip.experiments.operator.config import OperatorConfig
from comanip.experiments.operator.hands import Hands
from comanip.experiments.operator.plan import EdgePlan
from comanip.experiments.operator.speech import Log, SpeechDelivery, TypedSpeech, Voice
from comanip.robot.backend import RobotState
from comanip.sim.workcell.runtime import Workcell

Array = NDArray[np.float64]
DECISION_PERIOD_S = 0.01


class Method(Protocol):
    """One method's strategy: what the person decides, and how the hands move."""

    def decide(self, t: float, state: RobotState) -> None:
        """At 100 Hz: what to do next."""
        ...

    def move_hands(self, t: float, state: RobotState) -> None:
        """Every hand period: where the hands go."""
        ...


class Operator:
    """The simulated person of one trial: shared parts, driven by a method's strategy."""

    def __init__(self, method: Callable[[Operator], Method], cfg: OperatorConfig,
                 cell: Workcell, node: ControllerNode, goal: Array, rng: np.random.Generator,
                 log: Log, speech: SpeechDelivery | None = None) -> None:
        self.cfg, self.cell, self.node = cfg, cell, node
        self.goal = np.asarray(goal, dtype=np.float64)
        self.rng, self.log = rng, log
        self.voice = Voice(cfg, node, log, speech or TypedSpeech(cfg))
        self.plan = EdgePlan(cfg, cell.cfg, self.goal)
        self.hands = Hands(cfg, cell, node)
        self.phase = "start"
        self.next_decision = 0.0
        self.t_begin: float | None = None
        self._idle_since: float | None = None  # since when idle, for decided()
        self._next_tick = 0.0
        self._ticks = 0
        # Parts of the method that look before each decision tick, or act after every tick.
        self.before_decision: list[Callable[[RobotState], None]] = []
        self.after_tick: list[Callable[[RobotState], None]] = []
        self.method = method(self)

    @property
    def delivery(self) -> SpeechDelivery:
        """How the person's words reach the node."""
        return self.voice.delivery

    @delivery.setter
    def delivery(self, delivery: SpeechDelivery) -> None:
        self.voice.delivery = delivery

    # --- what every method uses -----------------------------------------------------------
    def started(self, delay: float) -> float:
        """The time `delay` seconds after the person's first tick."""
        return (self.t_begin or 0.0) + delay

    def perceived_error(self, state: RobotState) -> Array:
        """Goal minus where the person sees the ply's gripper edge (noisy)."""
        noise = self.rng.normal(0.0, self.cfg.perception_noise_m, 3)
        return self.goal - state.tcp_position + noise

    def say(self, t: float, text: str) -> None:
        """Start saying a command."""
        self.voice.say(t, text)

    @property
    def speaking(self) -> bool:
        """True while an utterance has not reached the node yet (or a reply is due)."""
        return self.voice.speaking

    def idle(self) -> bool:
        """True when the person is not speaking and the robot has nothing to do."""
        return not self.speaking and not self.node.busy

    def decided(self, t: float) -> bool:
        """True once the person, idle, has looked at the result of the last command for
        `decision_s`: the next command is chosen after a step ends, not while it runs."""
        if not self.idle():
            self._idle_since = None
            return False
        if self._idle_since is None:
            self._idle_since = t
        return t + 1e-9 >= self._idle_since + self.cfg.decision_s

    def carry(self, t: float) -> None:
        """The hands carry the sheet with its edge on the plan (still without a plan)."""
        if self.plan.advance(t):
            self.hands.carry(self.plan.anchor)

    def take_up(self, state: RobotState) -> None:
        """Before the trial: take hold of the far corners where the flat sheet puts them."""
        self.hands.take_up(state)

    # --- the tick ---------------------------------------------------------------------------
    def tick(self, state: RobotState) -> None:
        """Called every control tick (pre_tick): speech delivery, hands, decisions."""
        if state.t + 1e-9 >= self._next_tick:
            for look in self.before_decision:
                look(state)
        if self.t_begin is None:
            self.t_begin = state.t
        t = state.t
        self.voice.deliver(t)
        if self._ticks % self.hands.every == 0:
            self.hands.edge_yaw(state)
            self.method.move_hands(t, state)
        self._ticks += 1
        if t + 1e-9 >= self._next_tick:
            self._next_tick = t + DECISION_PERIOD_S
            self.method.decide(t, state)
        for act in self.after_tick:
            act(state)
