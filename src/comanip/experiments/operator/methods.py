"""One strategy per method of the paper's section V, each built from the person's parts.

compliance: pull the zero-stiffness robot through the ply, then place the edge by hand.
voice: say the next 10 cm step, look, repeat. wrist: move the right wrist in front of the
camera. predefined: follow the robot along the paper's path. hybrid: wrist tracking near
the goal, voice adjustments, then hand guiding.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from comanip.coordinator.node import ControllerNode
from comanip.experiments.metrics import METHODS
from comanip.experiments.operator.config import OperatorConfig
from comanip.experiments.operator.path import MinJerkPath
from comanip.experiments.operator.person import DECISION_PERIOD_S, Method, Operator
from comanip.experiments.operator.speech import Log, SpeechDelivery
from comanip.experiments.operator.steering import Steering
from comanip.experiments.operator.wrist import WristTracking
from comanip.robot.backend import RobotState
from comanip.sim.workcell.runtime import Workcell

Array = NDArray[np.float64]


def voice_step(error: Array, cfg: OperatorConfig, deadband: float) -> str | None:
    """The next stepwise command for a remaining error: largest axis first, 10 cm steps,
    the last step of an axis as whole centimetres; None when every axis is within deadband."""
    names = (("forward", "backward"), ("left", "right"), ("up", "down"))
    axis = int(np.argmax(np.abs(error)))
    size = abs(float(error[axis]))
    if size < deadband:
        return None
    word = names[axis][0 if error[axis] > 0 else 1]
    if size >= cfg.voice_step_m:
        return f"move {word}"
    centimetres = max(1, round(size * 100))
    return f"move {word} {centimetres} centimeters"


def _steering(op: Operator, reposition_s: float) -> Steering:
    steering = Steering(op.cfg, op.hands, op.plan, op.node, op.rng, DECISION_PERIOD_S,
                        reposition_s)
    op.before_decision.append(steering.look)
    return steering


def _wrist(op: Operator) -> WristTracking:
    wrist = WristTracking(op.cfg, op.cell, op.node, op.rng, op.hands, op.plan)
    op.after_tick.append(wrist.camera)
    return wrist


def _start_following(op: Operator, t: float, state: RobotState) -> None:
    """Phases start -> controller -> following -> transport of wrist tracking: "activate
    compliance controller", "follow my hand", then carry the edge to the goal."""
    if op.phase == "start" and t >= op.started(0.5):
        op.plan.anchor = state.tcp_position.copy()
        op.plan.path = MinJerkPath([op.plan.anchor, op.plan.anchor], t, 1e-3)  # hand still
        op.say(t, "activate compliance controller")
        op.phase = "controller"
    elif op.phase == "controller" and op.idle():
        op.say(t, "follow my hand")
        op.phase = "following"
    elif op.phase == "following" and op.idle() and op.node.wrist_following:
        op.plan.start(t + op.cfg.reaction_s, op.plan.anchor,
                      speed=op.cfg.wrist_speed_mps)
        op.phase = "transport"


class Compliance:
    """Zero stiffness: the person walks the ply to the mold and pulls the robot along.

    The person holds the far corners, 0.9 m from the gripper (as in the paper): the sheet
    can pull but not push, so for the last centimetres the person walks round to the
    gripper and places the edge by hand.
    """

    def __init__(self, op: Operator) -> None:
        self.op = op
        # Holding the far corners, the person cannot push the edge back; near the mark
        # they let the far end rest and move round to the gripper to place it by hand.
        self.steering = _steering(op, op.cfg.reposition_s)

    def move_hands(self, t: float, state: RobotState) -> None:
        """Steer once transporting; carry the plan before."""
        if self.steering.active:
            self.steering.steer(t, state)
        else:
            self.op.carry(t)

    def decide(self, t: float, state: RobotState) -> None:
        """Switch the controller, allow 3-D compliance, then steer to the mark."""
        op, cfg = self.op, self.op.cfg
        if op.phase == "start" and t >= op.started(0.5):
            op.say(t, "activate compliance controller")
            op.phase = "controller"
        elif op.phase == "controller" and op.idle():
            # 3-D compliance: the edge must rise from the table to the mold (and over the bar).
            op.say(t, "allow compliance x y z")
            op.phase = "compliant"
        elif op.phase == "compliant" and op.idle():
            op.plan.anchor = state.tcp_position.copy()
            self.steering.begin(op.plan.anchor)
            op.plan.start(t + cfg.reaction_s, op.plan.anchor,
                          speed=cfg.pull_speed_mps)
            self.steering.active = True
            op.phase = "transport"
        elif op.phase == "transport":
            self.steering.look_for_the_mark(t, state)


class Voice:
    """Stepwise voice: look, decide the next 10 cm step, say it, wait for the motion."""

    def __init__(self, op: Operator) -> None:
        self.op = op
        self.targets: list[Array] = []

    def move_hands(self, t: float, state: RobotState) -> None:
        """The hands follow the robot-led edge."""
        self.op.hands.follow_robot(state)

    def decide(self, t: float, state: RobotState) -> None:
        """Up first where the path lifts over the obstacle, then the largest error first."""
        op, cfg = self.op, self.op.cfg
        if op.phase == "start":
            self.targets = op.plan.waypoints(state.tcp_position.copy())[1:]
            op.phase, op.next_decision = "steps", t + 0.5
            return
        if op.phase != "steps" or t < op.next_decision or not op.decided(t):
            return
        while self.targets:
            target = self.targets[0]
            error = target - state.tcp_position + op.rng.normal(
                0.0, cfg.perception_noise_m, 3)
            final = len(self.targets) == 1
            deadband = cfg.correction_deadband_m if final else 0.05
            if not final and error[2] > deadband:
                command = voice_step(np.array([0.0, 0.0, error[2]]), cfg, deadband)
            else:
                command = voice_step(error, cfg, deadband)
            if command is not None:
                op.say(t, command)
                return
            self.targets.pop(0)
        op.phase = "done"


class Wrist:
    """Wrist tracking: the person moves the right wrist; the camera reports it."""

    def __init__(self, op: Operator) -> None:
        self.op = op
        self.wrist = _wrist(op)

    def move_hands(self, t: float, state: RobotState) -> None:
        """The right corner where the robot is to follow."""
        self.wrist.move_hands(t)

    def decide(self, t: float, state: RobotState) -> None:
        """Start following, carry, correct by eye, and end the tracking by voice."""
        op, cfg = self.op, self.op.cfg
        path = op.plan.path
        if op.phase in ("start", "controller", "following"):
            _start_following(op, t, state)
        elif op.phase == "transport" and path is not None and path.done(t):
            op.phase, op.next_decision = "correct", t + cfg.reaction_s
        elif op.phase == "correct" and t >= op.next_decision:
            if op.plan.correct(t, op.perceived_error(state)):
                # In place: end the tracking by voice, as in the paper (the robot then
                # holds where it is instead of following the hand's jitter).
                op.say(t, "stop following")
                op.phase = "done"
            op.next_decision = t + cfg.reaction_s + cfg.min_movement_s
        elif op.phase == "done" and not op.speaking:
            self.wrist.camera_on = False


class Predefined:
    """Predefined trajectory: the robot leads along the paper's path; the person follows."""

    def __init__(self, op: Operator) -> None:
        self.op = op

    def move_hands(self, t: float, state: RobotState) -> None:
        """The hands follow the robot-led edge."""
        self.op.hands.follow_robot(state)

    def decide(self, t: float, state: RobotState) -> None:
        """Say "approach" once."""
        op = self.op
        if op.phase == "start" and t >= op.started(0.5):
            op.say(t, "approach")
            op.phase = "led"


class Hybrid:
    """Hybrid: wrist tracking near the goal, voice adjustments, then hand guiding."""

    def __init__(self, op: Operator) -> None:
        self.op = op
        # Hand guiding at the end: as in compliance, the person, who held the far corners,
        # moves round to the gripper first.
        self.steering = _steering(op, op.cfg.reposition_s)
        self.wrist = _wrist(op)

    def move_hands(self, t: float, state: RobotState) -> None:
        """The wrist's hands, following the robot while adjusting by voice, then steering."""
        phase = self.op.phase
        if phase == "guiding":
            self.steering.steer(t, state)
        elif phase in ("voice", "guide_wait"):
            self.op.hands.follow_robot(state)
        else:
            self.wrist.move_hands(t)

    def decide(self, t: float, state: RobotState) -> None:
        """Follow the wrist until near, stop it, step by voice, then guide by hand."""
        op, cfg = self.op, self.op.cfg
        if op.phase in ("start", "controller", "following"):
            _start_following(op, t, state)
            return
        error = op.goal - state.tcp_position
        if op.phase == "transport":
            path = op.plan.path
            if np.linalg.norm(error) < cfg.hybrid_near_m or (
                    path is not None and path.done(t)):
                op.say(t, "stop following")
                self.wrist.camera_on = False
                op.phase = "voice"
            return
        if op.phase == "voice" and op.decided(t):
            command = voice_step(op.perceived_error(state), cfg, 0.03)
            if command is not None:
                op.say(t, command)
            else:
                op.say(t, "allow compliance x y z")
                op.phase = "guide_wait"
        elif op.phase == "guide_wait" and op.idle():
            op.plan.anchor = state.tcp_position.copy()
            self.steering.begin(op.plan.anchor)
            op.plan.start(t + cfg.reaction_s, op.plan.anchor, [op.plan.anchor, op.goal])
            op.phase = "guiding"


# The paper's methods (METHODS, in its order) and their strategies, in the same order.
STRATEGIES: dict[str, Callable[[Operator], Method]] = dict(
    zip(METHODS, (Compliance, Voice, Wrist, Predefined, Hybrid), strict=True))


def make_operator(method: str, cfg: OperatorConfig, cell: Workcell, node: ControllerNode,
                  goal: Array, rng: np.random.Generator, log: Log,
                  speech: SpeechDelivery | None = None) -> Operator:
    """The simulated person of a method (one of METHODS)."""
    return Operator(STRATEGIES[method], cfg, cell, node, goal, rng, log, speech)
