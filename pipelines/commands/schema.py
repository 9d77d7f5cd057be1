"""``gesturebot schema [NAME]``: JSON Schema of one message (class or topic name), or of all."""
from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser("schema", help="print the JSON Schema of a message (or list them)")
    p.add_argument("name", nargs="?", help="message class (HandFrame) or topic (hand/frame)")
    p.set_defaults(func=run)


def run(args) -> int:
    from schemas.export import find_type, json_schema
    from schemas.keys import TOPICS

    if args.name is None:
        for topic, cls in TOPICS.items():
            print(f"{topic:18s} {cls.__name__}")
        return 0
    try:
        cls = find_type(args.name)
    except KeyError as exc:
        print(f"gesturebot schema: {exc.args[0]}")
        return 2
    print(json.dumps(json_schema(cls), indent=2, sort_keys=True))
    return 0
