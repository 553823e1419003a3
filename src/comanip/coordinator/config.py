"""Configuration of the controller node, validated at construction."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from comanip.errors import ConfigError
from comanip.robot import fr3

# The paper's predefined trajectory (paper_system.md: APPROACH).
APPROACH_VIA = (0.22620, -0.37674, 0.27234)
APPROACH_VIA_QUAT = (0.75748, 0.65257, -0.00071, -0.01937)
APPROACH_GOAL = (0.64293, -0.06159, 0.15659)
APPROACH_GOAL_QUAT = (0.708063, 0.705085, 0.027606, -0.027178)
WRIST_QUAT = (0.69805102, 0.71550464, -0.0189247, 0.0204873)


def _positive(name: str, value: float) -> None:
    if not (np.isfinite(value) and value > 0):
        raise ConfigError(f"`{name}` must be > 0, got {value}")


@dataclass(frozen=True)
class NodeConfig:
    """Every number the controller node acts on; units in the names."""

    min_step_m: float = 0.001
    max_step_m: float = 0.5
    workspace_min_m: tuple[float, float, float] = (0.15, -0.75, 0.02)
    workspace_max_m: tuple[float, float, float] = (0.95, 0.75, 0.9)
    move_speed_mps: float = 0.2  # the paper's stepwise moves
    approach_speed_mps: float = 0.1  # the paper's predefined trajectory
    # The predefined path's intermediate points are passed, not placed on: within these, and
    # at rest, the next segment starts (the goal alone takes the controller's tolerances).
    # A taut ply can hold the arm off a via point for good: 10 mm and 0.038 rad, the joint
    # controller's spring against 14 N of sheet over the obstacle bar (seed 130 on an
    # AVX-512 machine, where the arithmetic differs in the last bits).
    approach_via_tolerance_m: float = 0.02
    approach_via_angle_tolerance_rad: float = 0.1
    move_timeout_s: float = 15.0  # the paper's Cartesian-move timeout
    speed_scales: tuple[float, ...] = (0.25, 0.5, 1.0)
    min_move_stiffness_level: float = 0.1  # a MOVE in compliance needs this much stiffness
    refuse_motion_while_gripper_moving: bool = True
    refuse_home_while_holding: bool = False
    home_q: tuple[float, ...] = tuple(fr3.HOME_Q)
    close_to_pick_q: tuple[float, ...] = tuple(fr3.CLOSE_TO_PICK_Q)
    approach_via_m: tuple[float, float, float] = APPROACH_VIA
    approach_via_quat_xyzw: tuple[float, float, float, float] = APPROACH_VIA_QUAT
    approach_goal_m: tuple[float, float, float] = APPROACH_GOAL
    approach_goal_quat_xyzw: tuple[float, float, float, float] = APPROACH_GOAL_QUAT
    # Obstacle to keep the ply clear of on APPROACH: box centre and full size [m], or None.
    obstacle_center_m: tuple[float, float, float] | None = None
    obstacle_size_m: tuple[float, float, float] | None = None
    obstacle_clearance_m: float = 0.12  # the ply hangs below the gripper: keep this above
    pick_lift_m: float = 0.1
    grasp_force_n: float = 20.0
    # Holding the ply, a voice OPEN is refused farther than this from the placement point
    # (APPROACH's goal); a typed command still opens anywhere.
    release_radius_m: float = 0.05
    # Wrist following (paper: offset sized to the ply, fixed orientation, 50 N/m).
    wrist_offset_m: tuple[float, float, float] = (0.85, 0.375, 0.0)
    wrist_min_z_m: float = 0.05
    wrist_quat_xyzw: tuple[float, float, float, float] = WRIST_QUAT
    wrist_stiffness_n_per_m: float = 50.0
    wrist_max_speed_mps: float = 0.5  # the reference never moves faster than this
    wrist_stale_s: float = 0.3  # older detections make the robot hold
    wrist_max_hand_speed_mps: float = 3.0  # faster apparent motion is a false detection
    wrist_jump_margin_m: float = 0.05  # plus detection noise
    wrist_reacquire_frames: int = 5  # consistent detections needed to accept a new track
    # Detections below this confidence, or marked lost by the tracker, are not followed (the
    # paper: keypoint confidence >= 0.9 from YOLO; the tracker's own score is filtered).
    wrist_min_confidence: float = 0.5
    wrist_filter_min_cutoff_hz: float = 1.0  # One Euro filter: jitter cutoff at rest
    wrist_filter_beta: float = 2.0  # ... and how fast the cutoff rises with speed [1/(m/s)]
    stiffness_filter: float = 0.9999  # reference filter parameter: ~0.1 s time constant
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.endswith(("_s", "_mps", "_n", "_n_per_m")) and isinstance(value, float):
                _positive(f.name, value)
        if not 0.0 < self.approach_via_tolerance_m <= 0.05:
            raise ConfigError(f"approach_via_tolerance_m must be in (0, 0.05] m, got "
                              f"{self.approach_via_tolerance_m}")
        if not 0.0 < self.approach_via_angle_tolerance_rad <= 0.3:
            raise ConfigError(f"approach_via_angle_tolerance_rad must be in (0, 0.3] rad, got "
                              f"{self.approach_via_angle_tolerance_rad}")
        if not 0 < self.min_step_m < self.max_step_m:
            raise ConfigError(
                f"`min_step_m` and `max_step_m` must satisfy 0 < min < max, got "
                f"{self.min_step_m}, {self.max_step_m}"
            )
        lo, hi = np.asarray(self.workspace_min_m), np.asarray(self.workspace_max_m)
        if lo.shape != (3,) or hi.shape != (3,) or np.any(lo >= hi):
            raise ConfigError(
                f"`workspace_min_m` must be below `workspace_max_m` on every axis, "
                f"got {self.workspace_min_m} and {self.workspace_max_m}"
            )
        if (
            not self.speed_scales
            or any(not 0 < s <= 1 for s in self.speed_scales)
            or list(self.speed_scales) != sorted(self.speed_scales)
        ):
            raise ConfigError(
                f"`speed_scales` must be increasing values in (0, 1], got {self.speed_scales}"
            )
        if (self.obstacle_center_m is None) != (self.obstacle_size_m is None):
            raise ConfigError("`obstacle_center_m` and `obstacle_size_m` go together")
        if not 0.0 < self.stiffness_filter <= 1.0:
            raise ConfigError(f"`stiffness_filter` must be in (0, 1], got {self.stiffness_filter}")
        if not 0.0 <= self.min_move_stiffness_level <= 1.0:
            raise ConfigError("`min_move_stiffness_level` must be in [0, 1]")
        if not 0.0 <= self.wrist_min_confidence <= 1.0:
            raise ConfigError(
                f"`wrist_min_confidence` must be in [0, 1], got {self.wrist_min_confidence}")
        if self.wrist_reacquire_frames < 1:
            raise ConfigError("`wrist_reacquire_frames` must be >= 1")

    def in_workspace(self, position: np.ndarray) -> bool:
        """True when a TCP position lies inside the workspace box."""
        return bool(
            np.all(position >= self.workspace_min_m) and np.all(position <= self.workspace_max_m)
        )
