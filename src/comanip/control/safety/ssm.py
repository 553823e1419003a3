"""Speed and separation monitoring after ISO/TS 15066 5.5.4.2.3.

The protective separation distance at robot speed v_r is

    S_p(v_r) = v_h (T_r + T_s) + v_r T_r + S_s + C + Z_d + Z_r,    S_s = v_r T_s / 2

(human travel while the robot reacts and stops, robot travel while it reacts, its
stopping distance for a linear deceleration, intrusion distance and the position
uncertainties of sensor and robot). Solved for v_r it gives the largest speed allowed at
a measured separation S. People are vertical cylinders: S is the horizontal distance from
the tracked body point to the arm, taken as the segment from the base to the TCP.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from comanip.control.safety.config import SpeedSeparation
from comanip.core.messages import PersonTrack


def static_separation_m(cfg: SpeedSeparation) -> float:
    """S_p at robot standstill [m]: the distance inside which the robot must not move."""
    return (cfg.human_speed_mps * (cfg.reaction_time_s + cfg.stopping_time_s)
            + cfg.intrusion_m + cfg.sensor_uncertainty_m + cfg.robot_uncertainty_m)


def protective_separation_m(robot_speed_mps: float, cfg: SpeedSeparation) -> float:
    """ISO/TS 15066 protective separation distance S_p [m] at a robot speed [m/s]."""
    v = max(robot_speed_mps, 0.0)
    return static_separation_m(cfg) + v * cfg.reaction_time_s + 0.5 * v * cfg.stopping_time_s


def allowed_speed_mps(separation_m: float, cfg: SpeedSeparation) -> float:
    """Largest robot speed [m/s] whose S_p fits in the separation (0 when too close)."""
    per_speed = cfg.reaction_time_s + 0.5 * cfg.stopping_time_s
    return max(0.0, (separation_m - static_separation_m(cfg)) / per_speed)


def arm_distance_m(px: float, py: float, tcp_x: float, tcp_y: float) -> float:
    """Horizontal distance [m] from a point to the segment base (origin) -> TCP."""
    length2 = tcp_x * tcp_x + tcp_y * tcp_y
    u = 0.0 if length2 <= 0.0 else min(1.0, max(0.0, (px * tcp_x + py * tcp_y) / length2))
    return math.hypot(px - u * tcp_x, py - u * tcp_y)


@dataclass
class _Track:
    stamp: float
    x: float
    y: float
    is_operator: bool


class SpeedSeparationMonitor:
    """Keeps the latest position of every tracked person; gives the allowed robot speed."""

    def __init__(self, cfg: SpeedSeparation) -> None:
        self.cfg = cfg
        self.tracks: dict[int, _Track] = {}
        self.separation_m = math.inf  # to the closest person who counts, last update
        self.closest_id: int | None = None
        self.min_separation_m = math.inf  # over the whole run, people who count only

    def on_track(self, track: PersonTrack) -> None:
        """Take a track update (any rate); non-finite positions are ignored."""
        x, y = float(track.position[0]), float(track.position[1])
        if math.isfinite(x) and math.isfinite(y):
            self.tracks[track.track_id] = _Track(track.stamp, x, y, track.is_operator)

    def update(self, t: float, tcp_x: float, tcp_y: float, hand_guided: bool) -> float:
        """Allowed TCP speed [m/s] now (inf with nobody who counts in view).

        The operator counts only when closer than `operator_min_separation_m` outside hand
        guiding (in hand guiding they touch the robot on purpose: ISO 10218-1 5.10.3).
        Tracks older than `track_timeout_s` are dropped.
        """
        cfg = self.cfg
        closest, closest_id = math.inf, None
        stale: list[int] = []
        for track_id, tr in self.tracks.items():
            if t - tr.stamp > cfg.track_timeout_s:
                stale.append(track_id)
                continue
            s = arm_distance_m(tr.x, tr.y, tcp_x, tcp_y)
            if tr.is_operator and (hand_guided or s >= cfg.operator_min_separation_m):
                continue
            if s < closest:
                closest, closest_id = s, track_id
        for track_id in stale:
            del self.tracks[track_id]
        self.separation_m, self.closest_id = closest, closest_id
        self.min_separation_m = min(self.min_separation_m, closest)
        return math.inf if closest_id is None else allowed_speed_mps(closest, cfg)
