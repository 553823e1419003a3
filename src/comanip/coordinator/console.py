"""`comanip console`: talk to the controller node on the simulated FR3 by typing.

Interactive: each line is what you would say; the replies and the robot's pose follow.
`--script FILE` runs lines of "TIME_S COMMAND TEXT" on the simulated clock and prints a
JSON summary (final TCP pose, mode, every reply), so a session can be scripted and tested.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from comanip.errors import ComanipError


class ScriptError(ComanipError):
    """A console script line that is not "TIME_S COMMAND TEXT"."""


def parse_script(text: str) -> list[tuple[float, str]]:
    """Lines "TIME_S COMMAND TEXT" (blank lines and # comments skipped), sorted by time."""
    entries = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        head, _, command = line.partition(" ")
        try:
            t = float(head)
        except ValueError:
            raise ScriptError(
                f"line {number}: expected 'TIME_S COMMAND TEXT', got {raw!r}"
            ) from None
        if not t >= 0.0 or not command.strip():
            raise ScriptError(f"line {number}: time must be >= 0 s and a command must follow")
        entries.append((t, command.strip()))
    return sorted(entries, key=lambda e: e[0])


def _session():
    from comanip.control.loop import ControlLoop
    from comanip.coordinator.node import ControllerNode
    from comanip.sim.backend import SimRobot
    from comanip.sim.world import build_robot_world

    loop = ControlLoop(SimRobot(build_robot_world()))
    return loop, ControllerNode(loop)


def session_summary(loop: Any, node: Any) -> dict[str, Any]:
    """Final TCP pose, mode and every reply of a session (the JSON of --script)."""
    state = loop.state
    return {
        "sim_s": round(loop.time, 4),
        "final_tcp": {
            "position": [round(float(x), 6) for x in state.tcp_position],
            "orientation_xyzw": [round(float(x), 6) for x in state.tcp_orientation_xyzw],
        },
        "mode": {
            "controller": node.manager.active,
            "wrist_following": node.wrist_following,
            "listening": node.listening,
            "speed_scale": node.speed_scale,
            "stiffness": [round(float(k), 3) for k in node.manager.impedance.stiffness_target],
        },
        "replies": [r.to_json() for r in node.replies],
    }


def run_script(entries: list[tuple[float, str]], settle_s: float = 60.0) -> dict[str, Any]:
    """Run a script on the simulated robot; returns the summary."""
    loop, node = _session()
    for t, text in entries:
        loop.run_until(lambda t=t: loop.time >= t - 1e-9, max(0.0, t - loop.time) + 1e-3)
        node.submit(text)
    loop.run_until(lambda: not node.busy, settle_s)
    loop.run_for(0.2)
    return session_summary(loop, node)


def _interactive() -> int:
    loop, node = _session()
    print("comanip console: type what you would say ('quit' to leave). Robot: simulated FR3.")
    seen = 0
    while True:
        try:
            line = input("comanip> ").strip()
        except EOFError:
            print()
            return 0
        if line in {"quit", "exit"}:
            return 0
        if not line:
            continue
        node.submit(line)
        loop.run_until(lambda: not node.busy, 60.0)
        for reply in node.replies[seen:]:
            print(f"  [{reply.t:7.2f} s] robot ({reply.kind.value}): {reply.text}")
        seen = len(node.replies)
        p = loop.state.tcp_position
        print(
            f"  tcp ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m, {node.manager.active} controller"
            + (", following your hand" if node.wrist_following else "")
        )


def _console(args: argparse.Namespace) -> int:
    if args.script is None:
        return _interactive()
    path = Path(args.script)
    try:
        entries = parse_script(path.read_text())
    except OSError as exc:
        print(json.dumps({"error": f"cannot read {path}: {exc.strerror}"}))
        return 2
    except ScriptError as exc:
        print(json.dumps({"error": str(exc)}))
        return 2
    print(json.dumps(run_script(entries)))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `console`."""
    p = subparsers.add_parser("console", help="type commands to the controller node (sim)")
    p.add_argument("--script", metavar="FILE", help='lines of "TIME_S COMMAND TEXT"; prints JSON')
    p.set_defaults(func=_console)
