"""``gesturebot replay IN.mcap [--speed X | --max] [--only KEYEXPR...] [--check]``.

Without ``--check``: republish the recording on the bus in log-time order (under the current
namespace), in real time scaled by ``--speed``, or as fast as the reliable publishers allow with
``--max``; ``--only`` keeps the keys matching any of the key expressions (relative to the
namespace), so a recording can stand in for live sources (e.g. ``--only hand/frame``). The
recorded nodes' input logs are not republished: they describe the recorded run's nodes.

With ``--check``: no bus. Every node lifetime the recording holds is rebuilt in-process, as it
was (its recorded type and config; ``-f`` builds them from a compose file instead), and fed exactly
the inputs it consumed, in its own order (its input log, pipelines/replay_check.py); every output
is compared byte for byte with the recorded one. Exit 0 when every output of every checked node is
identical; 1 on a difference (the node, the input that led to it, the first differing field) or
when nothing was compared; 2 when the file cannot be read as a recording.
"""
from __future__ import annotations

import sys
import time

SHOWN = 20  # damaged or undecodable messages named one by one; the rest are counted


def register(sub) -> None:
    p = sub.add_parser("replay", help="republish a recording, or --check it reproduces its outputs")
    p.add_argument("input", help="MCAP recording")
    pace = p.add_mutually_exclusive_group()
    pace.add_argument("--speed", type=float, default=1.0, help="time scale (2 = twice as fast)")
    pace.add_argument("--max", action="store_true", help="as fast as possible")
    p.add_argument("--only", nargs="+", default=None, metavar="KEYEXPR", help="replay only matching keys")
    p.add_argument("--wait", type=float, default=2.0, help="seconds to wait for subscribers before starting")
    p.add_argument("--check", action="store_true", help="lock-step in-process run compared with the recording")
    p.add_argument("-f", "--file", help="with --check: build the nodes from this compose file instead of "
                                        "the configs the recording holds (check a changed pipeline)")
    p.add_argument("--source", action="append", default=[], metavar="SERVICE",
                   help="with --check: do not check this service (repeatable)")
    p.add_argument("--services", nargs="+", metavar="SERVICE", help="with --check: check only these services")
    p.set_defaults(func=run)


def run(args) -> int:
    return check_command(args) if args.check else replay_command(args)


# ----------------------------------------------------------------------------- --check


def check_command(args) -> int:
    from pipelines.engines.compose import ComposeError, load
    from pipelines.recording import read_checked
    from pipelines.replay_check import CheckError, node_from_compose, node_from_start, run_check
    from runtime.config import ConfigError

    def fail(why: str) -> int:
        print(f"gesturebot replay --check: {why}", file=sys.stderr)
        return 2

    try:
        build = node_from_compose(load(args.file)) if args.file else node_from_start
        rec, messages = read_checked(args.input)
    except (ComposeError, ConfigError) as exc:  # a bad recording is a ConfigError too
        return fail(str(exc))
    if rec.truncated:
        print(f"recording truncated (a recorder killed mid-write?): {rec.error}; checking the "
              f"{len(messages)} messages before the cut")
    t0 = time.monotonic()
    try:
        report = run_check(messages, namespace=rec.namespace or "gb", truncated=rec.truncated, build=build,
                           services=set(args.services) if args.services else None, exclude=args.source,
                           progress=show_progress)
    except CheckError as exc:
        return fail(f"{args.input}: {exc}")
    print_report(report, rec.metadata.get("gesturebot", {}), time.monotonic() - t0)
    return 0 if report.ok else 1


def show_progress(done: int, total: int, service: str) -> None:
    print(f"  ... {done}/{total} inputs replayed ({100 * done / max(total, 1):.0f} %, {service})",
          file=sys.stderr, flush=True)


def print_report(report, metadata: dict, wall_s: float) -> None:
    from runtime.provenance import code_version

    index = report.index
    span = index.seconds(index.last_time)
    print(f"{index.messages} messages over {span:.1f} s; recorded with {metadata.get('code_version') or 'unknown code'}"
          + ("" if metadata.get("code_version") in (None, code_version()) else f" (checked with {code_version()})"))
    for change in report.data_changes[:SHOWN]:
        print(f"  data file differs from the recorded run's: {change}")
    for service, why in sorted(report.sources.items()):
        print(f"  {service:18s} {why}: its recorded outputs are inputs")
    for line in index.bad_logs[:SHOWN]:
        print(f"  damaged: {line}")
    for line in index.bad_messages[:SHOWN]:
        print(f"  undecodable: {line}")
    if len(index.bad_messages) > SHOWN:
        print(f"  ... {len(index.bad_messages) - SHOWN} more undecodable messages")
    for n in report.nodes:
        if n.skipped:
            print(f"  {n.service:18s} not checked: {n.skipped}")
            continue
        outputs = ", ".join(f"{c} {t}" for t, c in sorted(n.compared.items())) or "no output"
        extra = (f", {n.by_digest} more by digest (not in the recording)" if n.by_digest else "") + \
                (f", {n.rejected} inputs refused as live" if n.rejected else "")
        verdict = "ok" if n.ok else "DIFFERENT" if n.divergence else "FAILED"
        print(f"  {n.service:18s} {verdict:9s} {n.lifetimes} lifetime(s), {n.inputs} inputs: {outputs}{extra}")
        for note in n.notes:
            print(f"      note: {note}")
        if n.failure:
            print(f"      {n.failure}")
    for n in report.nodes:
        d = n.divergence
        if d is None:
            continue
        print(f"DIFFERENT: {d.service} (lifetime {d.lifetime}), its input #{d.step}: {d.input}")
        print(f"  led to {d.output}, first differing field {d.field}:")
        print(f"    recorded    {d.recorded_value}")
        print(f"    regenerated {d.regenerated_value}")
        print(f"  recorded:    {d.recorded}")
        print(f"  regenerated: {d.regenerated}")
    rate = f" in {wall_s:.1f} s"
    if report.ok:
        print(f"OK: {report.compared} outputs of {sum(1 for n in report.nodes if not n.skipped)} nodes "
              f"identical byte for byte{rate}")
    elif report.compared == 0 and all(n.ok or n.skipped for n in report.nodes):
        print(f"FAILED: no output compared{rate}: nothing was checked")
    else:
        print(f"FAILED{rate}")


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
    from schemas.keys import INPUT_LOG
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
        if topic.startswith(INPUT_LOG + "/"):
            continue  # what the recorded nodes consumed: a recorder of this replay logs its own nodes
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
    from pipelines.recording import check_file
    from runtime.bus import Bus
    from runtime.config import load_bus_config

    bus_cfg = load_bus_config()  # a bad bus config or file: ConfigError, refused by the CLI
    if not args.max and args.speed <= 0:
        print("gesturebot replay: --speed must be > 0", file=sys.stderr)
        return 2
    check_file(args.input)
    with Bus(bus_cfg) as bus:
        stats = replay(args.input, bus, speed=None if args.max else args.speed, only=args.only, wait=args.wait)
        time.sleep(0.2)  # let the last reliable samples leave before the session closes
    rate = stats["sent"] / stats["seconds"] if stats["seconds"] > 0 else 0.0
    print(f"replayed {stats['sent']} messages in {stats['seconds']:.2f} s ({rate:.0f}/s)"
          + (f", {stats['skipped']} filtered out" if stats["skipped"] else "")
          + (" (recording truncated)" if stats["truncated"] else ""), file=sys.stderr)
    return 0
