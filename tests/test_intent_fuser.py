"""The intent fuser on synthetic gesture streams: episodes, activation, deixis, slots, context."""
from __future__ import annotations

import math

import pytest

from pipelines.engines.catalog import make_node
from runtime.config import ConfigError
from schemas import BtStatus, RobotState
from tests.fuser_kit import of, perform, scene

SCENE = scene(("can", "soup_can", (0.45, -0.2, 0.05)), ("bowl", "bowl", (0.5, 0.2, 0.03)),
              ("spam", "potted_meat", (0.65, 0.0, 0.04)), ("drawer", "drawer", (0.45, -0.45, 0.1)))


def make_fresh_fuser():
    node = make_node("intent_fuser")
    node.handle("scene/objects", SCENE)
    node.handle("robot/state", RobotState(q=[0.0] * 7))
    return node


@pytest.fixture
def fuser():
    return make_fresh_fuser()


def objects_at(name):
    return next(o.pose.position for o in SCENE.objects if o.id == name)


def test_grab_then_point_is_pick(fuser):
    out = perform(fuser, [("grab", 0.8, None), ("none", 0.2, None), ("point", 0.8, objects_at("can"))])
    intents = of(out, "intent")
    assert [(i.action, i.objects) for i in intents] == [("pick", ["can"])]
    assert intents[0].id.startswith("ep1-")
    assert of(out, "deixis")[-1].target_object == "can"
    assert of(out, "sentence")[-1].state == "complete"


@pytest.mark.parametrize("lag_s", [0.5, 1.0])
def test_a_static_classifier_lagging_the_frames_changes_nothing(fuser, lag_s):
    """On a busy machine the classifications arrive after later frames (and after the swipe
    detector's answers): each frame is still read with its own hand shape (align.py)."""
    steps = [("pinch", 1.0, None), ("point", 0.8, objects_at("can")), ("point", 0.0, None), ("none", 0.2, None),
             ("point", 0.8, objects_at("bowl"))]
    in_order = perform(make_fresh_fuser(), steps)
    lagging = perform(fuser, steps, static_lag=int(lag_s * 60))
    assert [(i.action, i.objects) for i in of(lagging, "intent")] == [("put", ["can", "bowl"])]
    assert [m.target_object for m in of(lagging, "deixis")] == [m.target_object for m in of(in_order, "deixis")]
    assert fuser.service_status() == {"frames_fused_unclassified": 0}


def test_the_aligner_releases_each_frame_with_its_classification_then_the_swipes_it_ended():
    from schemas import DynamicGesture, HandFrame, StaticGesture
    from services.intent_fuser.align import StreamAligner

    def f(seq):
        return HandFrame(stamp=seq / 60, seq=seq)

    def st(seq):
        return StaticGesture(stamp=seq / 60, frame_seq=seq)

    swipe = DynamicGesture(stamp=1 / 60, side="right", label="swipe_left", confidence=0.9, scores={}, window_start=0.0)
    a = StreamAligner(wait_s=2.0)
    assert a.frame(f(1)) == [] and a.swipe(swipe) == [] and a.frame(f(2)) == []
    assert a.static(st(1)) == [f(1), st(1), swipe]          # the swipe after the frame it ended, and its shape
    assert a.static(st(3)) == []                             # before its frame: waits for it
    assert a.static(st(2)) == [f(2), st(2)]
    assert a.frame(f(3)) == [f(3), st(3)]
    assert a.static(st(3)) == [st(3)] and a.swipe(swipe) == [swipe]   # late ones go straight through
    assert a.frame(f(4)) == [] and a.frame(f(0)) == [f(4)]  # the source restarted: the old run first
    assert a.frame(f(200)) == [f(0)] and a.unclassified == 2  # waited 2 s of newer frames: without it


def test_a_frame_whose_classification_never_comes_is_fused_without_it(fuser):
    """The static classifier is down: frames go on without it after static_wait_s (the hand's
    leaving still ends the sentence)."""
    from tests.fuser_kit import frame, hand_pointing
    hand = hand_pointing((0.9, 0.0, 0.25), (-1.0, 0.0, -0.3))
    out = []
    for k in range(int(3.5 * 60)):
        out += fuser.handle("hand/frame", frame(k / 60, k, [hand] if k < 60 else []))
    assert fuser.service_status()["frames_fused_unclassified"] >= 60
    assert [(s.episode_id, s.state) for s in of(out, "sentence")][-1] == (1, "rejected")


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


# ----------------------------------------------------------------------------- pointing segments
def _cands(**likelihoods):
    from schemas import DeixisCandidate

    return [DeixisCandidate(object_id=k, likelihood=v, angle_deg=1.0) for k, v in likelihoods.items()]


def _segmenter():
    from services.intent_fuser.pointing import PointingSegmenter

    return PointingSegmenter(smooth_s=0.2, dwell_s=0.4, min_likelihood=0.3)


def test_a_hand_sweeping_past_an_object_does_not_select_it():
    seg, got = _segmenter(), []
    t = 0.0
    for _ in range(60):                                   # 0.67 s on "cube" while moving: no dwell
        t += 1 / 90
        got.append(seg.update(t, _cands(cube=0.9), None, still=False))
    for _ in range(60):                                   # then still on "can"
        t += 1 / 90
        got.append(seg.update(t, _cands(can=0.9), None, still=True))
    got.append(seg.finish())
    assert [p.object for p in got if p is not None] == ["can"]


def test_table_point_is_where_the_aim_rested_not_where_the_exit_slowed():
    seg, t = _segmenter(), 0.0
    for k in range(60):                                   # a rest at (0.40, 0.00), 0.67 s
        t += 1 / 90
        seg.update(t, [], (0.40 + 0.01 * (-1) ** k, 0.0, 0.0), still=True)
    for _ in range(20):                                   # the exit: moving
        t += 1 / 90
        seg.update(t, [], (0.6, 0.0, 0.0), still=False)
    for _ in range(4):                                    # the hand slows at the end of it
        t += 1 / 90
        seg.update(t, [], (0.92, 0.0, 0.0), still=True)
    p = seg.finish()
    assert p.object is None and p.point[0] == pytest.approx(0.40, abs=0.005)


def test_pick_from_an_occupied_bowl_means_its_content_but_put_into_it_means_the_bowl():
    from services.intent_fuser.grammar import load_grammar
    from services.intent_fuser.sentence import Gathered, Pointing, fill
    from runtime.service import data_dir

    grammar = load_grammar(data_dir() / "gestures" / "grammar.yaml")
    kinds = {"bowl": "bowl", "cube": "cube", "can": "soup_can"}
    at_bowl = Pointing(object="bowl", runner_up="cube", runner_up_ratio=0.9)
    contents = {"bowl": ["cube"]}
    assert fill(grammar.actions["pick"], Gathered(pointings=[at_bowl]), kinds, None, contents).objects == ["cube"]
    put = fill(grammar.actions["put"], Gathered(pointings=[Pointing(object="can"), at_bowl]), kinds, None, contents)
    assert put.objects == ["can", "bowl"] and not put.problems
    assert fill(grammar.actions["pick"], Gathered(pointings=[at_bowl]), kinds, None, {}).objects == ["bowl"]
