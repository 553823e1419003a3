"""The person's hands on the ply's far corners: where they aim them, what they feel.

The hands are the workcell's mocap bodies, aimed at most at a brisk arm speed; the corners
hang below them on the workcell's arm springs, so a pull on the ply moves them as it would
a person's hands. What the person holds (the ply's size, the arms' spring and damping) is
read off the workcell, the one place it is defined.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from comanip.coordinator.node import ControllerNode
from comanip.errors import ConfigError
from comanip.experiments.operator.config import OperatorConfig
from comanip.robot.backend import RobotState
from comanip.sim.workcell.runtime import Workcell

Array = NDArray[np.float64]


def hand_period(cfg: OperatorConfig, tick_s: float, ply_substeps: int) -> tuple[int, float]:
    """The hands' period in control ticks and in seconds: `cfg.hand_rate_hz`, or the ply
    world's rate where that is slower (between its steps nothing the hands do is felt)."""
    every = round(1.0 / (cfg.hand_rate_hz * tick_s))
    if every < 1 or abs(every * tick_s * cfg.hand_rate_hz - 1.0) > 1e-6:
        raise ConfigError(
            f"operator.hand_rate_hz: {cfg.hand_rate_hz:g} Hz must be the control rate "
            f"({1.0 / tick_s:g} Hz) divided by a whole number")
    every = -(-every // ply_substeps) * ply_substeps  # whole ply steps
    return every, every * tick_s


class Hands:
    """Both hands: aiming, carrying geometry, the edge's yaw and the pull they feel."""

    def __init__(self, cfg: OperatorConfig, cell: Workcell, node: ControllerNode) -> None:
        self.cfg, self.cell = cfg, cell
        self.cell_cfg = cell.cfg
        self._aimed = cell.hand_positions()
        self._edge_yaw0: float | None = None
        self._yaw = 0.0
        # The hands act at the person's own rate, whatever the physics' rates: one world
        # at 1 kHz and the co-simulation's 2 ms ply then see the same person. Each hand
        # period spans whole ply steps, since between them nothing the hands do is felt.
        self.every, self.dt = hand_period(cfg, node.loop.backend.dt,
                                          cell.cfg.physics.ply_substeps)
        self._felt = 0
        # What the hands feel, read after each physics step: between mj_step1 and mj_step2
        # (where the person's tick runs) the constraint forces are not yet solved for this
        # step.
        self._force = np.zeros(3)
        node.loop.observers.append(self._feel)

    # --- what the person holds -----------------------------------------------------------
    @property
    def ply_length_m(self) -> float:
        """Gripper edge to far edge [m]."""
        return float(self.cell_cfg.ply.length)

    @property
    def ply_width_m(self) -> float:
        """Along the gripped edge [m]."""
        return float(self.cell_cfg.ply.width)

    @property
    def arm_stiffness(self) -> float:
        """The person's arm spring [N/m] (the workcell's hands)."""
        return float(self.cell_cfg.hands.stiffness)

    @property
    def arm_damping(self) -> float:
        """The person's arm damping [N s/m] (the workcell's hands)."""
        return float(self.cell_cfg.hands.damping)

    # --- aiming and feeling --------------------------------------------------------------
    @property
    def aimed(self) -> Array:
        """Where the (left, right) hands are aimed now (2, 3) [m]."""
        return self._aimed

    def set(self, left: Array, right: Array, *, limit: bool = True) -> None:
        """Aim the hands (mocap); the hands follow on the workcell's arm springs, so a pull
        on the ply moves them as it would a person's hands."""
        # A hand does not teleport: the aim moves at most at a brisk arm speed (`limit`
        # False: placed, before the trial).
        step = self.cfg.hand_max_speed_mps * self.dt if limit else math.inf
        for i, target in enumerate((left, right)):
            delta = target - self._aimed[i]
            norm = float(np.linalg.norm(delta))
            self._aimed[i] = self._aimed[i] + (delta if norm <= step else delta * (step / norm))
        self.cell.set_hand_positions(self._aimed[0], self._aimed[1])

    @property
    def pull_force(self) -> float:
        """Norm of the force the ply puts on the person's hands [N]."""
        return float(np.linalg.norm(self._force))

    def _feel(self, state: RobotState, command: object) -> None:
        if self._felt % self.every == 0:
            self._force = self.cell.hand_forces().sum(axis=0)
        self._felt += 1

    def edge_yaw(self, state: RobotState | None = None) -> float:
        """Yaw [rad] of the gripped edge relative to its start: a person keeps the sheet
        square to the edge the robot holds, so the hands turn with the gripper. Read off
        the gripper (the TCP's x axis runs along the edge), not off the sheet, which the
        person's own hands twist."""
        if state is not None:
            x, y, z, w = state.tcp_orientation_xyzw
            self._yaw = math.atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))
            if self._edge_yaw0 is None:
                self._edge_yaw0 = self._yaw
        if self._edge_yaw0 is None:
            return 0.0
        return (self._yaw - self._edge_yaw0 + math.pi) % (2 * math.pi) - math.pi

    # --- how the person holds the sheet --------------------------------------------------
    def holding(self, edge: Array, reach: float, lift: float) -> tuple[Array, Array]:
        """Hand positions holding the far corners when the gripper edge is at `edge`."""
        horizontal = math.sqrt(max(reach**2 - lift**2, 0.0))
        half = self.ply_width_m / 2
        yaw = self.edge_yaw()
        c, s = math.cos(yaw), math.sin(yaw)
        forward = np.array([c * horizontal, s * horizontal, lift])
        side = np.array([-s * half, c * half, 0.0])
        return edge + forward - side, edge + forward + side

    def lift_for(self, edge: Array) -> float:
        """How high above the edge the person holds the far corners: a little, and at
        least high enough to carry the sheet over the mold before laying it down."""
        return max(self.cfg.carry_lift_m, self.cfg.carry_min_height_m - float(edge[2]))

    def carry_reach(self) -> float:
        """Distance between gripper edge and hands when carrying without pulling."""
        return self.ply_length_m - self.cfg.carry_slack_m

    def pull_reach(self) -> float:
        """Where the person aims the hands when pulling: beyond the ply's length by what
        their arm stiffness turns into the intended pull."""
        return self.ply_length_m + self.cfg.pull_force_n / self.arm_stiffness

    def take_up(self, state: RobotState) -> None:
        """Before the trial: take hold of the far corners where the flat sheet puts them
        (at its rest length from the gripper edge); the carrying slack comes with the
        first movement, at the hands' speed."""
        self.edge_yaw(state)
        self.set(*self.holding(state.tcp_position, self.ply_length_m, 0.0), limit=False)

    def carry(self, edge: Array) -> None:
        """Carry the sheet with its gripper edge at `edge`."""
        self.set(*self.holding(edge, self.carry_reach(), self.lift_for(edge)))

    def follow_robot(self, state: RobotState) -> None:
        """Follow a robot-led edge, carrying the sheet, with a human lag."""
        left, right = self.holding(state.tcp_position, self.carry_reach(),
                                   self.lift_for(state.tcp_position))
        a = -math.expm1(-self.dt / self.cfg.follow_time_constant_s)  # exact for any period
        self.set(self._aimed[0] + a * (left - self._aimed[0]),
                 self._aimed[1] + a * (right - self._aimed[1]))
