"""The command protocol's guarantees: lifecycle, rejection, preemption, Stop, failures with reasons,
limits, teleoperation, state rates in sim time, clock modes and determinism."""
from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.codec import decode, encode
from schemas.robot import Grasp, Home, MoveJoints, MoveTo, RobotCommand, RobotTeleop, RotateWrist, SetGripper, Stop
from services.sim_robot import panda
from services.sim_robot.node import SimRobotConfig, SimRobotNode


def node(scene="bowl_can", **kw) -> SimRobotNode:
    return SimRobotNode(SimRobotConfig(scene=scene, **kw))


def states(out, topic="robot/state"):
    return [m for t, m in out if t == topic]


def test_lifecycle_accepted_running_succeeded_and_state_rates():
    n = node()
    out = n.handle("robot/cmd", RobotCommand(id="a", op=MoveTo(position=(0.5, 0.1, 0.25))))
    assert states(out)[-1].command.state == "accepted"
    seen, robot, sim = [], [], []
    for _ in range(300):  # 3 s sim
        o = n.advance(0.01)
        robot += states(o)
        sim += states(o, "sim/state")
        seen += [m.command.state for m in states(o)]
    assert "running" in seen and seen[-1] == "succeeded"
    progress = [m.command.progress for m in robot if m.command.state == "running"]
    assert progress == sorted(progress) and 0 <= progress[0] < progress[-1] <= 1
    assert len(robot) >= 3 * 50 and len(sim) >= 3 * 50  # >= 50 Hz of sim time each
    stamps = [m.stamp for m in sim]
    assert np.allclose(np.diff(stamps), 0.01, atol=1e-6)
    assert np.linalg.norm(np.subtract(robot[-1].ee_pose.position, (0.5, 0.1, 0.25))) < 0.004
    for m in robot[-1:] + sim[-1:]:  # they survive the wire
        assert decode(encode(m), type(m)) == m


@pytest.mark.parametrize("backend", ["mujoco", "kinematic"])
def test_geometry_is_repeated_for_late_viewers_and_links_follow_the_arm(backend):
    n = node(backend=backend, snapshot="")
    out = n.tick(0.0)
    n.handle("robot/cmd", RobotCommand(id="a", op=MoveTo(position=(0.5, 0.2, 0.25))))
    for _ in range(41):  # 4.1 s sim
        out += n.advance(0.1)
    geometry, links = states(out, "sim/geometry"), states(out, "sim/links")
    assert [round(g.stamp, 6) for g in geometry] == [0.0, 2.0, 4.0]  # geometry_period_s 2
    assert geometry[0].bodies == geometry[-1].bodies and decode(encode(geometry[0]), type(geometry[0])) == geometry[0]
    assert len(links) == 103  # links_hz 25 over 4.1 s, from t = 0
    # the hand link carries the end effector: the EE is HAND_OFFSET below the hand's origin along its z
    from runtime.geometry import quat_to_matrix

    hand = links[-1].poses["hand"]
    ee = np.add(hand.position, quat_to_matrix(hand.orientation)[:, 2] * panda.HAND_OFFSET)
    assert np.linalg.norm(ee - np.array(states(out)[-1].ee_pose.position)) < 0.01
    assert {b.name for b in geometry[0].bodies if b.frame == "link"} == set(panda.LINKS)


def test_cartesian_line_is_straight_and_within_limits():
    n = node()
    start = np.array(n.robot_state().ee_pose.position)
    goal = np.array((0.55, -0.2, 0.12))
    n.send(MoveTo(position=tuple(goal), speed=0.3))
    devs, speeds, qd = [], [], []
    prev = start
    while n.status.state not in ("succeeded", "failed"):
        n.advance(0.01)
        p = np.array(n.robot_state().ee_pose.position)
        u = (goal - start) / np.linalg.norm(goal - start)
        devs.append(np.linalg.norm((p - start) - np.dot(p - start, u) * u))
        speeds.append(np.linalg.norm(p - prev) / 0.01)
        qd.append(np.abs(n.arm.dq()) / panda.V_MAX)
        prev = p
    assert n.status.state == "succeeded"
    assert max(devs) < 0.006  # straight line
    assert max(speeds) < 0.3 * 1.15  # at the requested speed
    assert np.max(qd) < 1.0  # within joint velocity limits
    assert np.all(n.arm.q() >= panda.Q_MIN) and np.all(n.arm.q() <= panda.Q_MAX)


def test_rejections_do_not_preempt():
    n = node()
    n.send(MoveTo(position=(0.5, 0.0, 0.3)), "ok")
    n.advance(0.1)
    for cid, op in [("w", SetGripper(width=0.2)), ("j", MoveJoints(q=[0.0] * 6)),
                    ("box", MoveTo(position=(0.5, 0.0, -0.05))), ("g", Grasp(force=-1.0))]:
        _, out = n.send(op, cid)
        st = states(out)[-1].command
        assert st.id == cid and st.state == "rejected" and st.reason
    _, out = n.send(Home(), "ok")  # duplicate id
    assert states(out)[-1].command.state == "rejected" and "duplicate" in states(out)[-1].command.reason
    assert n.status.id == "ok" and n.status.state in ("running", "accepted")


def test_preemption_and_stop_within_one_cycle():
    n = node()
    n.send(MoveTo(position=(0.6, -0.2, 0.15), speed=0.3), "first")
    n.advance(0.3)
    _, out = n.send(MoveTo(position=(0.4, 0.2, 0.3)), "second")
    sts = [m.command for m in states(out)]
    assert (sts[0].id, sts[0].state) == ("first", "preempted") and sts[-1].id == "second"
    n.advance(0.3)
    _, out = n.send(Stop(), "halt")
    assert states(out)[-1].command.state == "succeeded" and n.mode == "stopped"
    n.advance(0.2)  # braked to a halt
    q_hold = n.arm.q_des.copy()
    n.advance(0.5)
    assert np.abs(n.arm.q_des - q_hold).max() == 0 and np.abs(n.arm.dq()).max() < 0.01


@pytest.mark.parametrize("op,words", [
    (MoveTo(position=(0.89, 0.5, 0.05)), "unreachable"),
    (Grasp(), "nothing grasped"),
])
def test_failures_say_why(op, words):
    n = node()
    if isinstance(op, Grasp):
        n.execute(MoveTo(position=(0.5, 0.0, 0.2)))
    st = n.execute(op)
    assert st.state == "failed" and words in st.reason


def test_blocked_motion_fails():
    n = node("stack")
    p = n.body_pose("cube_red")[0]
    n.execute(MoveTo(position=(p[0], p[1], 0.15)))
    n.execute(SetGripper(width=0.0))
    st = n.execute(MoveTo(position=(p[0], p[1], 0.015), speed=0.1))  # fingers into the cube
    assert st.state == "failed" and ("blocked" in st.reason or "timeout" in st.reason)


def test_rotate_wrist_uses_the_equivalent_turn_inside_limits():
    n = node()
    q7 = n.arm.q()[6]
    assert n.execute(RotateWrist(angle=math.pi)).state == "succeeded"
    turned = (n.arm.q()[6] - q7) % (2 * math.pi)
    assert abs(turned - math.pi) < 0.02
    assert n.execute(RotateWrist(angle=4.0, relative=False)).state == "failed"


def test_teleop_follows_clamped_and_speed_limited():
    n = node()
    n.send(MoveTo(position=(0.5, 0.0, 0.4)), "m")
    n.advance(0.2)
    out = n.handle("robot/teleop", RobotTeleop(seq=1, ee_target=(0.5, 0.2, 0.3), yaw=0.5))
    assert states(out)[-1].command.state == "preempted"
    path = []
    for k in range(90):  # 3 s of teleop at 30 Hz, target beyond the workspace in z
        n.handle("robot/teleop", RobotTeleop(seq=k + 2, ee_target=(0.55, 0.25, 2.0), yaw=0.5))
        for _ in range(3):
            n.advance(0.01)
            path.append(np.array(n.robot_state().ee_pose.position))
    assert n.robot_state().mode == "teleop"
    speeds = np.linalg.norm(np.diff(path, axis=0), axis=1) / 0.01
    assert speeds.max() < n.cfg.teleop_speed * 1.3
    end = path[-1]
    assert np.linalg.norm(end[:2] - (0.55, 0.25)) < 0.01 and abs(end[2] - n.cfg.workspace_max[2]) < 0.01
    R = n.arm.ee()[1]
    assert abs(math.atan2(R[1, 0], R[0, 0]) - 0.5) < 0.03
    _, out = n.send(Home(), "h")
    assert states(out)[-1].command.state == "rejected"  # teleop owns the arm
    n.handle("robot/teleop", RobotTeleop(seq=999, active=False))
    assert n.execute(Home()).state == "succeeded"


def test_clock_modes_speed_and_max():
    n = node(speed=2.0)
    n.tick(100.0)
    n.tick(100.02)  # 20 ms of clock -> 40 ms of sim
    assert n.time == pytest.approx(0.04, abs=1e-6)
    out = n.tick(100.04)
    assert out and all(0.04 < m.stamp <= n.time + 1e-9 for _, m in out)  # stamps are sim time
    m = node(speed="max", max_chunk_s=0.05)
    m.tick(0.0)
    for k in range(1, 11):
        m.tick(k * 0.001)
    assert m.time == pytest.approx(0.5, abs=1e-6)
    assert m.sim_state().real_time_factor > 10


def _trajectory(seed):
    from services.sim_robot.harness import Client

    n = node(seed=seed)
    Client(n).put_in("can", "bowl")
    return n.sim_state()


def test_deterministic_for_a_seed():
    a, b, c = _trajectory(3), _trajectory(3), _trajectory(4)
    assert encode(a) == encode(b)
    assert encode(a) != encode(c)
