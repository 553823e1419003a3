"""Perception, coordinator and control as three processes on loopback (Zenoh), against one."""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from tests.conftest import require
from tests.nodes.node_process import NodeProcess

from comanip.coordinator.script import parse_script
from comanip.core import topics
from comanip.core.messages import ClockAck, ClockTick, CommandRequest
from comanip.nodes.perception import PerceptionNode
from comanip.sim.session import run_script
from comanip.transport.config import TransportConfig
from comanip.transport.zenoh_bus import ZenohBus

require("zenoh", extra="transport")

HOME_X = 0.30782  # the TCP's x at the home configuration [m]
SCRIPT = """\
0 move forward
0.1 move left 10 cm
1.8 close the gripper
2.0 activate compliance controller
2.2 allow compliance only in z
2.4 end hand guiding
"""


@contextmanager
def nodes(script: str, tmp_path: Path, port: int) -> Iterator[dict[str, NodeProcess]]:
    """control, coordinator (synced to perception, until idle) and perception running a script."""
    path = tmp_path / "script.txt"
    path.write_text(script)
    started = {
        "control": NodeProcess("control", port),
        "coordinator": NodeProcess("coordinator", port, "--sync", "perception", "--until-idle"),
        "perception": NodeProcess("perception", port, "--script", str(path)),
    }
    try:
        yield started
    finally:
        for node in started.values():
            node.close()


def test_three_processes_equal_one(tmp_path: Path, port: int) -> None:
    with nodes(SCRIPT, tmp_path, port) as n:
        out = n["coordinator"].finish()
        control = n["control"].finish()
        heard = n["perception"].finish()
        assert n["coordinator"].proc.returncode == 0, n["coordinator"].stderr()
    summary = out[-1]["summary"]
    alone = run_script(parse_script(SCRIPT))
    assert summary["replies"] == alone["replies"]  # same words, kinds and times
    assert [r["text"] for r in alone["replies"]][:2] == [
        "moving forward ten centimeters", "moved forward ten centimeters"]
    # The same final TCP to 1e-6 m (the summary's rounding; measured: identical digits).
    for key in ("position", "orientation_xyzw"):
        far, near = summary["final_tcp"][key], alone["final_tcp"][key]
        assert max(abs(a - b) for a, b in zip(far, near, strict=True)) < 1e-6, key
    assert summary["mode"] == alone["mode"] and summary["sim_s"] == alone["sim_s"]
    assert [r for r in out if "reply" in r] == [{"reply": r} for r in alone["replies"]]
    assert control[-1]["exit"]["shutdown"] == "coordinator finished"
    assert control[-1]["exit"]["holding"] is None
    assert n["perception"].proc.returncode == 0 and heard == []
    assert any("moved left ten centimeters" in line for line in n["perception"].lines)


class OvertakenPerception(PerceptionNode):
    """Acknowledges a tick first and sends its commands 50 ms later: the ack overtakes them."""

    def _on_tick(self, tick: ClockTick) -> None:
        due = [e for e in self.pending if e[0] < tick.t + tick.period - 1e-9]
        self.pending = self.pending[len(due):]
        ack = ClockAck(tick.t, self.name, done=not self.pending, sent=self.sent + len(due))
        self.bus.publish(topics.CLOCK_ACK, ack)
        if due:
            time.sleep(0.05)
        for t, text in due:
            self._publish(CommandRequest(t, text=text))


def test_clock_waits_for_inputs_an_ack_overtook(tmp_path: Path, port: int) -> None:
    script = "0 move forward\n1.5 close the gripper\n"
    control = NodeProcess("control", port)
    coordinator = NodeProcess("coordinator", port, "--sync", "perception", "--until-idle")
    bus = ZenohBus(TransportConfig(connect=(f"tcp/127.0.0.1:{port}",)), "perception")
    try:
        perception = OvertakenPerception(bus, parse_script(script))
        assert perception.run() == 0
        out = coordinator.finish()
        control.finish()
    finally:
        bus.close()
        for node in (control, coordinator):
            node.close()
    alone = run_script(parse_script(script))
    assert out[-1]["summary"]["replies"] == alone["replies"]
    closing = next(r for r in alone["replies"] if r["text"] == "closing the gripper")
    assert closing["t"] == 1.5  # at its stamp, not a sync period later


def test_lost_perception_stops_and_holds(tmp_path: Path, port: int) -> None:
    with nodes("0 move forward 30 cm\n30 move up\n", tmp_path, port) as n:
        n["coordinator"].read_until("moving forward thirty centimeters")
        n["perception"].proc.send_signal(signal.SIGKILL)
        out = n["coordinator"].finish()
        control = n["control"].finish()[-1]["exit"]
    texts = [r["reply"]["text"] for r in out if "reply" in r]
    assert texts == ["moving forward thirty centimeters", "lost perception: stopping and holding",
                     "stopping", "stopped, holding"]  # and never "moving up"
    lost = next(r["reply"] for r in out if "reply" in r and "lost" in r["reply"]["text"])
    assert lost["urgent"] and lost["kind"] == "info"
    moved = out[-1]["summary"]["final_tcp"]["position"][0] - HOME_X
    assert -1e-3 < moved < 0.25  # stopped well short of the 30 cm
    assert control["tcp_speed"] < 1e-3 and control["shutdown"] == "coordinator finished"


def test_lost_coordinator_makes_control_hold(tmp_path: Path, port: int) -> None:
    with nodes("0 move forward 30 cm\n30 move up\n", tmp_path, port) as n:
        n["coordinator"].read_until("moving forward thirty centimeters")
        n["coordinator"].proc.send_signal(signal.SIGKILL)
        n["control"].read_until('"hold": "lost the coordinator"')
        time.sleep(1.0)  # held in real time
        n["control"].proc.send_signal(signal.SIGTERM)
        control = n["control"].finish()[-1]["exit"]
        assert n["perception"].finish() == [] and n["perception"].proc.returncode == 3
    assert control["holding"] == "lost the coordinator" and control["shutdown"] is None
    assert control["tcp_speed"] < 5e-3
    assert control["tcp"][0] - HOME_X < 0.25


def test_spoken_commands_reach_the_robot_over_zenoh(tmp_path: Path, port: int) -> None:
    """The perception process hears a recording (played on the simulated clock) through
    the recogniser and the gate; the coordinator acts on what it heard, when it heard it."""
    import numpy as np

    from comanip.perception.speech.audio import (
        SAMPLE_RATE,
        in_room,
        noise_floor,
        speech_bounds,
        write_wav,
    )
    from comanip.perception.speech.tts import EspeakSynthesiser

    rng = np.random.default_rng(5)
    said = EspeakSynthesiser("en-us", 160).synthesise("move backward")
    audio = np.concatenate([in_room(said, rng), noise_floor(SAMPLE_RATE, rng).astype(np.int16)])
    wav = write_wav(tmp_path / "said.wav", audio)
    speech_end = 0.3 + speech_bounds(said)[1]
    control = NodeProcess("control", port)
    coordinator = NodeProcess("coordinator", port, "--sync", "perception", "--until-idle")
    # pocketsphinx: its endpointed reading is what the 0.2-0.6 s window below times (the
    # default's Moonshine pass adds up to a second; tests/perception/speech covers it).
    perception = NodeProcess("perception", port, "--audio", str(wav), "--backend",
                             "pocketsphinx")
    try:
        out = coordinator.finish()
        control.finish()
        perception.finish()
    finally:
        for node in (control, coordinator, perception):
            node.close()
    assert coordinator.proc.returncode == 0, coordinator.stderr()
    assert any("heard 'move backwards': submitted" in line for line in perception.lines)
    replies = out[-1]["summary"]["replies"]
    assert [r["text"] for r in replies] == ["moving backward ten centimeters",
                                            "moved backward ten centimeters"]
    assert 0.2 <= replies[0]["t"] - speech_end <= 0.6  # heard after the endpointer's window
    moved = out[-1]["summary"]["final_tcp"]["position"][0] - HOME_X
    assert abs(moved + 0.1) < 0.01


def test_the_camera_of_the_perception_process_steers_the_robot(tmp_path: Path,
                                                                port: int) -> None:
    """The perception process films the simulated operator (the MuJoCo D435 on the
    simulated clock), tracks the right wrist and publishes it; the coordinator follows it
    at the ply's offset, so the robot ends where the last published wrist says."""
    from comanip.coordinator.config import NodeConfig

    script = tmp_path / "script.txt"
    script.write_text("0.2 activate compliance controller\n0.5 follow my hand\n"
                      "3.5 stop following\n")
    control = NodeProcess("control", port)
    coordinator = NodeProcess("coordinator", port, "--sync", "perception", "--until-idle")
    perception = NodeProcess("perception", port, "--script", str(script), "--camera", "sim",
                      "--camera-seconds", "3.5")
    try:
        out = coordinator.finish(timeout_s=180)
        control.finish()
        seen = perception.finish()
    finally:
        for node in (control, coordinator, perception):
            node.close()
    assert coordinator.proc.returncode == 0, coordinator.stderr()
    sight = next(line["sight"] for line in seen if "sight" in line)
    assert sight["frames"] == 106  # 30 Hz over 0-3.5 s
    assert sight["wrist_poses"] >= 80  # lost or weak ones are published too, marked
    texts = [r["text"] for r in out[-1]["summary"]["replies"]]
    assert "following your hand" in texts and "stopping wrist following" in texts
    # Followed to the end: from home, 0.8 m away, the TCP came to the last wrist pose
    # minus the ply's offset, up to the follower's lag behind a hand moving at 0.3 m/s.
    offset = NodeConfig().wrist_offset_m
    wrist = sight["last"]["position_m"]
    tcp = out[-1]["summary"]["final_tcp"]["position"]
    gap = [w - o - p for w, o, p in zip(wrist, offset, tcp, strict=True)]
    assert sum(g * g for g in gap) ** 0.5 < 0.06, gap
    assert ((tcp[0] - HOME_X) ** 2 + tcp[1] ** 2) ** 0.5 > 0.5
