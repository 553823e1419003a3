"""Steering a compliant robot through the taut ply, closed loop, and placing it by hand.

The person carries the edge along a planned path p(t) and watches where it really is (seen
a reaction time late): the hands aim ahead of the plan by what the edge lags, so the sheet
pulls it towards where it should be. A pull cannot bring the edge back towards the robot:
then the person pushes the edge gently with a hand.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import NDArray

from comanip.experiments.operator.config import OperatorConfig
from comanip.experiments.operator.hands import Hands
from comanip.experiments.operator.plan import EdgePlan
from comanip.robot.backend import RobotState

if TYPE_CHECKING:
    from comanip.coordinator.node import ControllerNode
    from comanip.sim.backend import SimRobot

Array = NDArray[np.float64]


class Steering:
    """The delayed view of the edge, the steering pull, and the hand that places the edge."""

    def __init__(self, cfg: OperatorConfig, hands: Hands, plan: EdgePlan, node: ControllerNode,
                 rng: np.random.Generator, decision_period_s: float,
                 reposition_s: float = 0.0) -> None:
        self.cfg, self.hands, self.plan, self.rng = cfg, hands, plan, rng
        self.goal = plan.goal
        self.decision_period_s = decision_period_s
        self._seen: list[Array] = []  # TCP as seen, at the decision rate, oldest first
        self.lagging = np.zeros(3)  # where the person sees the edge now
        self.active = False  # steering (else the hands carry as planned)
        self.can_guide = True  # may the person reach the gripper to place the edge by hand?
        self.reposition_s = reposition_s  # time to get a hand to the gripper edge
        self._guide_from: float | None = None
        self._aim = self.goal.copy()
        self._next_look = 0.0
        self._effort = np.zeros(3)
        self._pushing = False  # a hand on the gripper (placing by hand)
        # The hand that pushes acts on the simulated arm (SimRobot.push), typed once here.
        self._arm = cast("SimRobot", node.loop.backend)

    def look(self, state: RobotState) -> None:
        """On each decision tick, before the rest: the edge as the person sees it."""
        self._seen.append(state.tcp_position.copy())
        del self._seen[:-200]
        self.lagging = self.seen_tcp(state)

    def seen_tcp(self, state: RobotState) -> Array:
        """The gripper edge as the person sees it: a reaction time ago."""
        delay = max(1, round(self.cfg.reaction_s / self.decision_period_s))
        return self._seen[-delay] if len(self._seen) >= delay else state.tcp_position

    def begin(self, edge: Array) -> None:
        """Steering starts from the edge where it is now."""
        self.lagging = edge.copy()

    def steer(self, t: float, state: RobotState) -> None:
        """Every hand period: aim the hands so that the sheet pulls the edge onto the plan."""
        path = self.plan.path
        if path is None:
            return
        hands, cfg = self.hands, self.cfg
        if hands.pull_force > cfg.max_pull_n:
            path.t0 += hands.dt  # ease off: pause the movement
        self.plan.anchor = anchor = path.at(t)
        lag = anchor - self.lagging
        norm = float(np.linalg.norm(lag))
        if norm > cfg.max_aim_offset_m:
            lag *= cfg.max_aim_offset_m / norm
        aim = anchor + cfg.steering_gain * lag
        reach = hands.pull_reach()
        near = float(np.linalg.norm(self.goal - state.tcp_position)) < cfg.guide_radius_m
        if self.can_guide and near and path.done(t) and self._guide_from is None:
            self._guide_from = t + self.reposition_s
        if self._guide_from is not None and t >= self._guide_from:
            self._place_by_hand(anchor, state)
            return
        hands.set(*hands.holding(aim, reach, hands.lift_for(aim)))
        if self._pushing:
            self._arm.push(np.zeros(3))
            self._pushing = False

    def _place_by_hand(self, anchor: Array, state: RobotState) -> None:
        """Close to the mark, the person takes the ply's edge by the gripper and places it
        by hand: the arm's spring and damping on the edge, gently limited. The far corners
        are held without pulling."""
        hands, cfg = self.hands, self.cfg
        hands.set(*hands.holding(anchor, hands.ply_length_m, hands.lift_for(anchor)))
        velocity = state.jacobian[:3] @ state.dq
        error = self._aim - state.tcp_position
        dt = hands.dt
        if np.linalg.norm(error) > cfg.correction_deadband_m / 2:
            # If the edge does not come, the person pushes harder (and lets go of it once it
            # is in place): an integral term, limited with the total force.
            self._effort += cfg.push_build_up_n_per_m_s * error * dt
        else:
            self._effort *= math.exp(-dt / 0.2)  # let go over 0.2 s, at any hand rate
        force = hands.arm_stiffness * error + self._effort - hands.arm_damping * velocity
        norm = float(np.linalg.norm(force))
        if norm > cfg.max_push_n:
            force *= cfg.max_push_n / norm
            self._effort *= min(1.0, cfg.max_push_n / max(
                float(np.linalg.norm(self._effort)), 1e-9))
        self._arm.push(force)
        self._pushing = True

    def look_for_the_mark(self, t: float, state: RobotState) -> None:
        """Each look while placing: where the person believes the mark is (noisy). An edge
        that looks in place (within the correction deadband) is held where it is: the
        person stops pushing instead of chasing each glance's error."""
        if t < self._next_look:
            return
        self._next_look = t + self.cfg.reaction_s
        seen = self.goal + self.rng.normal(0.0, self.cfg.perception_noise_m, 3)
        if np.linalg.norm(seen - state.tcp_position) < self.cfg.correction_deadband_m:
            self._aim = state.tcp_position.copy()
        else:
            self._aim = seen
