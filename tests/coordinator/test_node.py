"""The controller node on the simulated FR3: what each command does, in numbers."""

from __future__ import annotations

import numpy as np
import pytest

from comanip.control.loop import ControlLoop
from comanip.coordinator.config import NodeConfig
from comanip.coordinator.node import ControllerNode
from comanip.coordinator.wrist import WristFollower
from comanip.core.messages import ReplyKind, WristPose
from comanip.errors import ConfigError
from comanip.sim.backend import SimRobot
from comanip.sim.world import build_robot_world


def make_node(config: NodeConfig | None = None) -> tuple[ControlLoop, ControllerNode]:
    loop = ControlLoop(SimRobot(build_robot_world()))
    return loop, ControllerNode(loop, config)


def say(loop: ControlLoop, node: ControllerNode, text: str, timeout: float = 30.0) -> None:
    node.submit(text)
    assert loop.run_until(lambda: not node.busy, timeout), f"{text!r} still busy"


def kinds(node: ControllerNode) -> list[str]:
    return [r.kind.value for r in node.replies]


def test_move_forward_ends_10_cm_forward() -> None:
    loop, node = make_node()
    start = loop.state.tcp_position.copy()
    say(loop, node, "move forward")
    loop.run_for(0.3)
    delta = loop.state.tcp_position - start
    assert delta[0] == pytest.approx(0.100, abs=0.005)
    assert np.linalg.norm(delta[1:]) < 0.005
    texts = [r.text for r in node.replies]
    assert texts == ["moving forward ten centimeters", "moved forward ten centimeters"]
    assert kinds(node) == ["accepted", "done"]


def test_six_moves_end_where_the_sum_says() -> None:
    loop, node = make_node()
    start = loop.state.tcp_position.copy()
    moves = [
        "move forward 5 cm",
        "move left twenty centimeters",
        "go up five centimeters",
        "move right 50 millimeters",
        "move down 3 cm",
        "move backward two centimeters",
    ]
    for text in moves:
        node.submit(text)  # queued at once: they must run one at a time, in order
    assert loop.run_until(lambda: not node.busy, 60)
    loop.run_for(0.3)
    expected = np.array([0.05 - 0.02, 0.20 - 0.05, 0.05 - 0.03])
    np.testing.assert_allclose(loop.state.tcp_position - start, expected, atol=0.005)
    assert kinds(node) == ["accepted", "done"] * 6


def test_stop_during_a_move_halts_within_300_ms() -> None:
    loop, node = make_node()
    node.submit("move forward 40 cm")
    loop.run_for(0.8)  # cruising at 0.2 m/s
    assert loop.backend.tcp_speed() > 0.15
    node.submit("stop")
    t_stop = loop.time
    speeds = []
    while loop.time - t_stop < 1.0:
        loop.tick()
        speeds.append((loop.time - t_stop, loop.backend.tcp_speed()))
    stopped_at = next(
        t for t, v in speeds if v < 0.005 and all(w < 0.005 for s, w in speeds if s >= t)
    )
    assert stopped_at < 0.3
    texts = [r.text for r in node.replies]
    assert "stopping" in texts and any("stopped" in t for t in texts)
    assert any(r.urgent for r in node.replies)
    assert not node.busy


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("move up 2 meters", "the limit is fifty centimeters"),
        ("move forward 0.5 millimeters", "smallest step"),
        ("move down 50 centimeters", "workspace"),
        ("resist more x", "position controller"),
        ("follow my hand", "position controller"),
        ("stop following", "not active"),
        ("go back", "no previous motion"),
        ("activate position controller", "already active"),
        ("wiggle the robot", "didn't understand"),
    ],
)
def test_refused_commands_move_nothing_and_say_why(text: str, reason: str) -> None:
    loop, node = make_node()
    start = loop.state.tcp_position.copy()
    node.submit(text)
    loop.run_for(1.0)
    assert np.linalg.norm(loop.state.tcp_position - start) < 1e-4
    assert [r.kind for r in node.replies] == [ReplyKind.REFUSED]
    assert reason in node.replies[0].text


def test_resist_less_five_times_from_02_stays_at_0_and_says_so() -> None:
    loop, node = make_node()
    say(loop, node, "activate compliance controller")
    for _ in range(5):
        say(loop, node, "resist less x")
    level = node.compliance.levels[0]
    assert level == 0.0
    assert node.manager.impedance.stiffness_target[0] == 0.0
    refusals = [r.text for r in node.replies if r.kind is ReplyKind.REFUSED]
    assert len(refusals) == 3 and all("minimum" in t for t in refusals)
    say(loop, node, "resist more x")
    assert node.manager.impedance.stiffness_target[0] == pytest.approx(150.0)


def test_resist_without_an_axis_changes_the_axes_compliant_now() -> None:
    loop, node = make_node()
    say(loop, node, "activate compliance controller")
    say(loop, node, "allow compliance only in x")
    before = node.manager.impedance.stiffness_target.copy()
    np.testing.assert_allclose(before, [0.0, 750.0, 750.0, 50.0, 50.0, 50.0])
    say(loop, node, "resist more")  # x only: 0 -> 0.1 of 1500 N/m
    np.testing.assert_allclose(node.manager.impedance.stiffness_target,
                               [150.0, 750.0, 750.0, 50.0, 50.0, 50.0])
    say(loop, node, "resist less")
    np.testing.assert_allclose(node.manager.impedance.stiffness_target, before)
    say(loop, node, "resist less")
    assert node.replies[-1].kind is ReplyKind.REFUSED
    assert node.replies[-1].text == "the stiffness is already at its minimum in x"
    accepted = [r.text for r in node.replies if r.kind is ReplyKind.ACCEPTED]
    assert accepted[-2:] == ["resisting more", "resisting less"]


def test_start_and_stop_wrist_tracking_are_wrist_following() -> None:
    loop, node = make_node()
    say(loop, node, "activate compliance controller")
    say(loop, node, "start wrist tracking")
    assert node.wrist_following
    assert node.manager.impedance.stiffness_target[0] == NodeConfig().wrist_stiffness_n_per_m
    say(loop, node, "stop wrist tracking")
    assert not node.wrist_following
    texts = [r.text for r in node.replies]
    assert "following your wrist" in texts and "stopping wrist following" in texts


def test_disallow_does_not_spring_back() -> None:
    loop, node = make_node()
    robot = loop.backend
    assert isinstance(robot, SimRobot)
    say(loop, node, "activate compliance controller")
    say(loop, node, "allow compliance only x")
    start = loop.state.tcp_position.copy()
    robot.push([12.0, 0.0, 0.0])
    loop.run_for(0.6)
    robot.push([0.0, 0.0, 0.0])
    loop.run_for(0.5)
    pushed = loop.state.tcp_position.copy()
    assert pushed[0] - start[0] > 0.03  # the person moved it
    say(loop, node, "disallow compliance only x")
    taus = []
    loop.observers.append(lambda s, cmd: taus.append(cmd.tau.copy()))
    loop.run_for(2.0)
    assert np.linalg.norm(loop.state.tcp_position - pushed) < 0.005  # stays where it was left
    assert np.abs(np.diff(taus, axis=0)).max() <= 1.0 + 1e-9  # and the stiffening is smooth
    assert node.manager.impedance.stiffness_target[0] == pytest.approx(750.0)


def test_end_hand_guiding_stiffens_at_the_measured_pose() -> None:
    loop, node = make_node()
    robot = loop.backend
    assert isinstance(robot, SimRobot)
    say(loop, node, "activate compliance controller")
    say(loop, node, "allow compliance plane")
    robot.push([0.0, 12.0, 0.0])
    loop.run_for(0.6)
    robot.push([0.0, 0.0, 0.0])
    loop.run_for(0.5)
    left_at = loop.state.tcp_position.copy()
    say(loop, node, "end hand guiding")
    loop.run_for(2.0)
    assert np.linalg.norm(loop.state.tcp_position - left_at) < 0.005
    np.testing.assert_allclose(node.manager.impedance.stiffness_target, [300, 300, 300, 50, 50, 50])


def _follow(
    loop: ControlLoop,
    node: ControllerNode,
    path,
    seconds: float,
    rate_hz: float = 30.0,
    latency_s: float = 0.0,
):
    offset = np.array(node.cfg.wrist_offset_m)
    t0 = loop.time
    period = round(1.0 / rate_hz / loop.backend.dt)
    log = []
    for i in range(round(seconds / loop.backend.dt)):
        t = loop.time - t0
        target = path(t)
        if i % period == 0 and target is not None:
            node.on_wrist_pose(WristPose(loop.time - latency_s, target + offset))
        state = loop.tick()
        log.append((t, None if target is None else target.copy(), state.tcp_position.copy()))
    return log


def test_wrist_following_tracks_03_mps_and_catches_up() -> None:
    loop, node = make_node()
    say(loop, node, "move right 30 cm")
    say(loop, node, "activate compliance controller")
    say(loop, node, "follow my hand")
    start = loop.state.tcp_position.copy()
    log = _follow(loop, node, lambda t: start + [0.0, 0.3 * min(t, 2.0), 0.0], 3.0)
    # Measured: 5.1 cm at most while the reference catches up (0.5-1 s: the hand's velocity
    # comes from the smoothed track, which lags a sudden start), 3.0 cm at most from 1 s on
    # at 0.3 m/s, 2.8 mm once the hand has stopped for a second.
    lag = {t: float(np.linalg.norm(target - tcp)) for t, target, tcp in log}
    assert max(d for t, d in lag.items() if 0.5 < t < 2.0) < 0.055
    assert max(d for t, d in lag.items() if 1.0 < t < 2.0) < 0.035
    assert np.linalg.norm(log[-1][1] - log[-1][2]) < 0.005
    stiffness = node.manager.impedance.stiffness_target
    np.testing.assert_allclose(stiffness[:3], 50.0)


def test_wrist_following_does_not_amplify_detection_noise() -> None:
    # A still hand seen with 1 cm of noise per axis at 30 Hz. Measured: the reference moves
    # 0.20 m per second at 3.9-4.7 mm std per axis; with the hand's velocity taken from
    # differences of the raw detections (the prediction then adds their noise over 50 ms)
    # it moved 0.46 m/s at 5.2-6.3 mm.
    follower = WristFollower(NodeConfig())
    follower.start(np.zeros(3))
    rng = np.random.default_rng(0)
    hand = np.asarray(NodeConfig().wrist_offset_m) + [0.0, 0.0, 0.3]
    references = []
    for i in range(6000):
        t = i * 0.001
        if i % 33 == 0:
            follower.on_detection(WristPose(t, hand + rng.normal(0.0, 0.01, 3), 0.95, 0.0))
        follower.update(t + 0.06, 0.001)
        if t > 2.0:
            references.append(follower.reference.copy())
    r = np.array(references)
    path_per_s = float(np.linalg.norm(np.diff(r, axis=0), axis=1).sum()) / 4.0
    assert path_per_s < 0.25
    assert np.all(r.std(axis=0) < 0.0055)
    assert np.linalg.norm(r.mean(axis=0) - (hand - follower.offset)) < 0.005


def test_wrist_following_holds_on_a_1_m_jump_and_when_stale() -> None:
    loop, node = make_node()
    say(loop, node, "activate compliance controller")
    say(loop, node, "follow my hand")
    start = loop.state.tcp_position.copy()

    def path(t: float):
        if t < 1.0:
            return start + [0.0, 0.1 * t, 0.0]
        if t < 1.05:
            return start + [1.0, 0.1, 0.0]  # one false detection 1 m away
        if t < 2.0:
            return start + [0.0, 0.1, 0.0]
        return None  # the camera loses the hand

    log = _follow(loop, node, path, 3.5)
    tcp = np.array([p for _, _, p in log])
    speed = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / loop.backend.dt
    assert speed.max() < 0.5 + 0.05  # never faster than the reference rate limit
    assert np.abs(tcp[:, 0] - start[0]).max() < 0.02  # the jump never pulled it forward
    texts = [r.text for r in node.replies]
    assert "that hand detection jumped, holding" in texts or node.wrist.rejected >= 1
    assert "I can't see your hand, holding" in texts
    stale_at = next(r.t for r in node.replies if r.text == "I can't see your hand, holding")
    held = tcp[[i for i, (t, _, _) in enumerate(log) if t > 2.5]]
    assert np.ptp(held, axis=0).max() < 0.003  # holding still while the hand is lost
    assert stale_at - (log[0][0] + loop.time - 3.5) > 0  # announced after the loss
    # Detections come back: following resumes by itself.
    _follow(loop, node, lambda t: start + [0.0, 0.1, 0.05], 1.0)
    assert "I see your hand again, following" in [r.text for r in node.replies]


def test_approach_reaches_the_goal_within_5_mm() -> None:
    loop, node = make_node()
    say(loop, node, "move close to pick")
    say(loop, node, "approach", timeout=60)
    goal = np.array(node.cfg.approach_goal_m)
    assert np.linalg.norm(loop.state.tcp_position - goal) < 0.005
    assert node.replies[-1].text == "at the placement point"


def test_approach_lifts_over_an_obstacle() -> None:
    config = NodeConfig(obstacle_center_m=(0.45, -0.25, 0.04), obstacle_size_m=(0.04, 0.5, 0.08))
    loop, node = make_node(config)
    say(loop, node, "move close to pick")
    points = node.approach_waypoints(loop.state.tcp_position.copy())
    assert len(points) > 3  # lift-over points were added
    heights = []
    loop.observers.append(lambda s, c: heights.append(s.tcp_position.copy()))
    say(loop, node, "approach", timeout=60)
    path = np.array(heights)
    over = (np.abs(path[:, 0] - 0.45) < 0.02 + 0.12) & (np.abs(path[:, 1] + 0.25) < 0.25 + 0.12)
    assert path[over, 2].min() > 0.08 + 0.12 - 0.01
    goal = np.array(node.cfg.approach_goal_m)
    assert np.linalg.norm(loop.state.tcp_position - goal) < 0.005


def test_approach_passes_a_via_point_it_is_held_off() -> None:
    """A taut ply holds the arm off a via point (here a 6 Nm twist, 2 Nm beyond the 4 Nm
    the joint controller's integral holds on the wrist: 0.04 rad off at rest): the path
    goes on within the via tolerances; the goal alone takes the controller's own."""
    from comanip.control.motions import quat_angle_between

    goal = np.array(NodeConfig().approach_goal_m)
    for via_angle, reaches in ((0.1, True), (0.02, False)):
        loop, node = make_node(NodeConfig(approach_via_angle_tolerance_rad=via_angle))
        say(loop, node, "move close to pick")
        loop.backend.push((0.0, 0.0, 0.0), (0.0, 0.0, 6.0))
        motions: list[tuple[object, float]] = []

        def watch(s, c, motions=motions, loop=loop, node=node) -> None:
            motion = node.manager.motion
            if motion is None or (motions and motion is motions[-1][0]):
                return
            twist = (quat_angle_between(motions[-1][0].path.goal_quat, s.tcp_orientation_xyzw)
                     if motions else 0.0)
            motions.append((motion, twist))
            if len(motions) == 2:  # past the via point: the pull lets go
                loop.backend.push((0.0, 0.0, 0.0))

        loop.observers.append(watch)
        node.submit("approach")
        done = loop.run_until(lambda node=node: not node.busy, 20.0)
        assert done is reaches
        if reaches:
            assert 0.03 < motions[1][1] < 0.1  # passed twisted beyond the goal's 0.02 rad
            assert np.linalg.norm(loop.state.tcp_position - goal) < 0.005
            assert node.replies[-1].text == "at the placement point"
        else:
            assert len(motions) == 1  # waits at the via point
    with pytest.raises(ConfigError, match="approach_via_tolerance_m"):
        NodeConfig(approach_via_tolerance_m=0.0)


def test_speed_and_status_and_listening() -> None:
    loop, node = make_node()
    say(loop, node, "go slower")
    assert node.speed_scale == 0.5
    say(loop, node, "go faster")
    say(loop, node, "go faster")
    assert node.replies[-1].kind is ReplyKind.REFUSED and "fastest" in node.replies[-1].text
    say(loop, node, "status")
    assert "position controller" in node.replies[-1].text
    assert "meters" in node.replies[-1].text
    say(loop, node, "stop listening")
    start = loop.state.tcp_position.copy()
    node.submit("move forward", source="voice")
    loop.run_for(1.0)
    assert np.linalg.norm(loop.state.tcp_position - start) < 1e-4  # voice ignored
    node.submit("start listening", source="voice")
    loop.run_for(0.1)
    assert node.listening


def test_gripper_commands_and_go_back() -> None:
    loop, node = make_node()
    say(loop, node, "close the gripper")
    # Closing on the ply (0.3 mm thick) means closing almost fully: that is success.
    assert node.replies[-1].text == "gripper closed"
    assert loop.backend.gripper.width < 0.002
    say(loop, node, "open the gripper")
    assert node.replies[-1].text == "gripper open"
    start = loop.state.tcp_position.copy()
    say(loop, node, "move left 10 cm")
    say(loop, node, "go back")
    assert np.linalg.norm(loop.state.tcp_position - start) < 0.003


def test_wrist_following_ignores_lost_and_low_confidence_poses() -> None:
    """The tracker's 'lost' poses repeat the last position; they must not keep the robot
    following (the reference goes stale and holds, and the node says so)."""
    loop, node = make_node()
    say(loop, node, "activate compliance controller")
    say(loop, node, "follow my hand")
    start = loop.state.tcp_position.copy()
    offset = np.array(node.cfg.wrist_offset_m)
    _follow(loop, node, lambda t: start + [0.0, 0.05 * t, 0.0], 1.0)
    held_at = loop.state.tcp_position.copy()
    for i in range(1500):  # 1.5 s of lost poses far away, then of weak ones
        if i % 33 == 0:
            lost = i < 750
            node.on_wrist_pose(WristPose(loop.time, start + offset + [0.0, 0.3, 0.0],
                                         confidence=0.0 if lost else 0.2,
                                         track_state="lost" if lost else "tracking"))
        loop.tick()
    assert "I can't see your hand, holding" in [r.text for r in node.replies]
    assert np.linalg.norm(loop.state.tcp_position - held_at) < 0.01
