"""Handing the held object to the user's open palm: the gesture (an open hand held out palm up)
and the behaviour (brought above the palm, let go when the hand closes, kept when the hand is
withdrawn), on the real fuser, executor, perception and simulator. End to end with the simulated
operator: data/scenarios/hand_over.yaml in test_scenarios."""
from __future__ import annotations

import math

import msgspec
import pytest

from pipelines.engines.catalog import make_node
from schemas import INTENT_ENDED, Intent, RobotState
from tests.fuser_kit import frame, hand_pointing, of, perform, scene
from tests.test_bt_executor import Rig

PALM = (0.65, 0.0, 0.22)
UP = (0.0, 0.0, 1.0)


def test_an_open_palm_held_up_asks_for_what_the_robot_holds():
    fuser = make_node("intent_fuser")
    fuser.handle("robot/state", RobotState(q=[0.0] * 7, holding="spam"))
    out = perform(fuser, [("none", 0.5, None), ("five", 1.0, None, UP)])
    intents = of(out, "intent")
    assert [(i.action, i.objects) for i in intents] == [("hand_over", ["spam"])]
    assert intents[0].stamp < 1.25  # immediate: while the hand is held out, not when it leaves


def test_an_object_pointed_at_before_is_the_one_handed_over():
    fuser = make_node("intent_fuser")
    fuser.handle("scene/objects", scene(("can", "soup_can", (0.45, -0.2, 0.05)), ("spam", "potted_meat", (0.65, 0.0, 0.04))))
    fuser.handle("robot/state", RobotState(q=[0.0] * 7))
    out = perform(fuser, [("none", 0.5, None), ("point", 0.8, (0.45, -0.2, 0.05)), ("none", 0.2, None),
                          ("five", 1.0, None, UP)])
    assert [(i.action, i.objects) for i in of(out, "intent")] == [("hand_over", ["can"])]


def test_an_open_palm_held_up_with_nothing_held_nor_pointed_is_refused():
    fuser = make_node("intent_fuser")
    fuser.handle("robot/state", RobotState(q=[0.0] * 7))
    out = perform(fuser, [("none", 0.5, None), ("five", 1.0, None, UP)])
    assert of(out, "intent") == []
    assert of(out, "sentence")[-1].refusal == "hand_over needs the object"


class Hand:
    """The user's right hand held out palm up at PALM, closing (grab) ``close_after`` s after the
    spam arrived over it, gone from ``gone_at`` on; published at 60 Hz while the rig runs."""

    def __init__(self, rig: Rig, close_after: float = math.inf, gone_at: float = math.inf) -> None:
        self.rig, self.close_after, self.gone_at, self.seq = rig, close_after, gone_at, 0
        self.arrived_at = self.closed_at = None

    def step(self) -> None:
        loop = self.rig.loop
        hands = []
        spam = self.rig.pos("spam")
        if self.arrived_at is None and math.dist(spam[:2], PALM[:2]) < 0.02 and spam[2] > PALM[2]:
            self.arrived_at = loop.now
        if loop.now < self.gone_at:
            grab = 1.0 if self.arrived_at is not None and loop.now >= self.arrived_at + self.close_after else 0.0
            hands = [msgspec.structs.replace(hand_pointing(PALM, (-1.0, 0.0, 0.0), normal=UP), grab_strength=grab)]
            self.closed_at = self.closed_at or (loop.now if grab else None)
        self.seq += 1
        loop.publish("hand/frame", frame(loop.now, self.seq, hands))
        loop.run_until(lambda: False, 1 / 60)

    def run(self, intent: Intent, timeout: float = 60.0):
        self.step()  # held out before the gesture that asks for the object ends
        self.rig.loop.publish("intent", msgspec.structs.replace(intent, stamp=self.rig.loop.now))
        end = self.rig.loop.now + timeout
        while self.rig.loop.now < end and not (self.rig.final(intent.id) and self.rig.final(intent.id).state in INTENT_ENDED):
            self.step()
        for _ in range(60):  # a second more: the let-go settles
            self.step()
        return self.rig.final(intent.id)


def holding_rig() -> Rig:
    rig = Rig("bowl_can")
    assert rig.run("pick", "spam").state == "succeeded"
    return rig


def test_the_object_is_let_go_of_over_the_palm_when_the_hand_closes():
    rig = holding_rig()
    hand = Hand(rig, close_after=1.0)
    result = hand.run(Intent(stamp=rig.loop.now, id="give", action="hand_over"))
    assert result.state == "succeeded", result.reason
    assert result.plan == ["bring spam to the hand", "let go of spam"]
    assert rig.sim.robot_state().holding is None
    assert math.dist(rig.pos("spam")[:2], PALM[:2]) < 0.05
    released = next(c for c in rig.commands if type(c.op).__name__ == "Release")
    # it waited for the hand to close, and let go then, not at the timeout (4 s after arriving)
    assert hand.closed_at <= released.stamp < hand.closed_at + 0.5


def test_a_withdrawn_hand_gets_nothing_and_the_robot_keeps_the_object():
    rig = holding_rig()
    hand = Hand(rig, gone_at=rig.loop.now + 1.0)
    result = hand.run(Intent(stamp=rig.loop.now, id="give", action="hand_over"))
    assert result.state == "failed" and "withdrawn" in result.reason
    assert rig.sim.robot_state().holding == "spam"


@pytest.mark.parametrize("palm, reason", [(None, "no hand held out"), ((1.05, 0.0, 0.22), "out of reach")])
def test_no_hand_or_one_out_of_reach_is_refused(palm, reason):
    rig = holding_rig()
    if palm is not None:
        rig.loop.publish("hand/frame", frame(rig.loop.now, 1, [hand_pointing(palm, (-1.0, 0.0, 0.0), normal=UP)]))
    assert reason in rig.run("hand_over").reason
    assert rig.sim.robot_state().holding == "spam"
