"""The message contract: round trips, evolution (new readers read old writers; old readers refuse
newer ones by version), refusal of bad values and unknown fields."""
from __future__ import annotations

import math

import msgspec
import pytest

import schemas
from runtime.codec import Rejected, decode, encode, known_version
from schemas.examples import SAMPLES
from schemas.export import find_type, json_schema
from schemas.keys import MAX_PAYLOAD_BYTES, TOPICS, health_key, key, topic_of


def test_every_topic_has_a_sample():
    assert set(SAMPLES) == set(TOPICS)


@pytest.mark.parametrize("topic", list(TOPICS))
def test_round_trip_msgpack_and_json(topic):
    msg = SAMPLES[topic]
    assert decode(encode(msg), TOPICS[topic]) == msg
    assert msgspec.json.decode(msgspec.json.encode(msg), type=TOPICS[topic]) == msg


def builtins(msg) -> dict:
    """A message as plain data the way msgpack carries it (bytes stay bytes)."""
    return msgspec.to_builtins(msg, builtin_types=(bytes,))


@pytest.mark.parametrize("topic", list(TOPICS))
def test_old_reader_refuses_newer_writer_naming_its_version(topic):
    """A writer one version ahead adds a field: an old reader refuses it and says which version."""
    own = known_version(TOPICS[topic])
    newer = builtins(SAMPLES[topic])
    newer["v"] = own + 1
    newer["field_added_in_the_next_version"] = {"nested": [1, 2, 3]}
    with pytest.raises(Rejected, match=rf"unknown schema version {own + 1} of \w+ \(this reader knows 1\.\.{own}\)"):
        decode(msgspec.msgpack.encode(newer), TOPICS[topic])


@pytest.mark.parametrize("v", [0, -5, 99])
def test_versions_outside_the_known_range_are_refused(v):
    raw = builtins(SAMPLES["robot/cmd"])
    raw["v"] = v
    with pytest.raises(Rejected, match=f"unknown schema version {v} of RobotCommand"):
        decode(msgspec.msgpack.encode(raw), schemas.RobotCommand)


@pytest.mark.parametrize("topic", list(TOPICS))
def test_unknown_fields_are_refused_at_any_depth(topic):
    raw = builtins(SAMPLES[topic])
    raw["smuggled"] = 1
    with pytest.raises(Rejected, match="unknown field `smuggled`"):
        decode(msgspec.msgpack.encode(raw), TOPICS[topic])


def test_every_topic_has_a_payload_cap_that_admits_its_sample():
    assert set(MAX_PAYLOAD_BYTES) == set(TOPICS)
    for topic, msg in SAMPLES.items():
        assert len(encode(msg)) * 4 < MAX_PAYLOAD_BYTES[topic]


def test_newer_reader_reads_older_writer():
    """A reader whose type gained a defaulted field fills the default for an old message."""

    own = known_version(schemas.Intent)

    class IntentNext(schemas.Intent, kw_only=True):
        v: int = own + 1
        priority: int = 0

    old = encode(SAMPLES["intent"])
    got = msgspec.msgpack.decode(old, type=IntentNext)
    assert got.v == own and got.priority == 0 and got.objects == ["can", "bowl"]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_refused_naming_the_field(bad):
    raw = builtins(SAMPLES["robot/cmd"])
    raw["op"]["position"] = [0.5, bad, 0.3]
    with pytest.raises(msgspec.ValidationError, match=r"\$\.op\.position\[1\]"):
        decode(msgspec.msgpack.encode(raw), schemas.RobotCommand)


def test_wrong_bone_count_is_refused():
    raw = builtins(SAMPLES["hand/frame"])
    raw["hands"][0]["fingers"][2]["bones"].pop()
    with pytest.raises(msgspec.ValidationError, match="fingers"):
        decode(msgspec.msgpack.encode(raw), schemas.HandFrame)


def test_unknown_command_tag_is_refused():
    raw = builtins(SAMPLES["robot/cmd"])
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
