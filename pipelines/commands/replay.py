"""``gesturebot replay IN.mcap [--speed X | --max] [--only KEYEXPR...] [--check]``.

Without ``--check``: republish the recording on the bus in log-time order (under the current
namespace), in real time scaled by ``--speed``, or as fast as the reliable publishers allow with
``--max``; ``--only`` keeps the keys matching any of the key expressions (relative to the
namespace), so a recording can stand in for live sources (e.g. ``--only hand/frame``).

With ``--check``: no bus. The compose file's nodes (the one stored in the recording, or ``-f``)
run in-process, lock-step, on the recorded inputs; their outputs are compared with the recorded
ones; the first difference is printed and the exit code is 1; 0 when every message is identical.
"""
from __future__ import annotations

import sys
import time


def register(sub) -> None:
    p = sub.add_parser("replay", help="republish a recording, or --check it reproduces its outputs")
    p.add_argument("input", help="MCAP recording")
    pace = p.add_mutually_exclusive_group()
    pace.add_argument("--speed", type=float, default=1.0, help="time scale (2 = twice as fast)")
    pace.add_argument("--max", action="store_true", help="as fast as possible")
    p.add_argument("--only", nargs="+", default=None, metavar="KEYEXPR", help="replay only matching keys")
    p.add_argument("--wait", type=float, default=2.0, help="seconds to wait for subscribers before starting")
    p.add_argument("--check", action="store_true", help="lock-step in-process run compared with the recording")
    p.add_argument("-f", "--file", help="compose file for --check (default: the one stored in the recording)")
    p.add_argument("--source", action="append", default=[], metavar="SERVICE",
                   help="with --check: take this service's outputs from the recording (repeatable)")
    p.add_argument("--services", nargs="+", metavar="SERVICE", help="with --check: run only these services")
    p.set_defaults(func=run)


def run(args) -> int:
    return check_command(args) if args.check else replay_command(args)


# ----------------------------------------------------------------------------- --check


def load_plan(path: str, compose_file: str | None, sources, only):
    from pipelines.compose import ComposeError, load, loads
    from pipelines.lockstep import nodes_from_compose
    from pipelines.recording import read_metadata

    if compose_file:
        compose = load(compose_file)
    else:
        text = read_metadata(path).get("gesturebot", {}).get("compose", "")
        if not text:
            raise ComposeError("the recording holds no compose file: pass one with -f")
        compose = loads(text)
    return nodes_from_compose(compose, sources=sources, only=only)


def check_command(args) -> int:
    from pipelines.compose import ComposeError
    from pipelines.lockstep import check
    from pipelines.recording import Recording
    from runtime.config import ConfigError

    try:
        plan = load_plan(args.input, args.file, args.source, args.services)
    except (ComposeError, ConfigError, ValueError) as exc:
        print(f"gesturebot replay --check: {exc}", file=sys.stderr)
        return 2
    if not plan.nodes:
        print("gesturebot replay --check: no node to run; skipped: "
              + "; ".join(f"{k}: {v}" for k, v in plan.skipped.items()), file=sys.stderr)
        return 2
    rec = Recording(args.input)
    messages = list(rec)
    result = check(messages, plan, namespace=rec.namespace or "gb", truncated=rec.truncated)
    for name, why in plan.skipped.items():
        print(f"  not run: {name} ({why})")
    print(f"ran {', '.join(n.service for n in plan.nodes)} lock-step on {result.inputs} recorded inputs"
          + (" (recording truncated: " + rec.error + ")" if rec.truncated else ""))
    if result.ok:
        total = sum(result.compared.values())
        print(f"OK: {total} outputs identical byte for byte: "
              + ", ".join(f"{t} {n}" for t, n in sorted(result.compared.items())))
        return 0
    d = result.difference
    print(f"DIFFERENT: {d['topic']} message #{d['index']} (recorded {d['recorded_count']}, "
          f"regenerated {d['regenerated_count']}; produced by {d['node'] or '?'})")
    print(f"  recorded:    {d['recorded']}")
    print(f"  regenerated: {d['regenerated']}")
    for topic, t in sorted(result.topics.items()):
        print(f"  {topic:16s} recorded {t['recorded']:6d}  regenerated {t['regenerated']:6d}  "
              f"identical for the first {t['identical_prefix']}")
    return 1


# ----------------------------------------------------------------------------- over the bus


def recorded_keys(path: str) -> list[str]:
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        if summary is not None:
            return sorted({c.topic for c in summary.channels.values()})
    except Exception:  # truncated: no summary
        pass
    from pipelines.recording import Recording

    return sorted({m.key for m in Recording(path)})


def replay(path: str, bus, speed: float | None = 1.0, only=None, wait: float = 2.0, log=None) -> dict:
    """Publish a recording on ``bus``; ``speed`` None = as fast as possible. Returns counts."""
    import zenoh

    from pipelines.recording import Recording
    from services.recorder.node import absolute_key

    rec = Recording(path)
    ns = bus.namespace
    filters = [zenoh.KeyExpr(absolute_key(e, ns)) for e in only] if only else None

    def relative(key: str, recorded_ns: str | None) -> str:
        if recorded_ns and key.startswith(recorded_ns + "/"):
            return key[len(recorded_ns) + 1:]
        return key.split("/", 1)[1] if "/" in key else key

    from pipelines.recording import read_metadata

    recorded_ns = read_metadata(path).get("gesturebot", {}).get("namespace")
    wanted = []
    for key in recorded_keys(path):
        topic = relative(key, recorded_ns)
        if filters is None or any(f.intersects(zenoh.KeyExpr(f"{ns}/{topic}")) for f in filters):
            wanted.append(topic)
    bus.wait_matched(wanted, wait)
    bus.match_timeout = 0.0
    sent, skipped = 0, 0
    first_log = None
    t0 = time.monotonic()
    wanted_set = set(wanted)
    for m in rec:
        topic = relative(m.key, recorded_ns)
        if topic not in wanted_set:
            skipped += 1
            continue
        if speed is not None:
            if first_log is None:
                first_log = m.log_time
            due = t0 + (m.log_time - first_log) / 1e9 / speed
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        bus.put(topic, m.payload)
        sent += 1
    return {"sent": sent, "skipped": skipped, "seconds": time.monotonic() - t0, "truncated": rec.truncated}


def replay_command(args) -> int:
    from runtime.bus import Bus
    from runtime.config import ConfigError, load_bus_config

    try:
        bus_cfg = load_bus_config()
    except ConfigError as exc:
        print(f"gesturebot replay: {exc}", file=sys.stderr)
        return 2
    if not args.max and args.speed <= 0:
        print("gesturebot replay: --speed must be > 0", file=sys.stderr)
        return 2
    with Bus(bus_cfg) as bus:
        stats = replay(args.input, bus, speed=None if args.max else args.speed, only=args.only, wait=args.wait)
        time.sleep(0.2)  # let the last reliable samples leave before the session closes
    rate = stats["sent"] / stats["seconds"] if stats["seconds"] > 0 else 0.0
    print(f"replayed {stats['sent']} messages in {stats['seconds']:.2f} s ({rate:.0f}/s)"
          + (f", {stats['skipped']} filtered out" if stats["skipped"] else "")
          + (" (recording truncated)" if stats["truncated"] else ""), file=sys.stderr)
    return 0
