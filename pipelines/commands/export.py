"""``gesturebot export --json IN.mcap OUT.mcap``: a JSON-encoded copy of a recording, for tools
that cannot decode msgpack (Foxglove): same channels, JSON Schemas, times and metadata; each
message's data is its JSON encoding (message encoding ``json``)."""
from __future__ import annotations

import sys

BAD_SHOWN = 20  # undecodable messages named one by one; the rest are counted


def register(sub) -> None:
    p = sub.add_parser("export", help="write a JSON-encoded copy of a recording (for Foxglove)")
    p.add_argument("--json", action="store_true", required=True, help="JSON message encoding (the only one)")
    p.add_argument("input")
    p.add_argument("output")
    p.set_defaults(func=run)


def export_json(src: str, dst: str) -> dict:
    from mcap.writer import CompressionType, Writer

    from pipelines.recording import Recording, check_file, problem, read_metadata, to_json
    from schemas.export import json_schema_bytes
    from schemas.keys import TOPICS

    rec = Recording(check_file(src))
    metadata = read_metadata(src)
    count = 0
    bad: list[str] = []
    with open(dst, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="gesturebot-export")
        for name, data in metadata.items():
            w.add_metadata(name, {**data, "exported_from": str(src)} if name == "gesturebot" else data)
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for m in rec:
            cid = channels.get(m.key)
            if cid is None:
                sid = 0
                if m.topic is not None:
                    cls = TOPICS[m.topic]
                    sid = schemas.get(cls.__name__) or w.register_schema(cls.__name__, "jsonschema", json_schema_bytes(cls))
                    schemas[cls.__name__] = sid
                cid = channels[m.key] = w.register_channel(m.key, "json", sid, {"topic": m.topic or ""})
            why = problem(m.topic, m.payload)
            if why is not None:  # exported as its hex dump, with the reason (pipelines/recording.py)
                bad.append(f"message #{count} on {m.key} at log time {m.log_time}: {why}")
            w.add_message(cid, log_time=m.log_time, data=to_json(m.topic, m.payload), publish_time=m.log_time,
                          sequence=m.sequence)
            count += 1
        w.finish()
    return {"messages": count, "channels": len(channels), "truncated": rec.truncated, "error": rec.error,
            "bad": bad}


def run(args) -> int:
    try:
        stats = export_json(args.input, args.output)  # a bad recording: ConfigError, refused by the CLI
    except OSError as exc:
        print(f"gesturebot export: {exc}", file=sys.stderr)
        return 2
    for line in stats["bad"][:BAD_SHOWN]:
        print(f"gesturebot export: undecodable {line}", file=sys.stderr)
    if len(stats["bad"]) > BAD_SHOWN:
        print(f"gesturebot export: ... {len(stats['bad']) - BAD_SHOWN} more undecodable messages", file=sys.stderr)
    if not stats["messages"]:
        print(f"gesturebot export: {args.input}: no message in it"
              + (f" (truncated, {stats['error']})" if stats["truncated"] else ""), file=sys.stderr)
        return 2
    print(f"exported {stats['messages']} messages on {stats['channels']} channels to {args.output}"
          + (f", {len(stats['bad'])} of them undecodable (kept as hex dumps)" if stats["bad"] else "")
          + (f" (input was truncated: {stats['error']})" if stats["truncated"] else ""), file=sys.stderr)
    return 0
