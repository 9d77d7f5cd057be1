"""Fuzzing per service (issue 7 item 1): every input of every dispatch service, in-process through
runtime.node.Dispatcher (the code path the Zenoh adapter runs), gets random bytes, valid msgpack of
wrong shapes, NaN and infinities in every real field, payloads over the size caps, truncated
messages, hostile payloads (pipelines/hostile.py: nesting up to 100,000 deep, declared lengths of
4 billion, extension types, unknown versions, boundary numbers), and *valid* messages with adversarial content (stamps going backwards, duplicated and
out-of-order ids and seqs, 1e6 m positions, zero-length vectors and quaternions, empty lists,
unknown object ids, commands for objects that do not exist, random field mutations that still
decode). Asserted per service: every invalid payload is counted in ``dispatcher.rejected`` with
its key and reason (``last_rejection``, and the log lines the dispatcher's rate limit allows), no
handler raised (``dispatcher.errors == {}``), and the node still answers a valid input correctly
afterwards.

Covered: every service in pipelines.engines.catalog.service_names() that is a dispatch node, plus the
viewer (it has its own serve() for the web viewer, but its handlers are plain Dispatcher handlers
whose ``handle`` calls the pure ``draw()``; it is fuzzed through the Dispatcher with a list sink).
Not covered here: recorder and router (no message handlers: they store or route bytes; the
recorder's crash safety is tests/test_recorder.py, the router's ACL tests/test_security.py).
"""
from __future__ import annotations

import copy
import logging
import math
import random

import msgspec
import pytest

import schemas
from pipelines.engines.catalog import load_service, make_node, service_names
from pipelines.hostile import hostile
from runtime.codec import decode, encode
from runtime.node import Dispatcher
from schemas.examples import SAMPLES
from schemas.keys import MAX_PAYLOAD_BYTES, TOPICS
from tests.fuser_kit import frame, hand_pointing, of, perform, scene

pytestmark = pytest.mark.reliability

OWN_ADAPTER = {"recorder", "router"}       # no handlers to fuzz (see the docstring)
AFTER = 1e7                                # the recovery check runs after every fuzzed stamp (<= 1e6)
SCENE = scene(("can", "soup_can", (0.45, -0.2, 0.05)), ("bowl", "bowl", (0.5, 0.2, 0.03)))
CONFIGS = {"sim_robot": {"scene": "bowl_can"}, "hand_source": {"use_feedback": True,
                                                              "script": "point can; grab | swipe left"}}


def fuzzed_services() -> list[str]:
    return [n for n in service_names() if n not in OWN_ADAPTER]


def test_every_service_is_fuzzed_or_said_why_not():
    assert set(fuzzed_services()) | OWN_ADAPTER == set(service_names())
    for name in OWN_ADAPTER:
        assert not load_service(name)[0].handlers, f"{name} grew handlers: fuzz them"


# ------------------------------------------------------------------ valid inputs to start from

def world():
    """Realistic messages from the real simulator and perception (scene bowl_can)."""
    sim = make_node("sim_robot", {"scene": "bowl_can"})
    out = sim.tick(0.0) + sim.tick(0.05)
    robot = [m for t, m in out if t == "robot/state"][-1]
    state = [m for t, m in out if t == "sim/state"][-1]
    objects = make_node("pose_source").handle("sim/state", state)[0][1]
    geometry = next(m for t, m in out if t == "sim/geometry")
    links = [m for t, m in out if t == "sim/links"][-1]
    return robot, state, objects, geometry, links


def corpus() -> dict[str, list[msgspec.Struct]]:
    robot, state, objects, geometry, links = world()
    hand = hand_pointing((0.9, 0.0, 0.25), (-1.0, -0.4, -0.5))
    valid = {t: [m] for t, m in SAMPLES.items()}
    valid["hand/frame"] += [frame(2.0, 10, [hand]), frame(2.1, 11, [hand, hand_pointing((0.9, 0.2, 0.25), (-1, 0, -0.3),
                                                                                        side="left")])]
    valid["robot/state"].append(robot)
    valid["sim/state"].append(state)
    valid["sim/geometry"].append(geometry)
    valid["sim/links"].append(links)
    valid["scene/objects"] += [objects, SCENE]
    valid["intent"] += [schemas.Intent(stamp=1.0, id="i-put", action="put", objects=["can", "bowl"]),
                        schemas.Intent(stamp=1.0, id="i-pick", action="pick", objects=["can"])]
    valid["robot/cmd"] += [schemas.RobotCommand(stamp=1.0, id="x/c1", op=schemas.MoveTo(position=(0.5, 0.0, 0.3)))]
    return valid


# ------------------------------------------------------------------ payload makers

POOL = [math.nan, math.inf, -math.inf, 1e6, -1e6, 0.0, -1.0, 1e9, 1e300, 2 ** 63 - 1, -2 ** 63, 2 ** 64 - 1, "",
        "ghost", "x" * 5000, "\x00\u2603", None, True, [], [0.0], {}, {"a": 1}, b"\xff"]


def leaves(node, path=()):
    """Every path in a builtins tree (containers too)."""
    yield path
    if isinstance(node, dict):
        for k, v in node.items():
            yield from leaves(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from leaves(v, path + (i,))


def get(node, path):
    for p in path:
        node = node[p]
    return node


def put(node, path, value):
    if not path:
        return value
    get(node, path[:-1])[path[-1]] = value
    return node


def float_paths(raw):
    return [p for p in leaves(raw) if isinstance(get(raw, p), float)]


def mutate(raw, rng: random.Random):
    """One random structural or value mutation; the result may or may not still decode."""
    raw = copy.deepcopy(raw)
    paths = list(leaves(raw))
    path = rng.choice(paths)
    target = get(raw, path)
    op = rng.randrange(6)
    if op == 0 and isinstance(target, dict) and target:
        del target[rng.choice(list(target))]                        # missing field
    elif op == 1 and isinstance(target, dict):
        target[rng.choice(["zz_unknown", "v", "stamp"])] = rng.choice(POOL)  # unknown / retyped field
    elif op == 2 and isinstance(target, list) and target:
        target.append(copy.deepcopy(rng.choice(target)))            # duplicated element
    elif op == 3 and isinstance(target, list):
        target.clear()                                              # empty list
    else:
        raw = put(raw, path, copy.deepcopy(rng.choice(POOL)))       # wrong value / type
    return raw


def extremes(raw):
    """Valid-looking extremes of one message: every real set to 1e6 / -1e6 / 0 (zero-length
    vectors, zero quaternions, far-away positions), every string to an unknown id, every list
    emptied."""
    out = []
    for value in (1e6, -1e6, 0.0):
        r = copy.deepcopy(raw)
        for p in float_paths(r):
            put(r, p, value)
        out.append(r)
    r = copy.deepcopy(raw)
    for p in leaves(r):
        if p and isinstance(get(r, p), str) and p[-1] not in ("side", "state", "kind", "action", "mode", "type",
                                                             "label"):
            put(r, p, "ghost")
    out.append(r)
    r = copy.deepcopy(raw)
    for p in sorted(leaves(r), key=len, reverse=True):
        if isinstance(get(r, p), list):
            put(r, p, [])
    out.append(r)
    return out


SEQ_FIELDS = ("seq", "frame_seq", "episode_id", "step")
ID_FIELDS = ("id", "intent_id")


def sequences(raw):
    """The same message with stamps going backwards and ids/seqs duplicated and out of order."""
    out = []
    stamps = [10.0, 5.0, 5.0, 1e6, 0.0, -1e6, 3.0, 3.0]
    seqs = [5, 5, 3, 0, -1, 2 ** 62, 4, 5]
    ids = ["a", "a", "b", "a", "ghost/c1", "ghost/c7", "", "b"]
    for i, stamp in enumerate(stamps):
        r = copy.deepcopy(raw)
        if isinstance(r, dict):
            r["stamp"] = stamp
            for f in SEQ_FIELDS:
                if f in r:
                    r[f] = seqs[i]
            for f in ID_FIELDS:
                if f in r and isinstance(r[f], str):
                    r[f] = ids[i]
            if isinstance(r.get("command"), dict):
                r["command"]["id"] = ids[i]
        out.append(r)
    return out


def specific(topic):
    """Hand-written adversarial but valid messages."""
    S = schemas
    if topic == "intent":
        actions = [a for a in msgspec.inspect.type_info(S.Intent).fields if a.name == "action"]
        names = list(getattr(actions[0].type, "values", ())) if actions else []
        names = names or ["pick", "put", "place", "pour", "rotate", "swap", "stack", "push", "open", "close",
                          "tidy", "move", "stop", "teleop"]
        out = []
        for k, action in enumerate(names):
            for objs in ([], ["ghost"], ["can", "can"], ["can", "ghost"], ["bowl", "can"], [f"o{i}" for i in range(30)]):
                out.append(S.Intent(stamp=float(k), id=f"adv-{action}-{len(out)}", action=action, objects=objs,
                                    params={"angle": 1e6, "distance": -1e6, "width": 0.0}, active=False, side_grasp=True,
                                    confidence=0.0))
        out.append(out[0])            # the same id again
        return out
    if topic == "robot/cmd":
        ops = [S.MoveTo(position=(1e6, -1e6, 1e6)), S.MoveTo(position=(0.5, 0, 0.3), orientation=(0, 0, 0, 0), speed=0.0),
               S.MoveJoints(q=[]), S.MoveJoints(q=[1e6] * 100, speed_scale=0.0), S.SetGripper(width=-1e6),
               S.Grasp(object_id="ghost", force=1e6), S.Release(width=1e6), S.Tilt(angle=1e6, axis=(0, 0, 0), speed=0),
               S.RotateWrist(angle=1e6), S.Push(direction=(0, 0, 0), distance=1e6, speed=0.0), S.Stop(), S.Home()]
        cmds = [S.RobotCommand(stamp=float(i), id=f"adv/c{i}", op=op, intent_id="ghost") for i, op in enumerate(ops)]
        return cmds + cmds[:3]        # duplicated ids
    return []


def invalid_payloads(topic, valid, rng: random.Random, limit: int) -> list[tuple[str, bytes]]:
    """(kind, payload) that must all be refused by the decoder or the size limit."""
    cls = TOPICS[topic]
    pack = msgspec.msgpack.encode
    out = [("random bytes", rng.randbytes(rng.randrange(0, 3000))) for _ in range(60)]
    out += [("random bytes", bytes([b])) for b in (0x80, 0x90, 0xC0, 0xC1, 0xFF)]
    for msg in valid:
        wire = encode(msg)
        out += [("truncated", wire[:rng.randrange(0, len(wire))]) for _ in range(8)]
        raw = msgspec.to_builtins(msg)
        fps = float_paths(raw)
        for p in rng.sample(fps, min(len(fps), 25)):
            out.append(("nan/inf", pack(put(copy.deepcopy(raw), p, rng.choice([math.nan, math.inf, -math.inf])))))
    out += [("wrong shape", pack(v)) for v in (1, -5, "frame", None, True, 3.5, [1, 2], [], {"stamp": "now"},
                                                 {"stamp": [1.0]}, {"v": "1"}, [msgspec.to_builtins(valid[0])])]
    out.append(("oversized", pack({**msgspec.to_builtins(valid[0]), "padding": "x" * (limit + 1)})))
    out += [(kind.split()[0], payload) for kind, payload, refuse in hostile(topic, valid[0], rng, 400) if refuse]
    keep = []
    for kind, payload in out:
        if len(payload) > min(limit, MAX_PAYLOAD_BYTES[topic]):
            keep.append((kind, payload))
            continue
        try:
            decode(payload, cls)
        except (msgspec.DecodeError, msgspec.ValidationError):
            keep.append((kind, payload))   # (a rare random byte string that decodes is dropped)
    assert {k for k, _ in keep} >= {"random bytes", "truncated", "wrong shape", "oversized", "deep", "huge", "ext",
                                    "version"}
    return keep


def adversarial(topic, valid, rng: random.Random, n_mutations: int):
    """(kind, payload) of every generated message; whether each must be refused is decided by the
    decoder itself (a mutation may still be a valid message)."""
    pack = msgspec.msgpack.encode
    out = []
    for msg in valid:
        raw = msgspec.to_builtins(msg)
        out += [("extreme", pack(r)) for r in extremes(raw)]
        out += [("sequence", pack(r)) for r in sequences(raw)]
        out += [("mutation", pack(mutate(raw, rng))) for _ in range(n_mutations // len(valid))]
    out += [("specific", encode(m)) for m in specific(topic)]
    out += [(kind, payload) for kind, payload, refuse in hostile(topic, valid[0], rng, 100) if not refuse]
    return out


def is_valid(topic, payload, limit):
    if len(payload) > min(limit, MAX_PAYLOAD_BYTES[topic]):
        return False
    try:
        decode(payload, TOPICS[topic])
        return True
    except (msgspec.DecodeError, msgspec.ValidationError):
        return False


# ------------------------------------------------------------------ per-service recovery checks

class Via:
    """A node-like front for perform(): every message goes through the dispatcher as wire bytes."""

    def __init__(self, dispatcher: Dispatcher) -> None:
        self.d = dispatcher

    def handle(self, topic, msg):
        return [(t, decode(p, TOPICS[t])) for t, p in self.d.deliver(topic, encode(msg))]


class ListSink:
    def __init__(self) -> None:
        self.records = []

    def log(self, stamp, draws) -> None:
        self.records += draws


def after(msg, **changes):
    return msgspec.structs.replace(msg, stamp=AFTER, **changes)


def check_recovery(name, d: Dispatcher, valid, sink):
    via = Via(d)
    if name == "static_classifier":
        out = via.handle("hand/frame", after(valid["hand/frame"][1], seq=424242))
        assert [t for t, _ in out] == ["gesture/static"] and out[0][1].frame_seq == 424242
        probs = out[0][1].hands[0].probabilities
        assert abs(sum(probs.values()) - 1.0) < 1e-3
    elif name == "swipe_detector":
        via.handle("hand/frame", after(valid["hand/frame"][1], hands=[]))  # the hand leaves
        out = via.handle("hand/frame", msgspec.structs.replace(valid["hand/frame"][1], stamp=AFTER + 1))
        assert [t for t, _ in out] == ["gesture/dynamic"] and out[0][1].side == "right"
    elif name == "pose_source":
        out = via.handle("sim/state", after(valid["sim/state"][1]))
        assert [t for t, _ in out] == ["scene/objects"]
        assert {o.id for o in out[0][1].objects} >= {"can", "bowl"}
    elif name == "sim_robot":
        via.handle("robot/teleop", schemas.RobotTeleop(stamp=AFTER, seq=10 ** 6, active=False))  # the protocol
        out = via.handle("robot/cmd", schemas.RobotCommand(stamp=AFTER, id="after/c1",
                                                           op=schemas.MoveTo(position=(0.5, 0.0, 0.35))))
        states = [m for t, m in out if t == "robot/state"]
        assert states and states[-1].command.id == "after/c1" and states[-1].command.state in ("accepted", "running")
        ticks = []
        for k in range(1, 30):
            ticks += [(t, decode(p, TOPICS[t])) for t, p in d.tick(1000.0 + 0.02 * k)]
        robot = [m for t, m in ticks if t == "robot/state"]
        assert robot and robot[-1].command.id == "after/c1", robot[-1].command if robot else None
        assert robot[-1].command.state in ("running", "succeeded")
        assert [m for t, m in ticks if t == "sim/state"]
    elif name == "bt_executor":
        robot_state = valid["robot/state"][1]
        for k in range(20):
            via.handle("scene/objects", msgspec.structs.replace(valid["scene/objects"][1], stamp=AFTER + 0.05 * k))
            via.handle("robot/state", msgspec.structs.replace(robot_state, stamp=AFTER + 0.05 * k))
        out = via.handle("intent", schemas.Intent(stamp=AFTER + 1, id="after-pick", action="pick", objects=["can"]))
        out += via.handle("robot/state", msgspec.structs.replace(robot_state, stamp=AFTER + 1.05))
        status = [m for m in of(out, "bt/status") if m.intent_id == "after-pick"]
        assert status and status[-1].state == "running", [(m.intent_id, m.state, m.reason) for m in of(out, "bt/status")]
        cmds = of(out, "robot/cmd")
        assert cmds and all(c.intent_id == "after-pick" and c.id.startswith("after-pick/c") for c in cmds)
    elif name == "intent_fuser":
        via.handle("scene/objects", after(SCENE))
        via.handle("robot/state", schemas.RobotState(stamp=AFTER, q=[0.0] * 7))
        for k in range(30):  # the hand leaves (a timed-out episode waits for that before a new one)
            via.handle("hand/frame", schemas.HandFrame(stamp=AFTER + k / 60, seq=k))
        can = SCENE.objects[0].pose.position
        out = perform(via, [("grab", 0.8, None), ("none", 0.2, None), ("point", 0.8, can)], start=AFTER + 1)
        assert [(i.action, i.objects) for i in of(out, "intent")] == [("pick", ["can"])]
    elif name == "hand_source":
        frames = []
        for k in range(200):
            frames += [decode(p, schemas.HandFrame) for t, p in d.tick(AFTER + 0.02 * k) if t == "hand/frame"]
        assert len(frames) > 50
        seqs = [f.seq for f in frames]
        assert seqs == sorted(set(seqs)) and any(f.hands for f in frames)
    elif name == "viewer":
        sink.records.clear()
        via.handle("scene/objects", after(SCENE))
        assert {r.path for r in sink.records} >= {"world/objects/can", "world/objects/bowl"}
        via.handle("sim/geometry", after(valid["sim/geometry"][-1]))  # the real arm, drawn where sim/links puts it
        via.handle("sim/links", after(valid["sim/links"][-1]))
        hand = [r for r in sink.records if r.path == "world/robot/links/hand" and r.kind == "Transform3D"]
        assert hand and hand[-1].data["translation"] == valid["sim/links"][-1].poses["hand"].position
    else:
        raise AssertionError(f"no recovery check for {name}: write one")


# ------------------------------------------------------------------ the test

@pytest.mark.timeout(120)
@pytest.mark.parametrize("name", fuzzed_services())
def test_service_survives_fuzzing(name, caplog):
    rng = random.Random(f"fuzz-{name}")
    node = make_node(name, CONFIGS.get(name))
    sink = None
    if name == "viewer":
        sink = node.sink = ListSink()
    d = Dispatcher(node, clock=getattr(type(node), "default_clock", "sim"))
    limit = d.max_payload_bytes
    valid = corpus()
    # a realistic context first, so that the handlers get past their "nothing known yet" paths
    for topic in ("scene/objects", "robot/state", "sim/state"):
        if topic in d.inputs:
            d.deliver(topic, encode(valid[topic][-1]))
    if name == "bt_executor":
        d.deliver("intent", encode(valid["intent"][-1]))

    counts = {"invalid": 0, "valid": 0}
    kinds: dict[str, int] = {}
    caplog.set_level(logging.WARNING, logger="gesturebot")
    now = 0.0
    for topic in d.inputs:
        payloads = invalid_payloads(topic, valid[topic], rng, limit)
        payloads += adversarial(topic, valid[topic], rng, n_mutations=800)
        rng.shuffle(payloads)
        for i, (kind, payload) in enumerate(payloads):
            bad = not is_valid(topic, payload, limit)
            before = d.rejected[topic]
            d.deliver(topic, payload)
            if bad:
                counts["invalid"] += 1
                kinds[kind + " (refused)"] = kinds.get(kind + " (refused)", 0) + 1
                assert d.rejected[topic] == before + 1, f"{kind} payload on {topic} not counted as rejected"
                key, _, reason = d.last_rejection.partition(": ")
                assert key == f"gb/{topic}" and reason.strip(), d.last_rejection
            else:
                counts["valid"] += 1
                kinds[kind + " (valid)"] = kinds.get(kind + " (valid)", 0) + 1
                assert d.rejected[topic] == before, f"a valid {kind} message on {topic} was rejected: {d.last_rejection}"
            if node.ticks and d.clock == "wall" and i % 10 == 0:   # the simulator executes what it accepted
                now += 0.05
                d.tick(now)
    assert d.errors == {}, f"{name}: handlers raised: {dict(d.errors)} (see the log above)"
    total = sum(d.rejected.values())
    assert total == counts["invalid"]
    logged = [r.getMessage() for r in caplog.records if "rejected message #" in r.getMessage()]
    expected = sum(1 for n in range(1, total + 1) if n <= Dispatcher.LOG_FIRST or n % 1000 == 0)
    assert len(logged) == expected
    assert all(f"{name}: rejected message #" in m and " on gb/" in m and m.split(": ", 2)[2] for m in logged)
    check_recovery(name, d, valid, sink)
    assert d.errors == {}
    print(f"FIGURE fuzz_{name} topics={len(d.inputs)} invalid_rejected={counts['invalid']} "
          f"valid_adversarial={counts['valid']} errors=0 kinds={kinds}")


def test_hostile_bench_runs_and_finds_no_exit(capsys):
    """The long run (`gesturebot bench hostile`) on a few payloads: its accounting holds."""
    from pipelines.bench import hostile as bench

    assert bench.main(["--per-key", "60", "--tools-per-key", "15"]) == 0
    out = capsys.readouterr().out
    assert "0 exits" in out and "exported" in out
