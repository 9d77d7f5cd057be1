"""``gesturebot ps``: the services alive on the bus (their liveliness tokens), with their counters."""
from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("ps", help="list live services (liveliness tokens) and their message counters")
    p.add_argument("--timeout", type=float, default=1.0, help="seconds to wait for answers")
    p.add_argument("--json", action="store_true", help="one JSON object per service")
    p.set_defaults(func=run)


def live_services(bus, timeout: float) -> list[str]:
    """Names with a live health token: a liveliness subscriber with history, listened to for
    ``timeout`` s (a fresh session needs a moment to learn the mesh's tokens), plus a query."""
    import threading
    import time

    from schemas.keys import health_key

    prefix = health_key("", bus.namespace)
    seen: set[str] = set()
    lock = threading.Lock()

    def on_token(sample) -> None:
        import zenoh

        with lock:
            name = str(sample.key_expr)[len(prefix):]
            (seen.add if sample.kind == zenoh.SampleKind.PUT else seen.discard)(name)

    sub = bus.session.liveliness().declare_subscriber(prefix + "*", on_token, history=True)
    try:
        time.sleep(timeout / 2)
        queried = bus.alive(timeout=timeout / 2)
    finally:
        sub.undeclare()
    with lock:
        return sorted(seen | set(queried))


def run(args) -> int:
    from runtime.bus import Bus
    from runtime.config import load_bus_config

    with Bus(load_bus_config()) as bus:
        names = live_services(bus, args.timeout)
        rows = [(name, bus.query_stats(name, timeout=args.timeout) or {}) for name in names]
    if args.json:
        for name, stats in rows:
            print(json.dumps({"service": name, **stats}, sort_keys=True))
        return 0
    if not rows:
        print("no live services")
        return 0
    print(f"{'SERVICE':20s} {'RECEIVED':>10s} {'SENT':>10s} {'REJECTED':>9s} {'ERRORS':>7s}  LAST PROBLEM")
    for name, stats in rows:
        problem = stats.get("last_error") or stats.get("last_rejection") or ""
        print(f"{name:20s} {total(stats, 'received'):10d} {total(stats, 'sent'):10d} "
              f"{total(stats, 'rejected'):9d} {total(stats, 'errors'):7d}  {problem[:80]}")
    return 0


def total(stats: dict, field: str) -> int:
    """A counter's total: services count per key (a mapping), the recorder and router in one
    number; anything else a stats answer holds counts as 0."""
    value = stats.get(field)
    if isinstance(value, dict):
        return sum(v for v in value.values() if isinstance(v, int))
    return value if isinstance(value, int) else 0
