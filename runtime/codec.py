"""Wire codec: msgpack via msgspec, one cached typed decoder per message type.

``decode`` is the one gate every received payload goes through (services, recorder tools, replay):
whatever the bytes hold, it returns a validated message or raises ``Rejected`` with the reason,
never another exception. What bounds a hostile payload before it costs anything:

* size: callers cap the payload per key (``schemas.keys.MAX_PAYLOAD_BYTES``) before decoding;
* shape: every schema refuses unknown fields (``schemas.base.Record``), so the decoder stops at the
  first byte that leaves the schema, and nesting can never go deeper than the schema itself;
* declared lengths: msgspec checks an array, map or string header against the bytes that are left
  before allocating anything (a 4-billion-element header in a 10-byte payload is refused at once);
* version: ``v`` must lie between 1 and the version this code knows, and the error names it.
"""
from __future__ import annotations

from functools import lru_cache

import msgspec

_encoder = msgspec.msgpack.Encoder()


class Rejected(msgspec.ValidationError):
    """A payload this reader refuses; the message says why (field path, version, size...)."""


class _Version(msgspec.Struct):
    """Just the version of a payload, read to explain a refusal."""

    v: int = 1


def encode(msg: msgspec.Struct) -> bytes:
    return _encoder.encode(msg)


@lru_cache(maxsize=None)
def decoder(cls: type) -> msgspec.msgpack.Decoder:
    return msgspec.msgpack.Decoder(cls)


@lru_cache(maxsize=None)
def known_version(cls: type) -> int:
    """The schema version ``cls`` writes (the default of its ``v`` field), 0 when it has none."""
    for f in msgspec.structs.fields(cls):
        if f.name == "v":
            return int(f.default)
    return 0


def decode(payload: bytes, cls: type):
    """Decode and validate ``payload`` as ``cls``; raises ``Rejected`` naming what was wrong."""
    try:
        msg = decoder(cls).decode(payload)
    except Exception as exc:  # DecodeError, ValidationError, RecursionError, MemoryError, ...
        raise Rejected(_version_problem(payload, cls) or _describe(exc)) from None
    newest = known_version(cls)
    if newest and not 1 <= msg.v <= newest:
        raise Rejected(_unknown_version(msg.v, cls))
    return msg


def _describe(exc: Exception) -> str:
    if isinstance(exc, msgspec.DecodeError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"[:300]


def _unknown_version(v: int, cls: type) -> str:
    return f"unknown schema version {v} of {cls.__name__} (this reader knows 1..{known_version(cls)})"


def _version_problem(payload: bytes, cls: type) -> str:
    """Why a payload that failed to decode failed, when its version explains it (a newer writer's
    added field is refused as a newer version, not as an unknown field)."""
    newest = known_version(cls)
    if not newest:
        return ""
    try:
        v = msgspec.msgpack.decode(payload, type=_Version).v
    except Exception:  # not even a map with an integer v: the typed decoder's reason says more
        return ""
    return "" if 1 <= v <= newest else _unknown_version(v, cls)
