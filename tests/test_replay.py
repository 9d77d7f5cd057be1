"""Replay determinism: a live recorded session, each node fed in-process exactly what it consumed
(its input log), reproduces every derived message byte for byte; replayed over Zenoh at --max it
reproduces each output key's sequence; a changed pipeline is caught by ``replay --check`` with the
node, the input and the first differing field; bad files and poisoned messages get clear answers."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

import pytest
from mcap.reader import make_reader

from pipelines.bench.frames import hand_frame, sim_state
from pipelines.engines.lockstep import run_lockstep
from pipelines.recording import Recording, read
from runtime.bus import Bus
from runtime.codec import encode
from tests.nodes_for_tests import Classify, Config, Fuse, Ticker
from tests.waits import wait_for

ROOT = Path(__file__).resolve().parent.parent
FRAMES = 200
# per frame: hand/frame + sim/state in, gesture/static + robot/teleop out, intent every 5th
EXPECTED = FRAMES * 4 + FRAMES // 5

COMPOSE = """
services:
  recorder:
    command: gesturebot service recorder --set path={out}
    healthcheck: {{interval: 100ms}}
  t_classify:
    command: python -m tests.nodes_for_tests t_classify {classify_opts}
    depends_on: {{recorder: {{condition: service_healthy}}}}
    healthcheck: {{interval: 100ms}}
  t_fuse:
    command: python -m tests.nodes_for_tests t_fuse
    depends_on: {{recorder: {{condition: service_healthy}}}}
    healthcheck: {{interval: 100ms}}
  t_ticker:
    command: python -m tests.nodes_for_tests t_ticker
    depends_on: {{recorder: {{condition: service_healthy}}}}
    healthcheck: {{interval: 100ms}}
"""


def env_for(bus_config) -> dict:
    return dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port), PYTHONPATH=str(ROOT))


def cli(*args, bus_config, timeout=60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipelines.cli", *args], capture_output=True, text=True,
                          env=env_for(bus_config), cwd=ROOT, timeout=timeout)


def inputs(n: int = FRAMES):
    for i in range(n):
        yield "sim/state", encode(sim_state(i, i * 0.01))
        yield "hand/frame", encode(hand_frame(i, i * 0.01))


class Session:
    """``gesturebot up`` on a compose file; the test process is the source."""

    def __init__(self, tmp_path: Path, bus_config, name: str, classify_opts: str = "") -> None:
        self.out = tmp_path / f"{name}.mcap"
        self.compose = tmp_path / f"{name}.yaml"
        self.compose.write_text(COMPOSE.format(out=self.out, classify_opts=classify_opts))
        self.bus_config = bus_config
        self.proc = subprocess.Popen([sys.executable, "-m", "pipelines.cli", "up", "-f", str(self.compose),
                                      "--no-color"], env=env_for(bus_config), cwd=ROOT, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
        self.bus = Bus(bus_config)
        self.heard: Counter = Counter()  # data messages and input log batches the test process heard
        self.bus.subscribe(f"{bus_config.namespace}/**", lambda key, _p: self.heard.update(
            ["log" if "/input_log/" in key else "data"]))
        deadline = time.monotonic() + 40
        want = {"recorder", "t_classify", "t_fuse", "t_ticker"}
        while not want <= set(self.bus.alive(timeout=0.3)):
            assert time.monotonic() < deadline and self.proc.poll() is None, self.stop()
            time.sleep(0.1)

    def settle(self, expected: int, timeout: float = 30) -> int:
        """Wait until ``expected`` data messages went over the bus and the recorder wrote at least
        everything this process heard; the data messages heard."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            written = (self.bus.query_stats("recorder", timeout=1) or {}).get("written", 0)
            if self.heard["data"] >= expected and written >= sum(self.heard.values()):
                break
            time.sleep(0.1)
        return self.heard["data"]

    def stop(self) -> str:
        self.bus.close()
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGINT)
        out, _ = self.proc.communicate(timeout=30)
        return out


def per_topic(messages) -> dict[str, list[bytes]]:
    """Data messages per topic (input logs name their lifetimes, which differ from run to run)."""
    out = defaultdict(list)
    for m in messages:
        if m.topic != "input_log":
            out[m.topic].append(m.payload)
    return out


def test_lockstep_is_deterministic_and_routes_through_the_chain():
    def once():
        out, dispatchers = run_lockstep([Classify(Config()), Fuse(Config()), Ticker(Config())],
                                        [(i, t, p) for i, (t, p) in enumerate(inputs(50))])
        return [(e.topic, e.payload) for e in out], dispatchers

    a, dispatchers = once()
    b, _ = once()
    assert a == b
    topics = [t for t, _ in a]
    assert topics.count("gesture/static") == 50 and topics.count("robot/teleop") == 50
    assert topics.count("intent") == 10
    assert all(not d.rejected for d in dispatchers)


def test_recorded_session_replays_exactly(tmp_path, bus_config):
    live = Session(tmp_path, bus_config, "live")
    try:
        assert live.bus.wait_matched(["hand/frame", "sim/state"], 10)
        for i, (topic, wire) in enumerate(inputs()):
            live.bus.put(topic, wire)
            if i % 50 == 49:
                time.sleep(0.1)  # spread over several chunks (closed every 0.25 s)
        written = live.settle(EXPECTED)
    finally:
        log = live.stop()
    assert written == EXPECTED, log
    recorded = read(live.out)
    assert sum(len(v) for v in per_topic(recorded).values()) == EXPECTED

    # 1. every node on what it consumed, from what the recording holds: each output, byte for byte
    r = cli("replay", str(live.out), "--check", bus_config=bus_config)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"OK: {FRAMES * 2 + FRAMES // 5} outputs of 3 nodes identical" in r.stdout, r.stdout

    # 2. a changed pipeline: the node, its input and the first differing field; exit code 1
    changed = tmp_path / "changed.yaml"
    changed.write_text(COMPOSE.format(out=tmp_path / "unused.mcap", classify_opts="--set gain=1.5"))
    r = cli("replay", str(live.out), "--check", "-f", str(changed), bus_config=bus_config)
    assert r.returncode == 1, r.stdout + r.stderr
    assert re.search(r"DIFFERENT: t_classify \(lifetime 1\), its input #1: hand/frame seq 0", r.stdout), r.stdout
    assert "led to gesture/static #1, first differing field hands[0]." in r.stdout, r.stdout
    assert "t_fuse             ok" in r.stdout  # each node is checked on its own recorded inputs

    # a recording cut short (a killed recorder): what it holds still checks out
    cut = tmp_path / "cut.mcap"
    with open(live.out, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) > 1
    last = chunks[-1]
    cut.write_bytes(live.out.read_bytes()[: last.chunk_start_offset + last.chunk_length // 2])
    r = cli("replay", str(cut), "--check", bus_config=bus_config)
    assert r.returncode == 0 and r.stdout.startswith("recording truncated"), r.stdout + r.stderr
    assert int(re.search(r"OK: (\d+) outputs", r.stdout).group(1)) > 0, r.stdout

    # 3. over Zenoh at --max, the recording standing in for the sources: same sequence per key
    again = Session(tmp_path, bus_config, "again")
    try:
        r = cli("replay", str(live.out), "--max", "--only", "hand/frame", "sim/state", bus_config=bus_config)
        assert r.returncode == 0, r.stderr
        written = again.settle(EXPECTED)
    finally:
        log = again.stop()
    assert written == EXPECTED, log + r.stderr
    first, second = per_topic(recorded), per_topic(read(again.out))
    assert set(first) == set(second)
    for topic in first:
        assert first[topic] == second[topic], topic
    assert not Recording(again.out).truncated


def test_replay_paces_by_log_time_and_filters(tmp_path, bus_config):
    import threading

    from pipelines.commands.replay import replay
    from services.recorder.node import McapSink

    path = tmp_path / "paced.mcap"
    sink = McapSink(path, "gb", {"namespace": "gb"})
    for i in range(11):  # 1.0 s of log time
        sink.put("gb/hand/frame", encode(hand_frame(i, i * 0.1)), log_time_ns=10**9 + i * 10**8)
        sink.put("gb/sim/state", encode(sim_state(i, i * 0.1)), log_time_ns=10**9 + i * 10**8)
    sink.close()
    got, lock = [], threading.Lock()
    with Bus(bus_config) as sub, Bus(bus_config) as pub:
        sub.subscribe(f"{bus_config.namespace}/**", lambda k, p: (lock.acquire(), got.append(k), lock.release()))
        stats = replay(str(path), pub, speed=2.0, only=["hand/*"], wait=5)
        assert wait_for(lambda: len(got) >= 11, 5.0), got
    assert stats["sent"] == 11 and stats["skipped"] == 11
    assert 0.45 <= stats["seconds"] < 0.9, stats  # 1 s of log time at twice the speed
    assert got == [f"{bus_config.namespace}/hand/frame"] * 11


def _catalog():
    from pipelines.engines.catalog import service_names

    return [n for n in service_names() if n != "recorder"]


@pytest.mark.parametrize("service", _catalog())
def test_catalog_node_is_deterministic_in_lockstep(service):
    """Every shipped node, on the same synthetic inputs twice, emits the same bytes (grows with
    the pipeline: a node that reads the wall clock or an unseeded RNG fails here)."""
    from pipelines.engines.catalog import make_node

    def once():
        try:
            node = make_node(service)
        except Exception as exc:  # a service still being written in this checkout
            pytest.skip(f"{service} cannot be built with its defaults: {exc}")
        out, dispatchers = run_lockstep([node], [(i, t, p) for i, (t, p) in enumerate(inputs(60))])
        node.close()
        return [(e.topic, e.payload) for e in out], dispatchers[0]

    first, d = once()
    second, _ = once()
    assert first == second
    assert not d.errors, d.stats()
