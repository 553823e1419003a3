"""Per-hop latency of the Zenoh transport between two processes on loopback, with percentiles.

Hops, each measured one way with the host's monotonic clock (shared by both processes),
from before `publish()` (encoding included) to the subscriber's callback (decoding and
the queue to the node's thread included):

  state     control -> coordinator     RobotStateSample (one a tick)
  setpoint  coordinator -> control     ControllerSetpoint (one a tick), answering a state
  command   perception -> coordinator  CommandRequest
  reply     coordinator -> perception  Reply, answering a command

plus the codec alone (encode + decode, in process) and the in-process LocalBus. Then a
real lockstep session (three `comanip node` processes, simulated clock) reports its tick
rate. Each hop is sent --count times, one at a time (the next after the answer).

    .venv/bin/python benchmarks/transport.py [--count 2000] [--no-session]

Measured (eclipse-zenoh 1.10.2, loopback, 2-core x86 VM with a load average of 3-4 from
other work, so every figure is a few times a quiet machine's), microseconds:

                                            p50      p90      p99       max
  codec RobotStateSample (626 B)           43.9     45.9     67.5    4179.2
  codec ControllerSetpoint (538 B)         54.9     57.1     75.2     147.2
  codec WristPose (83 B)                   19.0     19.4     35.4      98.6
  codec CommandRequest (64 B)              16.0     16.4     29.6     121.0
  LocalBus publish->callback                0.4      0.4      0.5       4.6
  state (control->coord)                  231.6    253.9    286.8     631.4
  setpoint (coord->control)               284.8    321.5    364.1     756.2
  command (percep->coord)                 175.9    201.6    245.1    2952.9
  reply (coord->percep)                   214.4    240.3    277.6    2121.3
  lockstep session: 2201 ticks in 2.81 s wall = 784 ticks/s (0.78x real time)

So the simulated-clock lockstep runs at about real time on this machine (one round trip
and both sides' work a tick); in wall-clock mode the control process never waits.
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from comanip.core import topics
from comanip.core.bus import LocalBus
from comanip.core.messages import (
    CommandRequest,
    ControllerSetpoint,
    Reply,
    ReplyKind,
    RobotStateSample,
    WristPose,
)
from comanip.transport import codec
from comanip.transport.config import TransportConfig
from comanip.transport.zenoh_bus import ZenohBus

now = time.monotonic


def percentiles(name: str, us: list[float]) -> str:
    """One row: p50, p90, p99, max [us]."""
    a = np.array(us)
    p50, p90, p99 = np.percentile(a, [50, 90, 99])
    return f"  {name:<34} {p50:8.1f} {p90:8.1f} {p99:8.1f} {a.max():9.1f}   (n={a.size})"


def echo(port: int) -> None:
    """The far process: answer each state with a setpoint and each command with a reply,
    stamping when it received them."""
    bus = ZenohBus(TransportConfig(connect=(f"tcp/127.0.0.1:{port}",)), "coordinator")
    done = []

    def on_state(s: RobotStateSample) -> None:
        bus.publish(topics.SETPOINT, ControllerSetpoint(s.seq, now(), "compliance"))

    def on_command(c: CommandRequest) -> None:
        if c.text == "quit":
            done.append(True)
        bus.publish(topics.REPLIES, Reply(now(), c.text, ReplyKind.INFO))

    bus.subscribe(topics.ROBOT_STATE, on_state)
    bus.subscribe(topics.COMMANDS, on_command)
    bus.announce()
    while not done:
        bus.spin(0.1)
    time.sleep(0.2)
    bus.close()


def hops(count: int) -> list[str]:
    """State/setpoint and command/reply round trips against an echo process."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    bus = ZenohBus(TransportConfig(listen=(f"tcp/127.0.0.1:{port}",)), "control")
    far = subprocess.Popen([sys.executable, __file__, "--echo", str(port)])
    got: list[tuple[float, object]] = []
    bus.subscribe(topics.SETPOINT, lambda m: got.append((now(), m)))
    bus.subscribe(topics.REPLIES, lambda m: got.append((now(), m)))
    rng = np.random.default_rng(0)
    state = RobotStateSample(0, 0.0, 0.001, rng.normal(size=7), rng.normal(size=7),
                             rng.normal(size=3), np.array([0, 0, 0, 1.0]), rng.normal(size=(6, 7)))
    rows = {"state": [], "setpoint": [], "command": [], "reply": []}

    def round_trip(send: object, topic: object) -> tuple[float, float, float] | None:
        got.clear()
        sent = now()
        bus.publish(topic, send)  # type: ignore[arg-type]
        if not bus.wait_until(lambda: bool(got), 2.0, poll_s=0.5):
            return None
        back, answer = got[0]
        return sent, answer.t, back  # type: ignore[attr-defined]

    # Warm up until the echo process answers (it starts and connects first).
    while round_trip(CommandRequest(0.0, "warm up"), topics.COMMANDS) is None:
        pass
    for i in range(count):
        r = round_trip(RobotStateSample(**{**state.__dict__, "seq": i}), topics.ROBOT_STATE)
        if r is not None:
            rows["state"].append((r[1] - r[0]) * 1e6)
            rows["setpoint"].append((r[2] - r[1]) * 1e6)
        r = round_trip(CommandRequest(now(), "move forward"), topics.COMMANDS)
        if r is not None:
            rows["command"].append((r[1] - r[0]) * 1e6)
            rows["reply"].append((r[2] - r[1]) * 1e6)
    bus.publish(topics.COMMANDS, CommandRequest(0.0, "quit"))
    far.wait(10)
    bus.close()
    names = {"state": "state (control->coord)", "setpoint": "setpoint (coord->control)",
             "command": "command (percep->coord)", "reply": "reply (coord->percep)"}
    return [percentiles(names[k], v) for k, v in rows.items()]


def codec_and_local(count: int) -> list[str]:
    """Encode+decode of each message, and LocalBus publish -> callback."""
    rng = np.random.default_rng(1)
    messages = {
        "codec RobotStateSample": RobotStateSample(
            1, 0.1, 0.001, rng.normal(size=7), rng.normal(size=7), rng.normal(size=3),
            np.array([0, 0, 0, 1.0]), rng.normal(size=(6, 7))),
        "codec ControllerSetpoint": ControllerSetpoint(1, 0.1, "compliance"),
        "codec WristPose": WristPose(0.1, rng.normal(size=3)),
        "codec CommandRequest": CommandRequest(0.1, "move forward"),
    }
    rows = []
    for name, message in messages.items():
        us = []
        for _ in range(count):
            t0 = time.perf_counter()
            codec.decode(type(message), codec.encode(message))
            us.append((time.perf_counter() - t0) * 1e6)
        size = len(codec.encode(message))
        rows.append(percentiles(f"{name} ({size} B)", us))
    bus, hits = LocalBus(), []
    bus.subscribe(topics.WRIST_POSE, lambda m: hits.append(time.perf_counter()))
    pose = messages["codec WristPose"]
    us = []
    for _ in range(count):
        t0 = time.perf_counter()
        bus.publish(topics.WRIST_POSE, pose)  # type: ignore[arg-type]
        us.append((hits[-1] - t0) * 1e6)
    rows.append(percentiles("LocalBus publish->callback", us))
    return rows


def session() -> str:
    """Tick rate of a lockstep three-process session on loopback."""
    script = Path(tempfile.mkdtemp()) / "script.txt"
    script.write_text("0 move forward\n0.1 move left 10 cm\n2 activate compliance controller\n")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ep = f"tcp/127.0.0.1:{port}"
    cli = [sys.executable, "-m", "comanip.cli", "node"]
    procs = [
        subprocess.Popen([*cli, "control", "--listen", ep], stdout=subprocess.DEVNULL),
        subprocess.Popen([*cli, "perception", "--connect", ep, "--script", str(script)],
                         stdout=subprocess.DEVNULL),
    ]
    out = subprocess.run([*cli, "coordinator", "--connect", ep, "--sync", "perception",
                          "--until-idle"], capture_output=True, text=True, timeout=300).stdout
    for p in procs:
        p.wait(30)
    timing = next(json.loads(line)["timing"] for line in out.splitlines() if '"timing"' in line)
    return (f"  lockstep session: {timing['ticks']} ticks in {timing['wall_s']:.2f} s wall = "
            f"{timing['tick_rate_hz']:.0f} ticks/s ({timing['tick_rate_hz'] / 1000:.2f}x real "
            f"time), {timing['tick_us']:.0f} us a tick (state out, setpoint back, both laws)")


def main() -> None:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--count", type=int, default=2000)
    p.add_argument("--no-session", action="store_true")
    p.add_argument("--echo", type=int, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.echo:
        echo(args.echo)
        return
    print(f"{'':36} {'p50':>8} {'p90':>8} {'p99':>8} {'max':>9}   microseconds")
    for row in codec_and_local(args.count):
        print(row)
    for row in hops(args.count):
        print(row)
    if not args.no_session:
        print(session())


if __name__ == "__main__":
    main()
