"""Safety limits on the robot side: unsafe commands are refused with a reason, teleoperation is
clamped, and a stop (gesture intent or the stop key) starts braking in its handler and the arm is still
within 0.2 s."""
from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from pipelines.engines.catalog import make_node
from runtime.bus import Bus
from runtime.codec import decode
from runtime.service import run
from schemas import MoveJoints, MoveTo, Push, RobotState, RobotTeleop, Stop, Tilt

pytestmark = pytest.mark.reliability


@pytest.fixture
def sim():
    node = make_node("sim_robot", {"scene": "bowl_can"})
    node.advance(0.2)
    return node


@pytest.mark.parametrize("op, reason", [
    (MoveTo(position=(1.5, 0.0, 0.3)), "outside the workspace"),
    (MoveTo(position=(0.5, 0.0, 0.3), speed=3.0), "m/s"),
    (MoveJoints(q=[0.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0]), "outside their limits"),
    (Tilt(angle=1.0, speed=20.0), "rad/s"),
    (Push(direction=(1.0, 0.0, 0.0), distance=0.1, speed=2.0), "m/s"),
])
def test_unsafe_commands_are_refused_with_a_reason(sim, op, reason):
    q0 = list(sim.robot_state().q)
    status = sim.execute(op, timeout=2.0)
    assert status.state == "rejected" and reason in status.reason
    sim.advance(0.2)
    assert np.allclose(sim.robot_state().q, q0, atol=1e-3)  # nothing moved


def test_teleoperation_is_clamped_to_the_workspace_and_speed(sim):
    box_lo, box_hi = np.array(sim.cfg.workspace_min), np.array(sim.cfg.workspace_max)
    path = []
    for i in range(200):  # asks for a point 2 m away, 2 s long
        sim.handle("robot/teleop", RobotTeleop(stamp=sim.time, seq=i, ee_target=(2.5, 0.0, 0.3)))
        sim.advance(0.01)
        path.append(np.array(sim.robot_state().ee_pose.position))
    path = np.array(path)
    assert np.all(path <= box_hi + 0.01) and np.all(path >= box_lo - 0.01)
    speeds = np.linalg.norm(np.diff(path, axis=0), axis=1) / 0.01
    assert speeds.max() <= sim.cfg.teleop_speed * 1.2


def test_stop_brakes_at_once_and_the_arm_is_still_within_200_ms(sim):
    sim.send(MoveTo(position=(0.5, 0.25, 0.2), speed=0.5))
    sim.advance(0.5)
    moving = float(np.abs(sim.arm.dq()).max())
    assert moving > 0.1  # it was moving
    _, out = sim.send(Stop())
    assert out[-1][1].command.state == "succeeded" and out[-1][1].mode == "stopped"  # acknowledged in its handler
    sim.advance(2 * sim.control_dt)  # the first cycle continues at the measured speed, then it brakes
    assert float(np.abs(sim.arm.dq_des).max()) < moving
    assert sim.run_until(lambda: float(np.abs(sim.arm.dq()).max()) < 0.01, timeout=0.2)
    held = sim.arm.q()
    sim.advance(0.5)
    assert np.abs(sim.arm.q() - held).max() < 1e-3 and sim.robot_state().mode == "stopped"


def test_the_stop_key_halts_the_robot_over_the_bus(bus_config):
    node = make_node("sim_robot", {"scene": "bowl_can"})
    stop, ready = threading.Event(), threading.Event()
    thread = threading.Thread(target=run, args=(node, bus_config), kwargs=dict(clock="wall", stop=stop, ready=ready))
    thread.start()
    modes = []
    try:
        ready.wait(20)
        with Bus(bus_config) as bus:
            bus.subscribe_topic("robot/state", lambda t, p: modes.append(decode(p, RobotState).mode))
            env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port))
            out = subprocess.run([sys.executable, "-m", "pipelines.cli", "stop"], env=env, capture_output=True,
                                 text=True, timeout=60)
            assert out.returncode == 0, out.stderr
            deadline = time.monotonic() + 10
            while "stopped" not in modes and time.monotonic() < deadline:
                time.sleep(0.05)
        assert "stopped" in modes
    finally:
        stop.set()
        thread.join(20)
