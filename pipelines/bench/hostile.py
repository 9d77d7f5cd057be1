"""``gesturebot bench hostile [--per-key N] [--json]``: the long run of the hostile-input fuzzer.

Every dispatch service (in-process, through runtime.node.Dispatcher: the code path its Zenoh
adapter runs) gets ``--per-key`` hostile payloads (pipelines/hostile.py) on each of its inputs,
default 10^5. Counted per service: exits (an exception escaping ``deliver``; target 0), handler
errors, payloads refused, valid boundary messages accepted, and the cost of a refusal. Then the
tools that read recordings get the same payloads: one MCAP written by the recorder's sink holding a
sample of them on every key, read back through ``Recording``, echo's formatter and ``export --json``.
"""
from __future__ import annotations

import argparse
import random
import tempfile
import time
from pathlib import Path

from pipelines.bench._report import emit, table

SKIP = {"recorder", "router", "viewer"}  # own adapters: the recorder's tools are run below
CONFIGS = {"sim_robot": {"scene": "bowl_can"}}


def fuzz_service(name: str, per_key: int, seed: int) -> dict:
    from pipelines.engines.catalog import make_node
    from pipelines.hostile import hostile
    from runtime.node import Dispatcher
    from schemas.examples import SAMPLES

    node = make_node(name, CONFIGS.get(name))
    d = Dispatcher(node, clock=getattr(type(node), "default_clock", "sim"))
    rng = random.Random(f"{seed}-{name}")
    exits = refused_must = must = 0
    t0 = time.perf_counter()
    for topic in d.inputs:
        for _, payload, must_refuse in hostile(topic, SAMPLES[topic], rng, per_key):
            before = d.rejected[topic]
            try:
                d.deliver(topic, payload)
            except BaseException:  # noqa: BLE001 - exactly what must never happen
                exits += 1
                continue
            if must_refuse:
                must += 1
                refused_must += d.rejected[topic] - before
    wall = time.perf_counter() - t0
    n = per_key * len(d.inputs)
    node.close()
    return {"service": name, "keys": len(d.inputs), "payloads": n, "exits": exits,
            "handler_errors": sum(d.errors.values()), "must_refuse": must, "refused": refused_must,
            "accepted": n - sum(d.rejected.values()), "us_per_payload": wall / max(n, 1) * 1e6}


def fuzz_tools(per_key: int, seed: int) -> dict:
    """The recorder's sink, the reader, echo's formatter and export on a poisoned recording."""
    from pipelines.commands.echo import format_message
    from pipelines.commands.export import export_json
    from pipelines.hostile import hostile
    from pipelines.recording import Recording
    from schemas.examples import SAMPLES
    from services.recorder.caps import RecorderCaps
    from services.recorder.node import McapSink

    rng = random.Random(f"{seed}-tools")
    exits = written = shown = 0
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "poisoned.mcap", Path(tmp) / "exported.mcap"
        sink = McapSink(src, "gb", {"bench": "hostile"}, caps=RecorderCaps())
        t_ns = 0
        for topic, msg in SAMPLES.items():
            for _, payload, _ in hostile(topic, msg, rng, per_key):
                t_ns += 1_000_000  # 1 kHz of log time: under the rate cap
                sink.put(f"gb/{topic}", payload, log_time_ns=t_ns)
        stats = sink.close()
        written = stats["written"]
        for m in Recording(src):
            for as_json in (False, True):
                try:
                    format_message(m.key, m.topic, m.payload, as_json)
                except BaseException:  # noqa: BLE001
                    exits += 1
            shown += 1
        try:
            exported = export_json(str(src), str(dst))["messages"]
        except BaseException:  # noqa: BLE001
            exits, exported = exits + 1, 0
    return {"written": written, "dropped_by_caps": sum(sum(v.values()) for v in stats["dropped"].values()),
            "read_back": shown, "exported": exported, "exits": exits}


def main(argv=None) -> int:
    from pipelines.engines.catalog import service_names

    p = argparse.ArgumentParser(prog="gesturebot bench hostile", description=__doc__.split("\n\n")[0])
    p.add_argument("--per-key", type=int, default=100_000, help="hostile payloads per input key per service")
    p.add_argument("--tools-per-key", type=int, default=2_000, help="payloads per key in the poisoned recording")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    rows = []
    for name in service_names():
        if name in SKIP:
            continue
        rows.append(fuzz_service(name, args.per_key, args.seed))
        r = rows[-1]
        print(f"  {name}: {r['payloads']} payloads, {r['exits']} exits, {r['us_per_payload']:.0f} us each", flush=True)
    tools = fuzz_tools(args.tools_per_key, args.seed)
    text = table(["service", "keys", "payloads", "exits", "handler errors", "must refuse", "refused", "accepted",
                  "us / payload"],
                 [[r["service"], r["keys"], r["payloads"], r["exits"], r["handler_errors"], r["must_refuse"],
                   r["refused"], r["accepted"], r["us_per_payload"]] for r in rows],
                 title=f"hostile payloads, {args.per_key} per input key (target: 0 exits, every must-refuse refused)")
    text += (f"\n\npoisoned recording: {tools['written']} written ({tools['dropped_by_caps']} dropped by the caps), "
             f"{tools['read_back']} read back through echo's formatter, {tools['exported']} exported, "
             f"{tools['exits']} exits")
    emit({"services": rows, "tools": tools}, args.json, text)
    failed = any(r["exits"] or r["refused"] != r["must_refuse"] for r in rows) or tools["exits"]
    return 1 if failed else 0
