"""JSON Schema export, for external tools and for the per-channel schemas of MCAP recordings."""
from __future__ import annotations

import json
from functools import lru_cache

import msgspec

from .keys import TOPICS


@lru_cache(maxsize=None)
def json_schema(cls: type) -> dict:
    """The JSON Schema of one message type (self-contained, with $defs)."""
    return msgspec.json.schema(cls)


def json_schema_bytes(cls: type) -> bytes:
    return json.dumps(json_schema(cls), sort_keys=True).encode()


def message_types() -> dict[str, type]:
    """Every message type by class name."""
    return {cls.__name__: cls for cls in TOPICS.values()}


def find_type(name: str) -> type:
    """A message type by class name or topic (``HandFrame`` or ``hand/frame``)."""
    if name in TOPICS:
        return TOPICS[name]
    types = message_types()
    if name in types:
        return types[name]
    raise KeyError(f"no message {name!r}; known: {', '.join(sorted(types))} or topics {', '.join(TOPICS)}")
