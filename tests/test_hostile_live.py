"""Hostile payloads on every key of the REAL running dataflow (the issue-11 probe, as a test).

The default dataflow with the recorder runs live under the runner while the test puts, on every
key, payloads that used to kill services (a msgpack map nested 1,000 arrays deep in an unknown
field: 1,006 bytes; the same 5 kB deep; 4-billion-element headers; extension types; schema
versions 99 and -5). Asserted: no service exits or restarts (same pid, running), every service
counts what it refused, the operator's looping sentence still ends with the can in the bowl's
task running to its end, and the recording holding those payloads reads back: every message
through ``echo``'s formatter and ``export --json`` without a traceback.
"""
from __future__ import annotations

import random
import time

import msgspec
import pytest

from pipelines.commands.echo import format_message
from pipelines.commands.export import export_json
from pipelines.hostile import deep, ext_values, huge_headers, spliced
from pipelines.recording import Recording
from schemas.examples import SAMPLES
from schemas.keys import TOPICS
from tests.waits import wait_for
from tests.test_crash import crash_compose, ended, live_pipeline

pytestmark = pytest.mark.reliability

SERVICES = ("static_classifier", "swipe_detector", "intent_fuser", "bt_executor", "pose_source", "sim_robot",
            "hand_source", "recorder")


def probe_payloads(topic: str) -> list[bytes]:
    raw = msgspec.to_builtins(SAMPLES[topic])
    out = [spliced(raw, ("zz_unknown",), deep(1_000, "array")), spliced(raw, ("zz_unknown",), deep(5_000, "array")),
           msgspec.msgpack.encode({**raw, "v": 99}), msgspec.msgpack.encode({**raw, "v": -5})]
    out += [spliced(raw, ("zz_unknown",), chunk) for _, chunk in huge_headers() + ext_values()]
    out += [chunk for _, chunk in huge_headers()]
    return out


@pytest.mark.timeout(300)
def test_hostile_payloads_on_every_key_take_no_service_down(tmp_path, bus_config):
    scenario, compose, mcap_path = crash_compose(tmp_path, seed=3, speed=3.0)
    names = compose.select(profiles=["record"])
    assert set(SERVICES) <= set(names)
    rng = random.Random(11)
    with live_pipeline(compose, names, bus_config) as (runner, tap, log):
        pids = {n: runner.procs[n].pid for n in SERVICES}
        sent = 0
        for _ in range(3):
            for topic in rng.sample(list(TOPICS), len(TOPICS)):
                for payload in probe_payloads(topic):
                    tap.bus.put(topic, payload)
                    sent += 1
        t_flood = time.time()

        def finished_after_flood() -> bool:
            with tap.lock:
                fresh = [i.id for i, t in zip(tap.intents, tap.arrivals["intent"]) if t > t_flood]
            return any(ended(tap, i) and tap.status[i].state == "succeeded" for i in fresh)

        assert wait_for(finished_after_flood, 150), "no task ran to success after the flood:\n" + log.getvalue()[-3000:]
        for n in SERVICES:
            p = runner.procs[n]
            assert p.pid == pids[n] and p.state == "running", f"{n} exited:\n" + log.getvalue()[-3000:]
        refused = {}
        for n in SERVICES:
            if n == "recorder":
                continue
            stats = tap.bus.query_stats(n, timeout=2) or {}
            refused[n] = sum(stats.get("rejected", {}).values())
            assert refused[n] > 0 and not stats.get("errors"), (n, stats)
        print(f"FIGURE hostile_live sent={sent} refused_per_service={refused} exits=0")
    assert "Traceback" not in log.getvalue(), log.getvalue()[-3000:]

    shown = 0
    for m in Recording(mcap_path):
        format_message(m.key, m.topic, m.payload, as_json=False)
        format_message(m.key, m.topic, m.payload, as_json=True)
        shown += 1
    stats = export_json(str(mcap_path), str(tmp_path / "exported.mcap"))
    assert shown > sent and stats["messages"] == shown
