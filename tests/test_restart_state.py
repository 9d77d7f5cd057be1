"""What a service keeps across its own restart within one run (issue 7: crash tests): the
simulator's world snapshot and the executor's journal of intents, in-process and fast. The live
SIGKILL tests that rely on them are in tests/test_crash.py."""
from __future__ import annotations

import numpy as np
import pytest

from pipelines.engines.catalog import make_node
from runtime.run_state import run_state_path
from schemas import CommandStatus, Intent, MoveTo, RobotCommand, RobotState, StaticGesture

pytestmark = pytest.mark.reliability


def test_run_state_path_only_under_a_run(tmp_path, monkeypatch):
    monkeypatch.delenv("GB_RUN_ID", raising=False)
    assert run_state_path("x") is None                      # by hand / in-process: nothing kept
    assert run_state_path("x", "") is None
    assert run_state_path("x", str(tmp_path / "f")) == tmp_path / "f"
    monkeypatch.setenv("GB_STATE_DIR", str(tmp_path))
    monkeypatch.setenv("GB_NAMESPACE", "ns1")
    monkeypatch.setenv("GB_RUN_ID", "20260101-000000-42")
    assert run_state_path("bt_executor.journal") == tmp_path / "20260101-000000-42" / "ns1-bt_executor.journal"
    for bad in ("../../etc", ".hidden", "a/b", ""):
        monkeypatch.setenv("GB_RUN_ID", bad)
        assert run_state_path("x") is None


def test_sim_restarts_from_its_snapshot_holding_still(tmp_path):
    from services.sim_robot.harness import Client

    snap = tmp_path / "sim.json"
    sim = make_node("sim_robot", {"scene": "bowl_can", "snapshot": str(snap)})
    client = Client(sim)
    client.pick("can")
    assert sim.arm.held == "can"
    target = (0.45, 0.15, 0.30)
    sim.handle("robot/cmd", RobotCommand(stamp=sim.time, id="carry", op=MoveTo(position=target, speed=0.2)))
    sim.advance(0.3)                                          # killed mid-motion
    assert sim.status.id == "carry" and sim.status.state == "running"
    t_kill, can_kill = sim.time, client.pos("can")
    del sim, client

    sim2 = make_node("sim_robot", {"scene": "bowl_can", "snapshot": str(snap)})
    assert sim2.restored_from is not None and t_kill - 0.11 <= sim2.time <= t_kill  # the clock carries on
    assert sim2.arm.held == "can"                             # still in the gripper, welded
    can = np.array(next(b.pose.position for b in sim2.sim_state().bodies if b.name == "can"))
    assert np.linalg.norm(can - can_kill) < 0.03
    st = sim2.robot_state()
    assert st.command.id == "carry" and st.command.state == "failed"
    assert st.command.reason == "robot restarted during carry: interrupted"
    sim2.advance(0.5)                                         # holds still; the can does not drop
    assert np.linalg.norm(np.array(sim2.robot_state().dq)) < 0.05 and sim2.arm.held == "can"
    out = sim2.handle("robot/cmd", RobotCommand(stamp=sim2.time, id="carry", op=MoveTo(position=target, speed=0.2)))
    assert out[-1][1].command.state == "rejected" and "duplicate" in out[-1][1].command.reason
    assert sim2.execute(MoveTo(position=target, speed=0.2)).state == "succeeded"
    assert sim2.arm.held == "can" and np.linalg.norm(sim2.robot_state().ee_pose.position - np.array(target)) < 0.01
    # without a snapshot setting (in-process, replay) nothing is kept
    assert make_node("sim_robot", {"scene": "bowl_can"}).snapshot_path is None


def _state(stamp, cid, state):
    return RobotState(stamp=stamp, q=[0.0] * 7, command=CommandStatus(id=cid, state=state))


def test_restarted_executor_never_reports_a_finished_intent_again(tmp_path):
    """The bug: a fresh executor whose first robot state showed the last command of an intent
    that had *finished* reported that intent once more, as aborted. With the run's journal it
    knows which intents ended and which were left running."""
    journal = str(tmp_path / "journal")
    ex = make_node("bt_executor", {"journal": journal})
    ex.handle("robot/state", _state(1.0, "boot/c1", "succeeded"))
    out = ex.handle("intent", Intent(stamp=1.1, id="ep1-100", action="stop"))
    assert [(t, getattr(m, "state", None)) for t, m in out][-1] == ("bt/status", "succeeded")
    assert out[0][0] == "robot/stop" and out[0][1].station == "bt_executor"  # the stop sign: the safety channel
    ex.close()

    # restart: the robot still shows the finished intent's last command
    ex2 = make_node("bt_executor", {"journal": journal})
    assert ex2.handle("robot/state", _state(2.0, "ep1-100/c1", "succeeded")) == []
    assert ex2.handle("intent", Intent(stamp=2.1, id="ep1-100", action="stop")) == []   # nor run again
    # an intent that was started and never ended *is* aborted, once, Stop while it still runs
    out = ex2.handle("intent", Intent(stamp=2.2, id="ep2-200", action="teleop"))
    assert out[-1][1].state == "running"
    ex2.close()
    ex3 = make_node("bt_executor", {"journal": journal})
    out = ex3.handle("robot/state", _state(3.0, "ep2-200/c4", "running"))
    assert [(t, getattr(m, "id", None) or m.intent_id) for t, m in out] == [("robot/cmd", "ep2-200/abort"),
                                                                           ("bt/status", "ep2-200")]
    assert out[1][1].state == "failed" and out[1][1].reason == "executor restarted during ep2-200: aborted"
    assert ex3.handle("robot/state", _state(3.1, "ep2-200/c4", "running")) == []
    ex3.close()
    ex4 = make_node("bt_executor", {"journal": journal})         # and never again after that
    assert ex4.handle("robot/state", _state(4.0, "ep2-200/abort", "succeeded")) == []
    assert ex4.handle("robot/state", _state(4.1, "ep1-100/c1", "succeeded")) == []
    # an unfinished intent is reported even when the robot shows none of its commands
    ex4.handle("intent", Intent(stamp=4.2, id="ep3-300", action="teleop"))
    ex4.close()
    ex5 = make_node("bt_executor", {"journal": journal})
    out = ex5.handle("robot/state", _state(5.0, "ep1-100/c1", "succeeded"))
    assert [(m.intent_id, m.state) for _, m in out] == [("ep3-300", "failed")]
    # with a journal, an ended command of an intent this run never started is not ours: nothing
    ex6 = make_node("bt_executor", {"journal": str(tmp_path / "other")})
    assert ex6.handle("robot/state", _state(1.0, "ep9-900/c3", "succeeded")) == []


def test_fuser_drops_a_sentence_whose_frames_stopped():
    """The hand source died (or its link was cut) with the hand in view: the half-seen sentence
    is dropped, not fused with what comes after. A restarted source (its seq starts again) performs
    anew at once; a stream that resumes mid-gesture must see the hand leave first."""
    from tests.fuser_kit import frame, hand_pointing, of, perform, scene, static

    can = (0.45, -0.2, 0.05)
    for restarted in (True, False):
        fuser = make_node("intent_fuser")
        fuser.handle("scene/objects", scene(("can", "soup_can", can), ("bowl", "bowl", (0.5, 0.2, 0.03))))
        fuser.handle("robot/state", RobotState(q=[0.0] * 7))
        hand = hand_pointing((0.9, 0.0, 0.25), (-1.0, 0.0, -0.3))
        out = []
        for k in range(60):                                   # a grab held 1 s, then nothing at all
            out += fuser.handle("hand/frame", frame(k / 60, 100 + k, [hand]))
            out += fuser.handle("gesture/static", static(k / 60, 100 + k, "grab"))
        assert of(out, "sentence")[-1].action == "pick"
        seq = 0 if restarted else 200
        out = fuser.handle("hand/frame", frame(2.5, seq, [hand])) + fuser.handle("gesture/static", static(2.5, seq, "grab"))
        dropped = of(out, "sentence")
        assert [(s.episode_id, s.state) for s in dropped][:1] == [(1, "rejected")]
        assert dropped[0].refusal == "no hand frames for 1.5 s mid-sentence: sentence dropped"
        assert (fuser.episode is not None) == restarted       # a new performance begins at once, or not
        if not restarted:
            out = fuser.handle("hand/frame", frame(2.52, seq + 1, []))     # the hand leaves
            out += fuser.handle("gesture/static", StaticGesture(stamp=2.52, frame_seq=seq + 1))
        out = perform(fuser, [("grab", 0.8, None), ("none", 0.2, None), ("point", 0.8, can)], start=2.6)
        assert [(i.action, i.objects, i.episode_id) for i in of(out, "intent")] == [("pick", ["can"], 2)]


def test_executor_keeps_its_objects_over_a_perception_outage():
    """A 2 s link cut on the robot host stops scene/objects altogether (tests/test_multihost.py):
    objects that were not looked at were not unseen, so they are neither forgotten nor made to be
    confirmed again (which failed the running intent: "objects present is false"). Objects that
    scenes keep leaving out are still forgotten after ``forget_s``."""
    from services.bt_executor.world import World, WorldConfig
    from tests.fuser_kit import scene

    world = World(WorldConfig())
    both = scene(("can", "soup_can", (0.5, 0.0, 0.05)), ("bowl", "bowl", (0.5, 0.2, 0.03)))
    for k in range(10):
        world.update_scene(msgspec_replace(both, stamp=k * 0.1))
    assert {o.id for o in world.objects()} == {"can", "bowl"}
    world.update_scene(msgspec_replace(both, stamp=0.9 + 3.0))          # 3 s without any scene
    assert {o.id for o in world.objects()} == {"can", "bowl"}            # believed at once
    only_bowl = scene(("bowl", "bowl", (0.5, 0.2, 0.03)))
    for k in range(1, 13):
        world.update_scene(msgspec_replace(only_bowl, stamp=3.9 + k * 0.1))
    assert {o.id for o in world.objects()} == {"bowl"}                   # the can, unseen 1.2 s, is gone


def msgspec_replace(msg, **changes):
    import msgspec

    return msgspec.structs.replace(msg, **changes)
