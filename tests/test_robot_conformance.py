"""The robot driver contract (docs/driver.md) as tests, parametrised by backend: any driver must
pass them. A new backend (a real arm's driver) joins by adding its name to BACKENDS.

Driven in-process in world time through the adapter's code path (runtime/inbox.py, the
Dispatcher: pipelines/bench/robot_fuzz.Harness), so refusals by the inbox (queue full, overtaken by
a stop, a payload the decoder refuses) are the real ones."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pipelines.bench.robot_fuzz import Harness
from schemas.domain import COMMAND_ENDED
from schemas.robot import (Grasp, Home, MoveJoints, MoveTo, Release, RobotTeleop, RotateWrist, SetGripper, Stop,
                           StopRequest, Tilt)
from services.sim_robot import panda
from services.sim_robot.harness import Client

BACKENDS = ("mujoco", "kinematic")


@pytest.fixture(params=BACKENDS)
def h(request) -> Harness:
    return Harness(scene="stack", backend=request.param)


def run_to_end(h: Harness, cmd_id: str, timeout: float = 10.0) -> str:
    t0 = h.time
    while h.statuses.get(cmd_id) not in COMMAND_ENDED and h.time - t0 < timeout:
        h.step(h.node.control_dt)
    return h.statuses.get(cmd_id, "none")


def states_of(h: Harness, cmd_id: str) -> list[str]:
    """The distinct states ``cmd_id`` went through, in order."""
    seen = [s for i, s in h.order if i == cmd_id]
    return [s for k, s in enumerate(seen) if k == 0 or seen[k - 1] != s]


def test_life_cycle_accepted_running_then_one_end(h):
    target = (0.5, 0.1, 0.25)
    h.command(MoveTo(position=target), "a")
    assert run_to_end(h, "a") == "succeeded"
    assert states_of(h, "a") == ["accepted", "running", "succeeded"]
    assert np.linalg.norm(h.node.arm.ee()[0] - target) < 0.004  # within the contract's tolerance
    h.step(0.1)
    assert h.node.robot_state().command.id == "a"  # the end stays in every state until the next command


def test_joint_targets_are_reached(h):
    q = [0.4, -0.6, 0.1, -2.2, 0.0, 1.7, 0.6]
    h.command(MoveJoints(q=q, speed_scale=0.8), "j")
    assert run_to_end(h, "j") == "succeeded"
    assert np.abs(h.node.arm.q() - q).max() < 0.01
    h.command(RotateWrist(angle=0.5), "w")
    assert run_to_end(h, "w") == "succeeded" and abs(h.node.arm.q()[6] - (q[6] + 0.5)) < 0.01
    h.command(Home(), "home")
    assert run_to_end(h, "home") == "succeeded" and np.abs(h.node.arm.q() - panda.READY).max() < 0.01


def test_duplicate_id_is_refused_and_does_not_preempt(h):
    h.command(MoveTo(position=(0.5, 0.0, 0.3)), "ok")
    h.step(0.1)
    h.command(Home(), "ok")
    h.pump()
    assert h.order[-1] == ("ok", "rejected") and "duplicate" in h.reasons["ok"]
    assert h.node.status.id == "ok" and h.node.status.state == "running"


def test_a_new_command_preempts_the_running_one_first(h):
    h.command(MoveTo(position=(0.6, -0.2, 0.15), speed=0.3), "first")
    h.step(0.3)
    h.command(MoveTo(position=(0.4, 0.2, 0.3)), "second")
    h.pump()
    assert h.order[-2:] == [("first", "preempted"), ("second", "accepted")]
    assert run_to_end(h, "second") == "succeeded"


@pytest.mark.parametrize("stop_id", ["halt", "m"])  # a used id (the running command's) is still a stop
def test_stop_preempts_brakes_and_holds(h, stop_id):
    h.command(MoveTo(position=(0.55, 0.25, 0.2), speed=0.5), "m")
    h.step(0.5)
    assert h.speed() > 0.1
    h.command(Stop(), stop_id)
    h.pump()
    assert h.order[-2:] == [("m", "preempted"), (stop_id, "succeeded")]
    assert h.node.robot_state().mode == "stopped" and h.still_within(0.2)
    q = h.node.arm.q()
    h.command(Stop(), stop_id)  # a repeated stop: still a stop, still succeeded
    h.pump()
    assert h.order[-1] == (stop_id, "succeeded")
    h.step(0.3)
    assert np.abs(h.node.arm.q() - q).max() < 1e-3


def test_robot_stop_from_a_station_overtakes_what_is_queued(h):
    h.command(MoveTo(position=(0.55, 0.25, 0.2), speed=0.5), "m")
    h.step(0.3)
    for i in range(3):
        h.command(MoveTo(position=(0.4, 0.1 * i, 0.3)), f"q{i}")
    from runtime.codec import encode

    h.inbox.put("robot/stop", encode(StopRequest(stamp=h.time, station="viewer", reason="test")))
    h.pump()
    stop_id = next(i for i, s in h.order if i.startswith("stop:viewer@"))
    assert h.statuses[stop_id] == "succeeded" and h.statuses["m"] == "preempted"
    assert all(h.statuses[f"q{i}"] == "rejected" and "overtaken" in h.reasons[f"q{i}"] for i in range(3))


def test_the_queue_is_bounded_and_refuses_at_once(h):
    n = h.node.cfg.command_queue
    for i in range(n + 5):
        h.command(MoveTo(position=(0.4, -0.2 + 0.01 * i, 0.3)), f"f{i}")
    h.pump()
    refused = [f"f{i}" for i in range(n, n + 5)]
    assert all(h.statuses[c] == "rejected" and "queue full" in h.reasons[c] for c in refused)
    assert h.inbox.counts["overflow"] == 5 and not h.unanswered()


def test_non_finite_values_are_refused_with_their_id(h):
    h.command(MoveTo(position=(math.nan, 0.0, 0.3)), "nan")  # the decoder refuses it
    h.command(Tilt(angle=math.inf), "inf")
    h.pump()
    assert h.statuses == {"nan": "rejected", "inf": "rejected"}
    assert "position" in h.reasons["nan"] and "angle" in h.reasons["inf"]


@pytest.mark.parametrize("op, words", [
    (MoveTo(position=(0.5, 0.0, -0.05)), "outside the workspace box"),
    (MoveTo(position=(1.5, 0.0, 0.3)), "outside the workspace box"),
    (MoveJoints(q=[3.5, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]), "outside their limits"),
    (MoveJoints(q=[2.5, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]), "leaves the workspace box"),  # its path
    (MoveJoints(q=[0.0] * 6), "7 joint angles"),
    (SetGripper(width=0.2), "width"),
])
def test_targets_outside_the_limits_are_refused_before_moving(h, op, words):
    q0 = h.node.arm.q()
    h.command(op, "x")
    assert run_to_end(h, "x", 1.0) == "rejected" and words in h.reasons["x"]
    assert np.abs(h.node.arm.q() - q0).max() < 0.01


def test_grasp_holds_and_release_lets_go(h):
    c = Client(h.node)
    c.pick("cube_red")
    assert h.node.robot_state().holding == "cube_red"
    lifted = c.pos("cube_red")[2]
    assert lifted > 0.1  # it came up with the hand
    c.do(Release())
    assert h.node.robot_state().holding is None


def test_grasp_on_air_fails_with_a_reason(h):
    c = Client(h.node)
    c.move((0.5, 0.0, 0.2))
    st = h.node.execute(Grasp())
    assert st.state == "failed" and "nothing grasped" in st.reason


def teleop(h: Harness, target, seq: int, active: bool = True) -> None:
    h.node.handle("robot/teleop", RobotTeleop(stamp=h.time, seq=seq, active=active, ee_target=target, yaw=0.0))


def test_teleop_takes_the_arm_and_follows_the_target(h):
    h.command(MoveTo(position=(0.5, 0.0, 0.3)), "m")
    assert run_to_end(h, "m") == "succeeded"
    target = (0.55, 0.1, 0.25)
    for k in range(60):  # 2 s at 30 Hz
        teleop(h, target, k + 1)
        h.step(0.033)
    assert h.node.robot_state().mode == "teleop"
    assert np.linalg.norm(h.node.arm.ee()[0] - target) < 0.01
    h.command(Home(), "h")
    h.pump()
    assert h.statuses["h"] == "rejected" and "teleoperation" in h.reasons["h"]
    teleop(h, target, 99, active=False)
    h.command(Home(), "h2")
    assert run_to_end(h, "h2") == "succeeded"


def test_teleop_dead_man_brakes_and_hands_control_back(h):
    for k in range(15):
        teleop(h, (0.6, 0.2, 0.2), k + 1)
        h.step(0.033)
    assert h.speed() > 0.01  # moving toward the target
    h.step(h.node.cfg.teleop_timeout_s + 0.25)  # silence: the dead man brakes
    assert "teleop timed out" in h.node.robot_state().faults[0] and h.still_within(0.2)
    q = h.node.arm.q()
    h.step(0.3)
    assert np.abs(h.node.arm.q() - q).max() < 1e-3
    h.command(Home(), "h")  # commands are taken again
    assert run_to_end(h, "h") == "succeeded"


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_restart_carries_on_from_the_world_and_reports_the_interrupted_command(tmp_path, backend):
    from services.sim_robot.node import SimRobotConfig, SimRobotNode

    def start() -> SimRobotNode:
        return SimRobotNode(SimRobotConfig(scene="bowl_can", backend=backend, snapshot=str(tmp_path / "snap.json")))

    sim = start()
    Client(sim).pick("can")
    sim.send(MoveTo(position=(0.45, 0.15, 0.3), speed=0.2), "carry")
    sim.advance(0.3)  # killed mid-motion
    q_kill, t_kill = sim.arm.q(), sim.time
    sim2 = start()
    assert t_kill - 0.11 <= sim2.time <= t_kill and np.abs(sim2.arm.q() - q_kill).max() < 0.05  # no jump back
    st = sim2.robot_state()
    assert st.holding == "can" and (st.command.id, st.command.state) == ("carry", "failed")
    assert "robot restarted during carry" in st.command.reason
    _, out = sim2.send(Home(), "carry")
    assert out[-1][1].command.state == "rejected" and "duplicate" in out[-1][1].command.reason
    assert sim2.execute(MoveTo(position=(0.45, 0.15, 0.3), speed=0.2)).state == "succeeded"
    assert sim2.robot_state().holding == "can"
