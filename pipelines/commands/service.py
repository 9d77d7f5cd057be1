"""``gesturebot service NAME [options]``: run one service in this process (what compose starts)."""
from __future__ import annotations

import argparse


def register(sub) -> None:
    p = sub.add_parser("service", help="run one service (see `gesturebot service NAME --help`)",
                       add_help=False)
    p.add_argument("name")
    p.add_argument("rest", nargs=argparse.REMAINDER)
    p.set_defaults(func=run)


def run(args) -> int:
    from pipelines.engines.catalog import load_attachment, load_service
    from runtime.service import main

    try:
        node_cls, config_cls = load_service(args.name)
    except KeyError as exc:
        print(f"gesturebot service: {exc.args[0]}")
        return 2
    return main(node_cls, config_cls, args.rest, attach=load_attachment(args.name))
