"""10,000 random and invalid payloads over real Zenoh to a running node: no crash, every one
counted as rejected, and the node still answers a valid message afterwards."""
from __future__ import annotations

import os
import random
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgspec
import pytest

from pipelines.bench.frames import hand_frame
from runtime.bus import Bus
from runtime.codec import decode, encode
from schemas import HandFrame

ROOT = Path(__file__).resolve().parent.parent
N = 10_000
pytestmark = pytest.mark.reliability


def bad_payloads(n: int, limit: int, seed: int = 7) -> list[bytes]:
    rng = random.Random(seed)
    good = msgspec.to_builtins(hand_frame(1, 0.5))
    wire = encode(hand_frame(1, 0.5))
    pack = msgspec.msgpack.encode

    def mutated(path, value):
        d = msgspec.to_builtins(hand_frame(1, 0.5))
        node = d
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = value
        return pack(d)

    makers = [
        lambda: rng.randbytes(rng.randrange(0, 4000)),                              # random bytes
        lambda: wire[: rng.randrange(0, len(wire))],                                # truncated
        lambda: pack(rng.choice([1, -5, "frame", None, True, 3.5, [1, 2], {}, {"stamp": 1.0}])),  # wrong shapes
        lambda: pack({**good, "seq": rng.choice(["1", None, 1.5, [1]])}),           # wrong type
        lambda: mutated(["hands", 0, "palm_position"], [rng.choice([float("nan"), float("inf"), -float("inf")]), 0.0, 0.0]),
        lambda: mutated(["stamp"], rng.choice([float("nan"), float("inf"), 1e13])),  # NaN / inf / out of range
        lambda: mutated(["hands", 0, "side"], rng.choice(["middle", "", 3])),       # bad literal
        lambda: mutated(["hands", 0, "fingers"], good["hands"][0]["fingers"][:rng.randrange(0, 5)]),
        lambda: mutated(["hands", 0, "palm_position"], [0.0, 0.0]),                 # short vector
        lambda: pack({k: v for k, v in good.items() if k != "seq"}),                # missing field
    ]
    out = []
    for i in range(n):
        if i % 500 == 0:   # huge: arrays up to the size limit, and just past it
            size = rng.choice([limit // 2, limit - 64, limit + 1])
            payload = pack({**good, "hands": [0] * (size // 1)})[:size] if size > limit else pack({**good, "hands": list(range(size // 9))})
        else:
            payload = makers[i % len(makers)]()
        out.append(payload)
    for p in out:  # every one must really be invalid, or the count below would be wrong
        if len(p) <= limit:
            with pytest.raises((msgspec.DecodeError, msgspec.ValidationError)):
                decode(p, HandFrame)
    return out


def test_ten_thousand_bad_payloads_are_rejected_and_counted(bus_config):
    payloads = bad_payloads(N, bus_config.max_payload_bytes)
    env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port),
               PYTHONPATH=str(ROOT), GB_LOG="ERROR")
    proc = subprocess.Popen([sys.executable, "-m", "tests.nodes_for_tests", "t_classify"], env=env, cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    got = threading.Event()
    try:
        with Bus(bus_config) as bus:
            bus.subscribe_topic("gesture/static", lambda _t, p: got.set())
            deadline = time.monotonic() + 20
            while "t_classify" not in bus.alive(timeout=0.3):
                assert time.monotonic() < deadline and proc.poll() is None, "node never came up"
            assert bus.wait_matched(["hand/frame"], 10)
            t0 = time.monotonic()
            for p in payloads:
                bus.put("hand/frame", p)
            stats = {}
            while time.monotonic() - t0 < 40:
                stats = bus.query_stats("t_classify", timeout=1) or {}
                if stats.get("received", {}).get("hand/frame", 0) >= N:
                    break
                time.sleep(0.1)
            assert proc.poll() is None, "the node died"
            print("fuzz:", N, "payloads in", round(time.monotonic() - t0, 2), "s; stats", {k: stats[k] for k in ("received", "rejected", "errors")})
            assert stats["received"]["hand/frame"] == N
            assert stats["rejected"]["hand/frame"] == N
            assert not stats["errors"] and not stats["sent"]
            bus.put("hand/frame", encode(hand_frame(2, 1.0)))
            assert got.wait(10), "no output for a valid frame after the fuzzing"
            stats = bus.query_stats("t_classify", timeout=1)
            # the valid frame's output, and the input log batch naming it (refused ones are not logged)
            assert stats["sent"] == {"gesture/static": 1, "input_log": 1} and stats["rejected"]["hand/frame"] == N
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
