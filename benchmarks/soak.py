"""The hour-long soak: 360 ten-second episodes (one hour simulated) of random commands and
random faults on the robot-only world, drawn by hypothesis with a fixed seed; every limit
checked on every tick (see comanip.experiments.soak), every intervention counted.

    .venv/bin/python benchmarks/soak.py [--episodes 360] [--seconds 10] [--out results/soak]

Prints the totals and writes soak.json to --out. Needs the dev extra (hypothesis).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, seed, settings

from comanip.experiments.soak import Episode, episodes, merge_counts


def main() -> None:
    """Run the soak and print what it found."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=360)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--out", default="results/soak")
    args = ap.parse_args()
    totals: dict[str, Any] = {"episodes": 0, "sim_s": 0.0, "wall_s": 0.0, "violations": [],
                              "counts": {}, "faults": 0, "commands": 0,
                              "peak_speed_ratio": 0.0, "peak_torque_ratio": 0.0,
                              "peak_torque_step_nm": 0.0, "peak_joint_speed_ratio": 0.0,
                              "min_joint_margin_rad": float("inf"), "max_box_depth_m": 0.0}

    @seed(20261201)
    @settings(max_examples=args.episodes, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(episodes(args.seconds))
    def soak(episode: tuple[list[tuple[float, str]], list[tuple[float, str, float]]]) -> None:
        commands, faults = episode
        r = Episode(commands, faults, seed=totals["episodes"]).run(args.seconds)
        totals["episodes"] += 1
        totals["commands"] += len(commands)
        totals["faults"] += len(faults)
        totals["sim_s"] += r.sim_s
        totals["wall_s"] += r.wall_s
        totals["violations"] += r.violations
        merge_counts(totals["counts"], r.counts)
        for key in ("peak_speed_ratio", "peak_torque_ratio", "peak_torque_step_nm",
                    "peak_joint_speed_ratio", "max_box_depth_m"):
            totals[key] = max(totals[key], getattr(r, key))
        totals["min_joint_margin_rad"] = min(totals["min_joint_margin_rad"],
                                             r.min_joint_margin_rad)
        if totals["episodes"] % 30 == 0:
            print(f"{totals['episodes']} episodes, {totals['sim_s']:.0f} s simulated, "
                  f"{len(totals['violations'])} violations", flush=True)

    wall0 = time.perf_counter()
    soak()
    totals["total_wall_s"] = time.perf_counter() - wall0
    totals["counts"] = dict(sorted(totals["counts"].items()))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "soak.json").write_text(json.dumps(totals, indent=1))
    print(json.dumps({k: v for k, v in totals.items() if k != "violations"}, indent=1))
    print(f"violations: {len(totals['violations'])}", *totals["violations"][:20], sep="\n  ")


if __name__ == "__main__":
    main()
