"""``gesturebot stop``: the stop key. Publishes a Stop command on robot/cmd; the driver halts within
one control cycle. With ``--watch`` it waits for Enter (or any line) and stops on each one."""
from __future__ import annotations

import sys
import time


def register(sub) -> None:
    p = sub.add_parser("stop", help="halt the robot now (the stop key)")
    p.add_argument("--watch", action="store_true", help="stay up: every Enter on stdin sends a stop")
    p.add_argument("--namespace", help="key namespace (default gb)")
    p.set_defaults(func=run)


def run(args) -> int:
    from runtime.bus import Bus
    from runtime.codec import encode
    from runtime.config import load_bus_config
    from schemas import RobotCommand, Stop

    with Bus(load_bus_config(namespace=args.namespace), match_timeout=2.0) as bus:
        def send() -> None:
            cid = f"stop-key-{time.time_ns()}"
            bus.put("robot/cmd", encode(RobotCommand(stamp=time.time(), id=cid, op=Stop())))
            print(f"stop sent ({cid})", flush=True)

        send()
        if args.watch:
            for _ in sys.stdin:
                send()
    return 0
