"""``gesturebot record OUT.mcap [KEYEXPR...]``: record the bus to MCAP (the recorder service,
run in this process) until Ctrl-C or ``--duration``."""
from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser("record", help="record the bus (or some key expressions) to an MCAP file")
    p.add_argument("out", help="MCAP file to write ({time} is replaced; never overwritten)")
    p.add_argument("keys", nargs="*", default=["**"], metavar="KEYEXPR",
                   help="key expressions, relative to the namespace (default **: everything)")
    p.add_argument("-f", "--file", help="compose file to store in the metadata (default $GB_COMPOSE_FILE, "
                                        "else ./compose.yaml when present)")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--flush", type=float, default=0.25, help="close a chunk at least this often (s, <= 0.5)")
    p.set_defaults(func=run)


def run(args) -> int:
    import os
    from pathlib import Path

    from runtime.config import ConfigError, load_bus_config, load_struct
    from runtime.service import setup_logging
    from services.recorder.node import CONFIG, NODE

    setup_logging()
    compose = args.file or os.environ.get("GB_COMPOSE_FILE") or ("compose.yaml" if Path("compose.yaml").exists() else None)
    try:
        config = load_struct(CONFIG, {"path": args.out, "keys": args.keys, "flush_s": args.flush,
                                      "compose_file": str(Path(compose).resolve()) if compose else None},
                             "record")
        bus_cfg = load_bus_config()
    except ConfigError as exc:
        print(f"gesturebot record: {exc}", file=sys.stderr)
        return 2
    recorder = NODE(config)
    rc = recorder.serve(bus_cfg, duration=args.duration)
    s = recorder.last_stats
    print(f"recorded {s['written']} messages on {s['channels']} channels to {s['path']}", file=sys.stderr)
    return rc
