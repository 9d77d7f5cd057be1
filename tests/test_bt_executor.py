"""The behaviour-tree executor against the real simulator and perception, in the closed loop:
preconditions expanded, recovery from a changing world, refusals, idempotence, stop."""
from __future__ import annotations

import math

import pytest

from pipelines.engines.catalog import make_node
from pipelines.engines.closed_loop import ClosedLoop
from pipelines.scenarios import inside_box
from runtime.codec import decode
from schemas import INTENT_ENDED, BtStatus, Intent, RobotCommand



class Rig:
    """sim_robot + pose_source + bt_executor; records bt/status and robot/cmd."""

    def __init__(self, scene: str, seed: int = 0, perception: dict | None = None) -> None:
        self.status: dict[str, list[BtStatus]] = {}
        self.commands: list[RobotCommand] = []
        self.sim = make_node("sim_robot", {"scene": scene, "seed": seed})
        self.executor = make_node("bt_executor")
        self.loop = ClosedLoop(self.sim, [make_node("pose_source", perception or {}), self.executor], tap=self.tap)
        self.loop.run_until(lambda: False, 0.4)

    def tap(self, now, topic, payload):
        if topic == "bt/status":
            msg = decode(payload, BtStatus)
            self.status.setdefault(msg.intent_id, []).append(msg)
        elif topic == "robot/cmd":
            self.commands.append(decode(payload, RobotCommand))

    def final(self, intent_id: str) -> BtStatus | None:
        return (self.status.get(intent_id) or [None])[-1]

    def run(self, action: str, *objects: str, timeout: float = 120.0, during=None, **params) -> BtStatus:
        intent = Intent(stamp=self.loop.now, id=f"{action}-{len(self.status)}", action=action,
                        objects=list(objects), params=params)
        self.loop.publish("intent", intent)
        done = lambda: self.final(intent.id) is not None and self.final(intent.id).state in INTENT_ENDED  # noqa: E731
        if during is not None:
            self.loop.run_until(lambda: done() or during(self), timeout)
        self.loop.run_until(done, timeout)
        self.loop.run_until(lambda: False, 1.0)  # let things settle before judging
        return self.final(intent.id)

    def pos(self, name: str):
        return next(b.pose.position for b in self.sim.sim_state().bodies if b.name == name)

    def inside(self, name: str, container: str) -> bool:
        bodies = {b.name: b for b in self.sim.sim_state().bodies}
        return inside_box(bodies[name], bodies[container])


def test_put_into_occupied_bowl_takes_the_occupant_out_first():
    rig = Rig("occupied_bowl")
    result = rig.run("put", "can", "bowl")
    assert result.state == "succeeded", result.reason
    assert rig.inside("can", "bowl") and not rig.inside("cube", "bowl")
    assert result.plan[0] == "empty bowl"


@pytest.mark.parametrize("seed", [0, 1])
def test_put_into_closed_drawer_opens_it_first(seed):
    rig = Rig("drawer", seed=seed)
    result = rig.run("put", "spam", "drawer")
    assert result.state == "succeeded", result.reason
    assert result.plan[0] == "open drawer"
    assert rig.inside("spam", "drawer")


def test_stack_three_unstacks_nothing_but_stacks_in_order():
    rig = Rig("stack")
    result = rig.run("stack", "cube_red", "cube_green", "cube_blue")
    assert result.state == "succeeded", result.reason
    red, green, blue = (rig.pos(c) for c in ("cube_red", "cube_green", "cube_blue"))
    assert math.dist(red[:2], green[:2]) < 0.02 and math.dist(green[:2], blue[:2]) < 0.02
    assert green[2] == pytest.approx(0.075, abs=0.01) and blue[2] == pytest.approx(0.125, abs=0.01)


def test_swap_can_and_bowl():
    rig = Rig("swap")
    can0, bowl0 = rig.pos("can"), rig.pos("bowl")
    result = rig.run("swap", "can", "bowl")
    assert result.state == "succeeded", result.reason
    assert math.dist(rig.pos("can")[:2], bowl0[:2]) < 0.05
    assert math.dist(rig.pos("bowl")[:2], can0[:2]) < 0.05


def test_object_moved_during_execution_is_followed():
    """Someone moves the can while the arm approaches it: the pick re-plans to the new pose."""
    moved = {}

    def shove(rig):
        if not moved and rig.loop.now > 1.5:
            moved["at"] = rig.loop.now
            body = rig.sim.model.body("can")
            adr = rig.sim.model.jnt_qposadr[body.jntadr[0]]
            rig.sim.data.qpos[adr:adr + 2] += (0.06, 0.08)
        return False

    rig = Rig("bowl_can")
    result = rig.run("put", "can", "bowl", during=shove)
    assert moved and result.state == "succeeded", result.reason
    assert rig.inside("can", "bowl")


def test_ghosts_and_misses_do_not_derail_a_task():
    rig = Rig("bowl_can", perception={"miss_rate": 0.2, "ghost_rate": 0.2, "jitter_m": 0.002, "seed": 3})
    result = rig.run("put", "can", "bowl")
    assert result.state == "succeeded", result.reason
    assert rig.inside("can", "bowl")


def test_vanished_object_is_reported():
    rig = Rig("bowl_can")

    def remove(rig):
        if rig.loop.now > 1.0:
            body = rig.sim.model.body("can")
            adr = rig.sim.model.jnt_qposadr[body.jntadr[0]]
            rig.sim.data.qpos[adr:adr + 3] = (2.0, 2.0, 0.05)  # off the table, out of view
        return False

    result = rig.run("pick", "can", during=remove, timeout=20)
    assert result.state == "failed"
    assert "can" in result.reason


def test_infeasible_intents_are_refused_with_a_reason():
    rig = Rig("bowl_can")
    assert "not in the scene" in rig.run("pick", "teapot").reason
    assert "a potted_meat cannot be the container" in rig.run("put", "can", "spam").reason
    assert "a bowl cannot be the drawer" in rig.run("open", "bowl").reason
    assert "needs the second" in rig.run("swap", "can").reason
    assert not rig.commands


def test_an_intent_id_runs_once_and_stop_halts():
    rig = Rig("bowl_can")
    intent = Intent(stamp=rig.loop.now, id="dup", action="pick", objects=["can"])
    rig.loop.publish("intent", intent)
    rig.loop.run_until(lambda: False, 1.0)
    sent = len(rig.commands)
    rig.loop.publish("intent", intent)  # the same id again: ignored
    rig.loop.run_until(lambda: False, 0.05)
    assert len(rig.commands) == sent
    rig.loop.publish("intent", Intent(stamp=rig.loop.now, id="halt", action="stop"))
    assert rig.final("dup").state == "cancelled"
    assert type(rig.commands[-1].op).__name__ == "Stop"


def test_ambiguous_intent_asks_the_user_to_take_over_and_teleop_hands_back():
    from schemas import IntentAlternative, RobotTeleop
    from tests.fuser_kit import frame, hand_pointing

    teleop = []
    rig = Rig("bowl_can")
    intent = Intent(stamp=rig.loop.now, id="amb", action="pick", objects=["can"], target_object="can",
                    confidence=0.6, alternatives=[IntentAlternative(action="pick", target_object="spam", confidence=0.55)])
    rig.loop.publish("intent", intent)
    assert rig.final("amb").state == "refused" and "take over" in rig.final("amb").reason
    tap = rig.loop.tap
    rig.loop.tap = lambda now, t, p: (teleop.append(decode(p, RobotTeleop)) if t == "robot/teleop" else None, tap(now, t, p))
    ee0 = rig.sim.robot_state().ee_pose.position
    for i in range(90):  # the palm moves 10 cm toward -y over 1.5 s
        palm = (0.9, -0.1 * i / 89, 0.25)
        rig.loop.publish("hand/frame", frame(rig.loop.now, i, [hand_pointing(palm, (-1.0, 0.0, -0.2))]))
        rig.loop.run_until(lambda: False, 1 / 60)
    rig.loop.run_until(lambda: False, 1.0)
    assert teleop and all(t.active for t in teleop)
    assert rig.sim.robot_state().mode == "teleop"
    moved = rig.sim.robot_state().ee_pose.position[1] - ee0[1]
    assert moved < -0.08  # scale 1.5 x 10 cm, limited by the workspace and speed clamps
    rig.loop.publish("intent", Intent(stamp=rig.loop.now, id="back", action="teleop", active=False))
    rig.loop.run_until(lambda: False, 0.2)
    assert teleop[-1].active is False and rig.sim.robot_state().mode == "idle"


def test_a_slip_in_transport_is_regrasped():
    """The can slips out of the gripper on its way to the bowl: the tree picks it up again."""
    slipped = {}

    def slip(rig):
        arm = rig.sim.arm
        if not slipped and arm.held == "can" and rig.pos("can")[2] > 0.15:
            arm.unweld()
            arm.set_gripper(0.08)  # the fingers let go as well
            slipped["at"] = rig.loop.now
        return False

    rig = Rig("bowl_can")
    result = rig.run("put", "can", "bowl", during=slip)
    assert slipped, "the can was never carried high enough to drop"
    assert result.state == "succeeded", result.reason
    assert rig.inside("can", "bowl")
    assert result.plan.count("pick can") >= 2  # picked again after the slip


def test_a_grammar_that_disagrees_with_the_builders_is_refused_naming_both_sides(tmp_path):
    from runtime.config import ConfigError
    from schemas.actions import grammar_path

    text = grammar_path().read_text().replace("  tidy:", "  juggle:")
    path = tmp_path / "grammar.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as refused:
        make_node("bt_executor", {"grammar": str(path), "journal": ""})
    message = str(refused.value)
    assert "grammar action(s) without a builder: juggle" in message
    assert "builder(s) without a grammar entry: tidy" in message


def test_a_command_lost_on_the_way_is_planned_again():
    """A link cut just as the executor sends a command: the robot never hears of it and its states
    go on without it. After command_lost_s of the robot's time the motion re-plans and sends
    again (a three-host run once waited 90 s on such a command); a command the robot mentions is
    waited for however long it runs."""
    from schemas.robot import CommandStatus, Home, RobotState
    from services.bt_executor.behaviours import Motion, Run
    from services.bt_executor.world import World, WorldConfig

    world = World(WorldConfig())
    run = Run(world, "ep1")
    motion = Motion("go home", run, lambda: [lambda w: Home()])
    world.update_robot(RobotState(stamp=1.0, q=[0.0] * 7, seq=1))
    motion.tick_once()
    assert [c.id for c in run.outbox] == ["ep1/c1"]
    for k, t in enumerate((1.2, 1.4, 1.5), start=2):     # the robot carries on, c1 never in its states
        world.update_robot(RobotState(stamp=t, q=[0.0] * 7, seq=k))
        motion.tick_once()
    assert [c.id for c in run.outbox] == ["ep1/c1"]     # not yet: within command_lost_s
    world.update_robot(RobotState(stamp=1.6, q=[0.0] * 7, seq=5))
    motion.tick_once()                                   # lost: the recipe starts again ...
    assert "never reached the robot" in motion.feedback_message
    motion.tick_once()                                   # ... and sends its step anew
    assert [c.id for c in run.outbox] == ["ep1/c1", "ep1/c2"]
    world.update_robot(RobotState(stamp=1.61, q=[0.0] * 7, seq=6, command=CommandStatus(id="ep1/c2", state="running")))
    for k in range(20):                                  # heard of: waited for as long as it runs
        world.update_robot(RobotState(stamp=2.0 + k, q=[0.0] * 7, seq=7 + k))
        motion.tick_once()
    assert len(run.outbox) == 2
