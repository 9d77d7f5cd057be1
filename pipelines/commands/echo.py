"""``gesturebot echo KEYEXPR [--json]``: print live messages decoded, like ``ros2 topic echo``."""
from __future__ import annotations

import queue
import sys


def register(sub) -> None:
    p = sub.add_parser("echo", help="print live messages of a key expression, decoded")
    p.add_argument("key", nargs="?", default="**", metavar="KEYEXPR",
                   help="relative to the namespace (hand/frame, gesture/*, **) or absolute (gb/intent)")
    p.add_argument("--json", action="store_true", help='one JSON object per line: {"key", "message"}')
    p.add_argument("-n", "--count", type=int, help="exit after this many messages")
    p.add_argument("--timeout", type=float, help="exit after this many seconds")
    p.set_defaults(func=run)


def format_message(key: str, topic, payload: bytes, as_json: bool) -> str:
    import json

    import yaml

    from pipelines.recording import to_builtins

    data = to_builtins(topic, payload)
    if as_json:
        return json.dumps({"key": key, "message": data}, sort_keys=True, default=repr)
    return f"--- {key}\n" + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120).rstrip()


def run(args) -> int:
    import time

    from runtime.bus import Bus
    from runtime.config import load_bus_config
    from schemas.keys import topic_of
    from services.recorder.node import absolute_key

    cfg = load_bus_config()
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    shown = 0
    deadline = None if args.timeout is None else time.monotonic() + args.timeout
    try:
        with Bus(cfg) as bus:
            bus.subscribe(absolute_key(args.key, cfg.namespace), lambda k, p: inbox.put((k, p)))
            while args.count is None or shown < args.count:
                if deadline is not None and time.monotonic() >= deadline:
                    break
                try:
                    key, payload = inbox.get(timeout=0.1)
                except queue.Empty:
                    continue
                print(format_message(key, topic_of(key, cfg.namespace), payload, args.json), flush=True)
                shown += 1
    except KeyboardInterrupt:
        pass
    except BrokenPipeError:  # `| head`
        sys.stderr.close()
    return 0
