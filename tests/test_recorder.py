"""The recorder: wire bytes, a JSON Schema per channel, metadata, and a SIGKILLed recorder's file
reads back complete up to the last 0.5 s."""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from mcap.reader import make_reader

from pipelines.bench.frames import hand_frame, sim_state
from pipelines.recording import Recording, read, read_metadata
from runtime.bus import Bus
from runtime.codec import decode, encode
from schemas import Intent
from schemas.export import json_schema, json_schema_bytes
from services.recorder.node import NODE, RecorderConfig, absolute_key, channel_spec
from tests.waits import wait_for

ROOT = Path(__file__).resolve().parent.parent


def test_channel_logic():
    spec = channel_spec("gb/hand/frame", "gb")
    assert spec.topic == "hand/frame" and spec.schema_name == "HandFrame"
    assert json.loads(spec.schema)["$defs"]["HandFrame"] == json_schema(type(hand_frame(0, 0.0)))["$defs"]["HandFrame"]
    assert channel_spec("gb/not/registered", "gb").schema == b""
    assert absolute_key("**", "gb") == "gb/**" and absolute_key("gb/hand/*", "gb") == "gb/hand/*"
    assert absolute_key("hand/frame", "ns1") == "ns1/hand/frame"


def test_records_wire_bytes_schemas_and_metadata(tmp_path, bus_config):
    out = tmp_path / "rec.mcap"
    compose = tmp_path / "compose.yaml"
    compose.write_text("services: {a: {command: x}}\n")
    rec = NODE(RecorderConfig(path=str(out), compose_file=str(compose)))
    stop, ready = threading.Event(), threading.Event()
    t = threading.Thread(target=rec.serve, args=(bus_config,), kwargs={"stop": stop, "ready": ready})
    t.start()
    assert ready.wait(10)
    sent = []
    with Bus(bus_config) as bus:
        assert bus.wait_matched(["hand/frame", "sim/state", "intent"], 10)
        for i in range(200):
            for topic, msg in (("hand/frame", hand_frame(i, i * 0.01)), ("sim/state", sim_state(i, i * 0.01))):
                wire = encode(msg)
                bus.put(topic, wire)
                sent.append((topic, wire))
        bus.put("intent", encode(Intent(id="x", action="pick")))
        sent.append(("intent", encode(Intent(id="x", action="pick"))))
        bus.session.put(f"{bus_config.namespace}/custom/thing", b"\x01\x02")
        assert wait_for(lambda: (bus.query_stats("recorder", timeout=0.5) or {}).get("received", 0) > len(sent), 10)
    stop.set()
    t.join(10)
    got = read(out)
    by_topic = lambda items, topic: [p for tp, p in items if tp == topic]  # noqa: E731
    for topic in ("hand/frame", "sim/state", "intent"):
        assert by_topic([(r.topic, r.payload) for r in got], topic) == by_topic(sent, topic)
    assert any(r.key.endswith("custom/thing") and r.topic is None for r in got)
    assert [r.log_time for r in got] == sorted(r.log_time for r in got)
    # a complete file: summary, one JSON Schema per registered channel, metadata
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        key = f"{bus_config.namespace}/hand/frame"
        schema = summary.schemas[channels[key].schema_id]
        assert channels[key].message_encoding == "msgpack"
        assert schema.encoding == "jsonschema" and schema.name == "HandFrame"
        assert schema.data == json_schema_bytes(type(hand_frame(0, 0.0)))
        assert summary.statistics.message_count == len(got)
    meta = read_metadata(out)["gesturebot"]
    assert meta["compose"] == compose.read_text() and meta["namespace"] == bus_config.namespace
    assert meta["git_commit"] and meta["version"] and json.loads(meta["config"])["path"] == str(out)


def test_sigkilled_recorder_leaves_all_but_the_last_half_second(tmp_path, bus_config):
    out = tmp_path / "killed.mcap"
    env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port), PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "pipelines.cli", "service", "recorder", "--set", f"path={out}"],
                            env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    sent_at: dict[int, float] = {}
    try:
        with Bus(bus_config) as bus:
            deadline = time.monotonic() + 20
            while "recorder" not in bus.alive(timeout=0.5) and time.monotonic() < deadline:
                time.sleep(0.05)
            assert bus.wait_matched(["hand/frame"], 10), "recorder never subscribed"
            rate, seq = 500.0, 0
            t0 = time.monotonic()
            duration = 2.0 + random.uniform(0.0, 0.3)  # kill at any phase of the flush cycle
            while time.monotonic() - t0 < duration:
                seq += 1
                bus.put("hand/frame", encode(hand_frame(seq, seq / rate)))
                sent_at[seq] = time.monotonic()
                time.sleep(max(0.0, t0 + seq / rate - time.monotonic()))
            os.kill(proc.pid, signal.SIGKILL)
            killed_at = time.monotonic()
            proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    rec = Recording(out)
    got = {decode(r.payload, type(hand_frame(0, 0.0))).seq
           for r in rec}
    assert rec.truncated or got, rec.error
    must = {s for s, t in sent_at.items() if t <= killed_at - 0.5}
    missing = sorted(must - got)
    lost_window = killed_at - sent_at[max(got)] if got else float("inf")
    print(f"recorder SIGKILLed after {len(sent_at)} frames at 500 Hz ({duration:.2f} s): {len(got)} read back, "
          f"last {lost_window * 1000:.0f} ms lost, file truncated={rec.truncated}")
    assert not missing, f"{len(missing)} frames older than 0.5 s are missing, first {missing[:5]}"
    # the plain mcap non-seeking reader also recovers them (stop at the first error)
    from mcap.reader import NonSeekingReader

    seen = 0
    with open(out, "rb") as f:
        try:
            for _schema, _channel, _message in NonSeekingReader(f, validate_crcs=False).iter_messages(log_time_order=False):
                seen += 1
        except Exception:  # the unfinished chunk at the end
            pass
    assert seen >= len(must)


def test_export_json_copy_reads_with_plain_mcap(tmp_path, bus_config):
    from pipelines.commands.export import export_json
    from services.recorder.node import McapSink

    src, dst = tmp_path / "in.mcap", tmp_path / "out.mcap"
    sink = McapSink(src, "gb", {"version": "test"})
    frames = [hand_frame(i, i * 0.1) for i in range(5)]
    for i, f in enumerate(frames):
        sink.put("gb/hand/frame", encode(f), log_time_ns=1000 + i)
    sink.put("gb/other", b"\x93\x01\x02\x03", log_time_ns=2000)
    sink.close()
    assert export_json(str(src), str(dst))["messages"] == 6
    with open(dst, "rb") as f:
        reader = make_reader(f)
        msgs = list(reader.iter_messages())
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta["gesturebot"]["version"] == "test"
    schema, channel, message = msgs[0]
    assert channel.message_encoding == "json" and schema.encoding == "jsonschema" and schema.name == "HandFrame"
    import msgspec

    assert msgspec.json.decode(message.data, type=type(frames[0])) == frames[0]
    assert message.log_time == 1000
    assert json.loads(msgs[-1][2].data) == [1, 2, 3]


def test_echo_prints_decoded_live_messages(bus_config):
    env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port), PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "pipelines.cli", "echo", "hand/frame", "--json", "-n", "2",
                             "--timeout", "20"], env=env, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    with Bus(bus_config) as bus:
        assert bus.wait_matched(["hand/frame"], 15)
        for i in range(2):
            bus.put("hand/frame", encode(hand_frame(i, i * 0.1)))
        out, _ = proc.communicate(timeout=20)
    lines = [json.loads(line) for line in out.splitlines()]
    assert [m["message"]["seq"] for m in lines] == [0, 1]
    assert lines[0]["key"] == f"{bus_config.namespace}/hand/frame"
    assert lines[0]["message"]["hands"][0]["side"] == "left"


def test_caps_drop_oversized_and_flooding_keys_and_say_so(tmp_path, caplog):
    """A flood on one key is cut to the rate cap without touching the others; a payload over its
    key's size cap is dropped; the drops are in the stats, the log and the file's metadata."""
    from services.recorder.caps import RecorderCaps
    from services.recorder.node import McapSink

    caplog.set_level("WARNING", logger="gesturebot.recorder")
    path = tmp_path / "capped.mcap"
    sink = McapSink(path, "gb", {"version": "test"}, caps=RecorderCaps(max_rate_hz=100.0, burst_s=0.5))
    second = 1_000_000_000
    for i in range(1000):  # 1,000 frames in one second of log time: 50 burst + 100 refilled pass
        sink.put("gb/hand/frame", encode(hand_frame(i, i * 1e-3)), log_time_ns=second + i * 1_000_000)
    for i in range(20):   # a well-behaved key at 20 Hz, over the same second
        sink.put("gb/intent", encode(Intent(stamp=i * 0.05, id=f"i{i}", action="pick")),
                 log_time_ns=second + i * 50_000_000)
    sink.put("gb/robot/teleop", b"\xc4" + b"x" * (5 << 10), log_time_ns=2 * second)  # over the 4 kB cap
    stats = sink.close()
    kept = [m.key for m in read(path)]
    assert kept.count("gb/intent") == 20
    assert 140 <= kept.count("gb/hand/frame") <= 160 and "gb/robot/teleop" not in kept
    assert stats["dropped"]["gb/hand/frame"]["rate"] == 1000 - kept.count("gb/hand/frame")
    assert stats["dropped"]["gb/robot/teleop"] == {"size": 1, "rate": 0}
    drops = read_metadata(path)["gesturebot.drops"]
    assert drops["gb/robot/teleop"] == "size=1 rate=0" and drops["gb/hand/frame"].startswith("size=0 rate=")
    assert any("dropped 1 message(s) on gb/hand/frame" in r.getMessage() for r in caplog.records)
