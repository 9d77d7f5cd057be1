"""Robot states that overtake one another on the bus: readers keep the newest (runtime/ordering.py).

A stop's answer can reach a reader before a periodic state the robot published just before it (the
stop goes at real-time priority and is answered on the bus's thread). The states here are the
real simulator's, delivered late the way the bus can deliver them."""
from __future__ import annotations

from pipelines.engines.catalog import make_node
from schemas import MoveTo, RobotState
from schemas.robot import Stop
from services.viewer.node import Viewer


def running_then_stopped():
    """(a state of a running MoveTo, the states the robot sent after it up to its stop's answer)."""
    sim = make_node("sim_robot", {"scene": "default", "backend": "kinematic", "snapshot": ""})
    cid, _ = sim.send(MoveTo(position=(0.5, 0.2, 0.3)))
    sim.run_until(lambda: sim.status.state == "running", 1.0)
    running = sim.robot_state()
    assert running.command.id == cid and running.command.state == "running"
    after = [m for _, m in sim.advance(0.02) + sim.send(Stop())[1] if isinstance(m, RobotState)]
    assert after[-1].mode == "stopped" and after[-2].command.state == "preempted"
    assert [m.seq for m in [running, *after]] == sorted({m.seq for m in [running, *after]})  # counted, in order
    return cid, running, after


def test_the_executor_keeps_the_stop_it_saw_over_a_running_state_that_arrives_after_it():
    cid, running, after = running_then_stopped()
    executor = make_node("bt_executor")
    for msg in after:
        executor.handle("robot/state", msg)
    newest = executor.world.robot
    assert executor.handle("robot/state", running) == []  # no tick on a state that is not the arm now
    assert executor.world.robot is newest and executor.world.robot.mode == "stopped"
    assert executor.world.command_log[cid].state == "preempted"  # not back to "running"
    assert executor.service_status() == {"stale_robot_states": 1}


def test_an_ended_command_in_a_late_state_is_still_logged_and_a_robot_back_in_time_is_believed():
    cid, running, after = running_then_stopped()
    executor = make_node("bt_executor")
    executor.handle("robot/state", after[-1])
    for msg in after[:-1]:  # all overtaken by the stop's answer; the preemption of cid is still a fact
        executor.handle("robot/state", msg)
    assert executor.world.robot.mode == "stopped" and executor.world.command_log[cid].state == "preempted"
    later = RobotState(stamp=after[-1].stamp + 2.0, q=running.q, seq=1)  # a robot restarted, counting anew
    executor.handle("robot/state", later)
    assert executor.world.robot is later
    back = RobotState(stamp=later.stamp - 1.5, q=running.q, seq=1)  # more than 1 s back: a new run
    executor.handle("robot/state", back)
    assert executor.world.robot is back


def test_the_fuser_and_the_viewer_ignore_a_late_state():
    _, running, after = running_then_stopped()
    fuser = make_node("intent_fuser")
    viewer = Viewer()
    for msg in after:
        fuser.handle("robot/state", msg)
        viewer.draw("robot/state", msg)
    fuser.handle("robot/state", running)
    assert fuser.robot is after[-1]
    assert viewer.draw("robot/state", running) == []
    assert fuser.robot_order.stale == viewer.robot_order.stale == 1
