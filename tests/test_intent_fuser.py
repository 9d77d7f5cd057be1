"""The intent fuser on synthetic gesture streams: episodes, activation, deixis, slots, context."""
from __future__ import annotations

import math

import pytest

from pipelines.catalog import make_node
from runtime.config import ConfigError
from schemas import BtStatus, RobotState
from tests.fuser_kit import of, perform, scene

SCENE = scene(("can", "soup_can", (0.45, -0.2, 0.05)), ("bowl", "bowl", (0.5, 0.2, 0.03)),
              ("spam", "potted_meat", (0.65, 0.0, 0.04)), ("drawer", "drawer", (0.45, -0.45, 0.1)))


@pytest.fixture
def fuser():
    node = make_node("intent_fuser")
    node.handle("scene/objects", SCENE)
    node.handle("robot/state", RobotState(q=[0.0] * 7))
    return node


def objects_at(name):
    return next(o.pose.position for o in SCENE.objects if o.id == name)


def test_grab_then_point_is_pick(fuser):
    out = perform(fuser, [("grab", 0.8, None), ("none", 0.2, None), ("point", 0.8, objects_at("can"))])
    intents = of(out, "intent")
    assert [(i.action, i.objects) for i in intents] == [("pick", ["can"])]
    assert intents[0].id.startswith("ep1-")
    assert of(out, "deixis")[-1].target_object == "can"
    assert of(out, "sentence")[-1].state == "complete"


def test_gesture_below_hold_time_does_not_activate(fuser):
    out = perform(fuser, [("grab", 0.2, None), ("point", 0.8, objects_at("can"))])
    assert of(out, "intent") == []
    assert "no action gesture" in of(out, "feedback")[-1].text


def test_action_gesture_is_the_one_with_most_evidence_not_the_first(fuser):
    # a brief accidental "four" before a long "pinch": pinch wins whatever the order
    out = perform(fuser, [("four", 0.4, None), ("pinch", 1.0, None), ("point", 0.8, objects_at("can")),
                          ("point", 0.0, None), ("none", 0.2, None), ("point", 0.8, objects_at("bowl"))])
    assert [(i.action, i.objects) for i in of(out, "intent")] == [("put", ["can", "bowl"])]


def test_same_gesture_means_place_when_holding(fuser):
    fuser.handle("robot/state", RobotState(q=[0.0] * 7, holding="can"))
    target = (0.55, 0.1, 0.0)
    out = perform(fuser, [("grab", 0.8, None), ("none", 0.2, None), ("point", 0.8, target)])
    (intent,) = of(out, "intent")
    assert intent.action == "place"
    assert math.dist(intent.target_location[:2], target[:2]) < 0.03


def test_put_held_object_into_bowl_uses_the_gripper_content(fuser):
    fuser.handle("robot/state", RobotState(q=[0.0] * 7, holding="can"))
    out = perform(fuser, [("pinch", 0.8, None), ("none", 0.2, None), ("point", 0.8, objects_at("bowl"))])
    assert [(i.action, i.objects) for i in of(out, "intent")] == [("put", ["can", "bowl"])]


def test_four_opens_a_closed_drawer(fuser):
    out = perform(fuser, [("four", 0.8, None), ("none", 0.2, None), ("point", 0.8, objects_at("drawer"))])
    assert [(i.action, i.objects) for i in of(out, "intent")] == [("open", ["drawer"])]


def test_missing_slot_is_reported_not_guessed(fuser):
    out = perform(fuser, [("three", 0.8, None), ("none", 0.2, None), ("point", 0.8, objects_at("can"))])
    assert of(out, "intent") == []
    sentence = of(out, "sentence")[-1]
    assert sentence.state == "rejected" and "second" in sentence.missing[0]
    building = [s for s in of(out, "sentence") if s.state == "building" and s.action == "swap"]
    assert building and "second" in building[-1].missing


def test_wrong_kind_is_refused_with_a_reason(fuser):
    out = perform(fuser, [("four", 0.8, None), ("none", 0.2, None), ("point", 0.8, objects_at("can"))])
    (intent,) = of(out, "intent")  # four on a non-drawer means push
    assert intent.action == "push" and intent.params["distance"] == pytest.approx(0.1)
    out = perform(fuser, [("two", 0.8, None), ("none", 0.2, None), ("point", 0.8, objects_at("spam")),
                          ("none", 0.2, None), ("point", 0.8, objects_at("can"))], start=10.0)
    assert of(out, "intent") == []
    assert "cannot be the container" in of(out, "feedback")[-1].text


def test_stop_is_immediate_while_busy(fuser):
    fuser.handle("bt/status", BtStatus(state="running", intent_id="ep0"))
    out = perform(fuser, [("none", 0.5, None), ("five", 1.0, None, (-1.0, 0.0, 0.0))])  # palm to the robot
    stop = of(out, "intent")
    assert [i.action for i in stop] == ["stop"]
    # emitted once held 0.6 s, not when the hand leaves (at 1.5 s)
    assert stop[0].stamp < 1.25


def test_entering_with_an_open_hand_is_neutral(fuser):
    fuser.handle("bt/status", BtStatus(state="running", intent_id="ep0"))
    out = perform(fuser, [("five", 0.5, None), ("grab", 0.8, None), ("none", 0.2, None),
                          ("point", 0.8, objects_at("can"))])
    assert [(i.action, i.objects) for i in of(out, "intent")] == [("pick", ["can"])]


def test_timeout_ends_the_episode(fuser):
    out = perform(fuser, [("grab", 9.0, None)])
    assert of(out, "sentence")[-1].state == "timeout"


def test_bad_config_is_refused():
    with pytest.raises(ConfigError, match="threshold"):
        make_node("intent_fuser", {"threshold": 2.0})
    with pytest.raises(ConfigError, match="no_such"):
        make_node("intent_fuser", {"no_such": 1})


def test_ambiguous_pointing_offers_the_near_miss_as_an_alternative():
    node = make_node("intent_fuser")
    node.handle("scene/objects", scene(("cup", "cup", (0.5, 0.0, 0.04)), ("mug", "mug", (0.5, 0.05, 0.04))))
    node.handle("robot/state", RobotState(q=[0.0] * 7))
    out = perform(node, [("grab", 0.8, None), ("none", 0.2, None), ("point", 0.8, (0.5, 0.025, 0.04))])
    (intent,) = of(out, "intent")
    rival = [a for a in intent.alternatives if a.action == "pick" and a.target_object != intent.target_object]
    assert rival and rival[0].target_object in ("cup", "mug")
    assert rival[0].confidence > 0.5 * intent.confidence
