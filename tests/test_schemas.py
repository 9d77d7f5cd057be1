"""The message contract: round trips, evolution in both directions, refusal of bad values."""
from __future__ import annotations

import math

import msgspec
import pytest

import schemas
from runtime.codec import decode, encode
from schemas.export import find_type, json_schema
from schemas.keys import TOPICS, health_key, key, topic_of


def bone(a, b):
    return schemas.Bone(prev_joint=a, next_joint=b)


def sample_hand(side="right") -> schemas.Hand:
    fingers = [schemas.Finger(bones=[bone((i, j, 0.0), (i, j + 1, 0.0)) for j in range(4)]) for i in range(5)]
    return schemas.Hand(side=side, palm_position=(0.0, 0.2, 0.0), palm_normal=(0.0, -1.0, 0.0),
                        direction=(0.0, 0.0, -1.0), wrist=(0.0, 0.2, 0.08), fingers=fingers)


SAMPLES = {
    "hand/frame": schemas.HandFrame(seq=3, stamp=1.5, hands=[sample_hand("left"), sample_hand()]),
    "gesture/static": schemas.StaticGesture(frame_seq=3, hands=[schemas.HandGesture(
        side="right", label="point", confidence=0.9, probabilities={"point": 0.9, "none": 0.1})]),
    "gesture/dynamic": schemas.DynamicGesture(side="right", label="swipe_left", confidence=0.8,
                                              scores={"swipe_left": 0.8}, window_start=0.5),
    "scene/objects": schemas.SceneObjects(objects=[schemas.SceneObject(
        id="bowl", kind="bowl", pose=schemas.Pose(position=(0.5, 0.1, 0.0)), size=(0.16, 0.16, 0.06),
        state=schemas.ObjectState(contains=["cube1"], occupied=True))]),
    "deixis": schemas.Deixis(episode_id=1, side="right", ray_origin=(1, 0, 0.2), ray_direction=(-1, 0, 0),
                             candidates=[schemas.DeixisCandidate(object_id="mug", likelihood=0.7, angle_deg=3.0)]),
    "sentence": schemas.Sentence(episode_id=1, state="building", action="pick",
                                 slots=[schemas.Slot(name="object", kind="object")], missing=["object"]),
    "intent": schemas.Intent(id="ep1", action="put", objects=["can", "bowl"], params={"angle": 1.0}),
    "feedback": schemas.Feedback(text="point at the target", missing=["target"]),
    "bt/status": schemas.BtStatus(intent_id="ep1", state="running", plan=["pick can", "put can bowl"]),
    "robot/cmd": schemas.RobotCommand(id="c1", op=schemas.MoveTo(position=(0.5, 0.0, 0.3))),
    "robot/state": schemas.RobotState(q=[0.0] * 7, command=schemas.CommandStatus(id="c1", state="running")),
    "robot/teleop": schemas.RobotTeleop(seq=1, ee_target=(0.5, 0.0, 0.3), yaw=0.2),
    "sim/state": schemas.SimState(step=10, bodies=[schemas.BodyState(
        name="can", kind="soup_can", pose=schemas.Pose(), size=(0.07, 0.07, 0.1))], joints={"drawer": 0.1}),
    "input_log": schemas.InputLog(service="intent_fuser", instance="a1", batch=0, start=schemas.NodeStart(
        node="services.intent_fuser.node:IntentFuser", config_type="services.intent_fuser.node:FuserConfig",
        config="{}", clock="sim", source=False, code_version="v1", data={"scenes/default.yaml": "ab12"}),
        steps=[schemas.Step(topic="hand/frame", digest="0123456789abcdef",
                            outputs=[schemas.Published(topic="deixis", digest="fedcba9876543210")])]),
}


def test_every_topic_has_a_sample():
    assert set(SAMPLES) == set(TOPICS)


@pytest.mark.parametrize("topic", list(TOPICS))
def test_round_trip_msgpack_and_json(topic):
    msg = SAMPLES[topic]
    assert decode(encode(msg), TOPICS[topic]) == msg
    assert msgspec.json.decode(msgspec.json.encode(msg), type=TOPICS[topic]) == msg


@pytest.mark.parametrize("topic", list(TOPICS))
def test_old_reader_reads_newer_writer(topic):
    """A writer one version ahead adds a field (with a default, per the rules); old readers ignore it."""
    newer = msgspec.to_builtins(SAMPLES[topic])
    newer["v"] = 2
    newer["field_added_in_v2"] = {"nested": [1, 2, 3]}
    got = decode(msgspec.msgpack.encode(newer), TOPICS[topic])
    assert got.v == 2
    assert msgspec.structs.replace(got, v=1) == SAMPLES[topic]


def test_newer_reader_reads_older_writer():
    """A reader whose type gained a defaulted field fills the default for an old message."""

    class IntentV2(schemas.Intent, kw_only=True):
        v: int = 2
        priority: int = 0

    old = encode(SAMPLES["intent"])
    got = msgspec.msgpack.decode(old, type=IntentV2)
    assert got.v == 1 and got.priority == 0 and got.objects == ["can", "bowl"]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_refused_naming_the_field(bad):
    raw = msgspec.to_builtins(SAMPLES["robot/cmd"])
    raw["op"]["position"] = [0.5, bad, 0.3]
    with pytest.raises(msgspec.ValidationError, match=r"\$\.op\.position\[1\]"):
        decode(msgspec.msgpack.encode(raw), schemas.RobotCommand)


def test_wrong_bone_count_is_refused():
    raw = msgspec.to_builtins(SAMPLES["hand/frame"])
    raw["hands"][0]["fingers"][2]["bones"].pop()
    with pytest.raises(msgspec.ValidationError, match="fingers"):
        decode(msgspec.msgpack.encode(raw), schemas.HandFrame)


def test_unknown_command_tag_is_refused():
    raw = msgspec.to_builtins(SAMPLES["robot/cmd"])
    raw["op"]["type"] = "self_destruct"
    with pytest.raises(msgspec.ValidationError, match="self_destruct"):
        decode(msgspec.msgpack.encode(raw), schemas.RobotCommand)


def test_keys_and_namespace():
    assert key("hand/frame") == "gb/hand/frame"
    assert key("intent", "lab2/arm") == "lab2/arm/intent"
    assert topic_of("lab2/arm/intent", "lab2/arm") == "intent"
    assert topic_of("gb/not/a/topic") is None
    assert health_key("sim_robot") == "@gb/health/sim_robot"
    with pytest.raises(KeyError):
        key("no/such/topic")


def test_json_schema_export_for_every_message():
    for topic, cls in TOPICS.items():
        schema = json_schema(cls)
        assert schema["$ref"].endswith(cls.__name__)
        assert find_type(topic) is cls and find_type(cls.__name__) is cls


def test_two_hand_frame_is_compact():
    # The architecture measured ~2.7 kB for a two-hand frame; a regression here costs bandwidth.
    assert len(encode(SAMPLES["hand/frame"])) < 4000
