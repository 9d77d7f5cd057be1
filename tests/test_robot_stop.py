"""The robot's stop path and limits (issue 11): a stop that nothing delays, limits on every
command, every refusal reported with its id; and a bounded run of the command-stream fuzzer
(pipelines/bench/robot_fuzz.py; the long run is ``gesturebot bench robot_fuzz``).

Driven in-process in sim time through the adapter's code path (runtime/inbox.py, runtime/service.deliver,
the Dispatcher), so every figure is deterministic."""
from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from pipelines.bench.robot_fuzz import CASES, FLOOD, STILL, Harness, run
from runtime import inbox as inbox_module
from runtime.codec import encode
from runtime.inbox import Inbox
from schemas.robot import Home, MoveJoints, MoveTo, Push, RobotCommand, Stop, StopRequest, Tilt
from services.sim_robot import panda
from services.sim_robot.node import SimRobotConfig, SimRobotNode
from services.sim_robot.protocol import Limits

CHATTER_STATE = Path(__file__).parent / "data" / "stop_chatter_state.json"

pytestmark = pytest.mark.reliability


@pytest.fixture
def h():
    return Harness()


def moving(h: Harness, cmd_id: str = "m", target=(0.55, 0.25, 0.2)) -> None:
    h.command(MoveTo(position=target, speed=0.5), cmd_id)
    h.step(0.5)
    assert h.speed() > 0.1 and h.statuses[cmd_id] == "running"


def test_a_stop_overtakes_a_flood_and_what_it_overtook_never_runs(h):
    moving(h)
    for i in range(FLOOD):
        h.command(MoveTo(position=(0.4, -0.2 + 0.4 * i / FLOOD, 0.3)), f"f{i}")
    h.command(Stop(), "halt")
    seen = len(h.order)
    assert h.pump(until="halt") is not None
    assert h.order[seen:seen + 2] == [("m", "preempted"), ("halt", "succeeded")]  # before any refusal
    assert h.statuses["halt"] == "succeeded" and h.statuses["m"] == "preempted"
    queued = h.node.cfg.command_queue
    overtaken = [f"f{i}" for i in range(queued)]
    assert all(h.statuses[c] == "rejected" for c in overtaken)  # they arrived before the stop
    assert all(h.statuses[f"f{i}"] == "rejected" for i in range(queued, FLOOD))  # refused at once: queue full
    assert h.inbox.counts["overtaken"] == queued and h.inbox.counts["overflow"] == FLOOD - queued
    assert h.still_within(0.2)
    q = h.node.arm.q()
    h.step(0.5)
    assert np.abs(h.node.arm.q() - q).max() < 1e-3 and not h.unanswered()


def test_a_stop_from_any_station_overtakes_queued_commands(h):
    """robot/stop (the stop key, the viewer) halts like a Stop command and preempts what is queued."""
    moving(h)
    for i in range(5):
        h.command(MoveTo(position=(0.4, 0.1 * i - 0.2, 0.3)), f"q{i}")
    h.inbox.put("robot/stop", encode(StopRequest(stamp=h.time, station="viewer")))
    h.pump()
    assert h.node.mode == "stopped" and h.node.status.id.startswith("stop:viewer@")
    assert h.statuses["m"] == "preempted" and all(h.statuses[f"q{i}"] == "rejected" for i in range(5))
    assert all("overtaken by a stop" in h.reasons[f"q{i}"] for i in range(5))
    assert h.still_within(0.2)


def test_a_stop_with_a_reused_id_is_still_a_stop(h):
    h.command(Home(), "same")
    h.step(0.2)
    moving(h, "m2")
    h.command(Stop(), "same")
    h.pump()
    assert h.node.status.id == "same" and h.node.status.state == "succeeded" and h.node.mode == "stopped"
    assert h.statuses["m2"] == "preempted"
    assert h.still_within(0.2)
    h.command(Stop(), "same")  # and again
    h.pump()
    assert h.node.mode == "stopped" and h.node.status.state == "succeeded"


def test_planning_gives_way_to_a_waiting_stop(h):
    h.command(MoveTo(position=(0.7, -0.3, 0.1), speed=0.5), "long")
    h.pump()
    h.command(Stop(), "halt")  # waiting in the inbox while the controller would plan "long"
    h.node.advance(h.node.control_dt)
    assert h.node.motion.traj is None  # planning abandoned at its first sample
    h.pump()
    assert h.statuses["long"] == "preempted" and h.statuses["halt"] == "succeeded"


def test_stop_during_teleoperation_holds_until_released(h):
    for k in range(60):
        if k % 3 == 0:
            h.teleop((0.7, 0.3, 0.2))
        h.step(h.node.control_dt)
    assert h.node.robot_state().mode == "teleop" and h.speed() > 0.05
    h.command(Stop(), "halt")
    h.pump()

    def stream():
        if round(h.time / h.node.control_dt) % 3 == 0:
            h.teleop((0.4, -0.3, 0.4))
    t0 = h.time
    while h.speed() >= STILL:
        assert h.time - t0 <= 0.2
        stream()
        h.step(h.node.control_dt)
    q = h.node.arm.q()
    for _ in range(50):  # the stream goes on: the arm stays where it stopped
        stream()
        h.step(h.node.control_dt)
    assert np.abs(h.node.arm.q() - q).max() < 1e-3 and "teleop ignored" in h.node.faults[0]
    h.teleop((0.4, -0.3, 0.4), active=False)
    h.pump()
    for _ in range(30):
        stream()
        h.step(h.node.control_dt)
    assert h.node.robot_state().mode == "teleop" and np.abs(h.node.arm.q() - q).max() > 0.01  # re-armed


@pytest.mark.parametrize("backend", ["mujoco", "kinematic"])
def test_teleop_toward_a_target_outside_the_box_stays_inside_within_the_speed_limit(backend):
    """Fuzz sequence 40 (kinematic): teleop toward a target below the table ran one cycle ahead at
    2-3x the joint speed limit on an exact servo, and its per-joint clipped steps drifted out of the
    box. Now no step goes further out and no joint faster than its limit."""
    h = Harness(backend=backend)
    fastest = 0.0
    for k in range(300):
        if k % 3 == 0:
            h.teleop((0.8, -0.1, -0.3) if k < 150 else (0.95, 0.6, 0.3))
        h.step(h.node.control_dt)
        fastest = max(fastest, h.speed())
    assert h.max_excess < 1e-3 and h.node.robot_state().mode == "teleop"
    assert fastest <= float(np.max(panda.V_MAX)) * h.node.cfg.vel_scale * 1.1


def test_the_teleop_dead_man_brakes_the_arm(h):
    for k in range(45):
        if k % 3 == 0:
            h.teleop((0.7, 0.3, 0.2))
        h.step(h.node.control_dt)
    assert h.speed() > 0.05
    h.step(h.node.cfg.teleop_timeout_s)  # no more teleop messages
    assert h.still_within(0.2)
    assert "teleop timed out" in h.node.faults[0]
    h.command(Home(), "after")  # commands are taken again
    h.step(0.05)
    assert h.statuses["after"] in ("accepted", "running")


@pytest.mark.parametrize("brake_torque_scale, settles", [(4.0, True), (1.0, False)])
def test_a_stop_that_saturates_a_servo_ends_still_with_the_brakes_on(brake_torque_scale, settles):
    """Fuzz sequence 291's stop (a push at table height): braking from 0.34 rad/s saturates joint 1's
    servo, a clamped (so explicitly integrated) damper at KV x dt / inertia ~3.4 > 2; held at the
    torque limits it chatters at +-87 N m for ever (the case with 1.0), with the brakes on it is
    still at once. A new command releases them."""
    saved = json.loads(CHATTER_STATE.read_text())
    node = SimRobotNode(SimRobotConfig(scene="stack", seed=250, snapshot="", brake_torque_scale=brake_torque_scale))
    arm, m, d = node.arm, node.model, node.data
    m.actuator_forcerange[arm.fact] = saved["finger_forcerange"]
    mujoco.mj_setState(m, d, np.array(saved["state"]), saved["spec"])
    mujoco.mj_forward(m, d)
    arm.q_des, arm.dq_des = np.array(saved["q_des"]), np.array(saved["dq_des"])
    node.stop("halt")
    speeds = []
    for _ in range(50):
        q0 = arm.q()
        node.advance(node.control_dt)
        speeds.append(float(np.abs(arm.q() - q0).max()) / node.control_dt)
    assert (max(speeds[20:]) < STILL) == settles, speeds
    if settles:
        assert arm.braked
        node.send(MoveTo(position=(0.5, 0.0, 0.3), speed=0.3))
        node.advance(0.3)
        assert not arm.braked and node.status.state == "running"


def test_the_inbox_bounds_what_waits_to_be_answered():
    """A flood faster than the node answers: refusals wait up to MAX_REFUSAL_BYTES, the rest are
    counted and dropped; a stop still goes first and overtakes; its time in the inbox is in the stats."""
    box = Inbox(SimpleNamespace(urgent=SimRobotNode.urgent, inbox_bounds={"robot/cmd": 2},
                                urgent_overtakes=("robot/cmd",)))
    cmd = encode(RobotCommand(id="x" * 1000, op=Home()))
    room = inbox_module.MAX_REFUSAL_BYTES // len(cmd)
    for _ in range(2 + room + 10):
        box.put("robot/cmd", cmd)
    assert box.counts["overflow"] == room + 10 and box.counts["unanswered"] == 10
    box.put("robot/cmd", encode(RobotCommand(id="halt", op=Stop())))
    topic, payload, refusal = box.get(0.0)
    assert refusal is None and b"halt" in payload
    assert box.counts["overtaken"] == 2 and box.counts["unanswered"] == 12  # no room left for their answers
    rest = list(iter(lambda: box.get(0.0), None))
    assert len(rest) == room and all(r[2].startswith("queue full") for r in rest)


def test_a_stop_is_served_on_the_putting_thread_with_the_node_held_off():
    """With the adapter's ``serve_urgent`` a stop is handed over on the bus's thread at once (not
    queued), after overtaking what waits; meanwhile ``urgent_waiting`` holds long work off, and
    ``wait_urgent_served`` returns once it is answered; its time is in the stats."""
    box = Inbox(SimpleNamespace(urgent=SimRobotNode.urgent, urgent_overtakes=("robot/cmd",)))
    served = []

    def serve(item):
        served.append((item, box.urgent_waiting(), threading.current_thread()))
        return time.monotonic()

    box.serve_urgent = serve
    box.put("robot/cmd", encode(RobotCommand(id="go", op=Home())))
    box.put("robot/cmd", encode(RobotCommand(id="halt", op=Stop())))
    [(item, waiting, thread)] = served
    assert b"halt" in item[1] and item[2] is None and waiting and thread is threading.current_thread()
    box.wait_urgent_served()
    assert not box.urgent_waiting()
    assert box.stats()["urgent_path"]["n"] == 1 and box.counts["overtaken"] == 1
    topic, payload, refusal = box.get(0.0)
    assert b"go" in payload and refusal.startswith("overtaken by a stop")
    assert box.get(0.0) is None


def test_a_tick_gives_way_to_a_waiting_stop_and_keeps_its_time(h):
    """A stop waiting in the inbox ends the physics tick after one control cycle (the adapter
    hands it over at once); the sim time left is carried into the next tick."""
    node = h.node
    node.cfg.speed = 1.0
    node.tick(100.0)
    h.command(Stop(), "halt")  # waits: the adapter has not taken it yet
    t0 = node.time
    node.tick(100.0 + node.cfg.max_chunk_s)
    assert node.time == pytest.approx(t0 + node.control_dt)
    h.pump()
    node.tick(100.0 + node.cfg.max_chunk_s)  # no clock time passed: the rest of the last one
    assert node.time == pytest.approx(t0 + node.cfg.max_chunk_s)


def test_non_finite_commands_are_refused_with_their_id(h):
    h.command(MoveTo(position=(math.nan, 0.0, 0.3)), "nan")  # the decoder refuses it: the node still answers
    h.command(Tilt(angle=math.inf), "inf")
    h.pump()
    assert h.statuses == {"nan": "rejected", "inf": "rejected"}
    assert "$.op.position[0]" in h.reasons["nan"] and "$.op.angle" in h.reasons["inf"]  # naming the field
    st = h.node.handle("robot/cmd", RobotCommand(id="x", op=MoveTo(position=(0.5, math.nan, 0.3))))
    assert st[-1][1].command.state == "rejected" and "finite" in st[-1][1].command.reason  # in-process too


@pytest.mark.parametrize("first, op, words", [
    (None, MoveJoints(q=[2.5, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]), "leaves the workspace box"),
    (MoveTo(position=(0.35, 0.0, 0.05)), Push(direction=(-1.0, 0.0, 0.0), distance=0.4), "outside the workspace box"),
    (None, Push(direction=(1.0, 0.0, 0.0), distance=1e6), "distance"),
    (None, Tilt(angle=1e6), "beyond one turn"),
])
def test_a_command_that_would_leave_the_workspace_is_refused(h, first, op, words):
    if first is not None:
        h.command(first, "first")
        h.step(3.0)
        assert h.statuses["first"] == "succeeded"
    q0 = h.node.arm.q()
    h.command(op, "probe")
    h.step(0.3)
    assert h.statuses["probe"] == "rejected" and words in h.reasons["probe"]
    assert np.abs(h.node.arm.q() - q0).max() < 0.01  # nothing moved


def test_the_controller_stops_a_motion_that_leaves_the_box(h):
    h.command(MoveTo(position=(0.6, 0.0, 0.2), speed=0.5), "m")
    h.step(0.3)
    cfg = h.node.cfg
    ee = h.node.arm.ee()[0]  # the box shrinks under the running motion: now it is heading out
    h.node.limits = Limits(cfg.workspace_min, (ee[0] + 0.01, 0.55, 0.6), h.node.arm.ik.fk, cfg.path_joint_margin,
                           cfg.path_box_tolerance, cfg.watch_box_margin, cfg.watch_joint_margin)
    h.step(1.0)
    st = h.node.status
    assert st.id == "m" and st.state == "failed" and "left the workspace" in st.reason
    assert h.still_within(0.3)


def test_joint_targets_near_a_limit_are_refused_before_moving(h):
    q = panda.READY.copy()
    q[6] = panda.Q_MAX[6] - 0.001
    h.command(MoveJoints(q=q.tolist()), "edge")
    h.step(0.1)
    assert h.statuses["edge"] == "rejected" and "joint 7" in h.reasons["edge"]


def test_command_stream_fuzz_bounded_run():
    """A few seconds of the fuzzer: every case at least once; every stop acknowledged, the arm
    still and staying still after it, no motion ending outside the box, every command answered."""
    result = run(12, seed=1, per_node=6)
    assert not result["failures"], result["failures"][:3]
    assert set(result["cases"]) == set(CASES)
    assert result["motions_ending_outside"] == 0 and result["unanswered"] == 0
    assert result["max_outside_mm"] <= 20  # the watch's margin: never further out at any cycle


def test_a_stop_during_a_fast_move_to_the_edge_of_the_box_ends_inside_it():
    """A short move at full speed down to just above the table (the box's floor): unbounded, a stop
    at its fastest braked the EE ~2 cm below the floor (the brake ramps down along the joint
    velocity, farther than the move's own deceleration). Planned motions are slowed until a stop
    anywhere along them ends inside the box, give or take the path's tolerance. (The kinematic
    world: exact joints, no table to stop the arm, so where the brake ends is the plan's alone.)"""
    cfg = SimRobotConfig(backend="kinematic", snapshot="")
    floor = cfg.workspace_min[2]
    for k in range(1, 8):
        node = SimRobotNode(cfg)
        assert node.execute(MoveTo(position=(0.525, 0.26, floor + 0.04), speed=0.5)).state == "succeeded"
        cid, _ = node.send(MoveTo(position=(0.525, 0.26, floor + 0.002), speed=1.0))
        node.run_until(lambda: node.status.state == "running", 1.0)
        node.advance(0.015 * k)  # a stop at 15..105 ms into it
        node.send(Stop())
        node.advance(0.3)
        assert np.abs(node.arm.dq()).max() < 0.01
        assert node.arm.ee()[0][2] >= floor - cfg.path_box_tolerance - 0.002, k
        node.close()
