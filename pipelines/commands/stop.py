"""``gesturebot stop``: the stop key. Publishes a StopRequest on robot/stop, the key nothing but
stops travel on (under the secure profile the operator station, the viewer and the executor may put
it: ``GB_BUS_CONFIG=data/secure/bus/operator.yaml gesturebot stop``); the driver handles it ahead of
any queued input and halts within one control cycle. With ``--watch`` it waits for Enter (or any
line) and stops on each one."""
from __future__ import annotations

import sys
import time


def register(sub) -> None:
    p = sub.add_parser("stop", help="halt the robot now (the stop key)")
    p.add_argument("--watch", action="store_true", help="stay up: every Enter on stdin sends a stop")
    p.add_argument("--namespace", help="key namespace (default gb)")
    p.add_argument("--station", default="stop key", help="who is stopping, for the driver's log")
    p.set_defaults(func=run)


def run(args) -> int:
    from runtime.bus import Bus
    from runtime.codec import encode
    from runtime.config import load_bus_config
    from schemas import StopRequest

    with Bus(load_bus_config(namespace=args.namespace), match_timeout=2.0) as bus:
        def send() -> None:
            bus.put("robot/stop", encode(StopRequest(stamp=time.time(), station=args.station)))
            print(f"stop sent on robot/stop ({args.station})", flush=True)

        send()
        if args.watch:
            for _ in sys.stdin:
                send()
    return 0
