"""Hostile payloads: structured mutations of a valid message that attack the decoder itself.

Random bytes rarely reach the interesting cases; these are built at the byte level, each at the top
level, as an unknown field, and in place of a real field of the message:

* deep nesting (arrays and maps 40, 1,000 and 100,000 levels deep: the recursion a decoder walks);
* declared lengths far beyond the payload (array32 / map32 / str32 / bin32 / ext32 headers);
* msgpack extension types (fixext 1..16, ext 8/16/32), which no schema here uses;
* schema versions outside the reader's range and of the wrong type;
* boundary numbers (int64 / uint64 limits, the largest double, subnormals, -0.0, NaN, inf, the
  bus's +-1e12 bound and just past it): these may be valid; the decoder decides.

``hostile(topic, message, rng, n)`` yields ``(kind, payload, must_refuse)``.
"""
from __future__ import annotations

import math
import random
import struct
from typing import Iterator

import msgspec

from runtime.codec import known_version
from schemas.keys import MAX_PAYLOAD_BYTES

_MARK = "\x00hostile\x00"  # a string no real message holds: its encoding is replaced by raw bytes
_MARK_BYTES = msgspec.msgpack.encode(_MARK)

DEPTHS = (40, 1_000, 100_000)
BOUNDARY = (2 ** 63 - 1, -2 ** 63, 2 ** 64 - 1, 1.7976931348623157e308, -1.7976931348623157e308, 5e-324, -0.0,
            1e12, -1e12, 1.0000000000001e12, math.nan, math.inf, -math.inf, 0, -1)
BAD_VERSIONS = (0, -1, 99, 2 ** 63 - 1, -2 ** 63, "1", 1.5, None, [1])  # and the message's next version


def deep(depth: int, kind: str) -> bytes:
    """``depth`` nested one-element arrays (or one-key maps) around a nil."""
    level = b"\x91" if kind == "array" else b"\x81\xa1k"
    return level * depth + b"\xc0"


def huge_headers() -> list[tuple[str, bytes]]:
    big = b"\xff\xff\xff\xff"
    return [("array32", b"\xdd" + big + b"\xc0"), ("map32", b"\xdf" + big + b"\xa1k\xc0"),
            ("str32", b"\xdb" + big + b"ab"), ("bin32", b"\xc6" + big + b"ab"),
            ("ext32", b"\xc9" + big + b"\x05ab"), ("array16", b"\xdc\xff\xff\xc0"),
            ("map16", b"\xde\xff\xff\xa1k")]


def ext_values() -> list[tuple[str, bytes]]:
    fixext = [(f"fixext{n}", bytes([op, 5]) + b"\x00" * n)
              for op, n in ((0xD4, 1), (0xD5, 2), (0xD6, 4), (0xD7, 8), (0xD8, 16))]
    return fixext + [("ext8", b"\xc7\x03\x05abc"), ("ext16", b"\xc8\x00\x03\xffabc"),
                     ("timestamp", b"\xd6\xff" + struct.pack(">I", 0))]


def _paths(node, path=()) -> Iterator[tuple]:
    """Every path of a builtins tree below the root."""
    if isinstance(node, dict):
        items = node.items()
    elif isinstance(node, list):
        items = enumerate(node)
    else:
        return
    for k, v in items:
        yield path + (k,)
        yield from _paths(v, path + (k,))


def _with(raw, path: tuple, value):
    """A copy of ``raw`` with the value at ``path`` replaced."""
    if not path:
        return value
    copy = msgspec.msgpack.decode(msgspec.msgpack.encode(raw))
    node = copy
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return copy


def spliced(raw, path, chunk: bytes) -> bytes:
    """``raw`` encoded with ``chunk`` (raw msgpack bytes) at ``path`` (() = the whole payload;
    ``("zz_unknown",)`` = a field the schema does not have)."""
    if not path:
        return chunk
    if path == ("zz_unknown",):
        return msgspec.msgpack.encode({**raw, "zz_unknown": _MARK}).replace(_MARK_BYTES, chunk, 1)
    return msgspec.msgpack.encode(_with(raw, path, _MARK)).replace(_MARK_BYTES, chunk, 1)


def hostile(topic: str, message: msgspec.Struct, rng: random.Random, n: int) -> Iterator[tuple[str, bytes, bool]]:
    """``n`` hostile payloads for ``topic`` built from ``message``: (kind, payload, must_refuse).
    A payload with ``must_refuse`` False may or may not decode (boundary numbers)."""
    raw = msgspec.to_builtins(message)
    paths = list(_paths(raw))
    numeric = [p for p in paths if isinstance(_get(raw, p), (int, float)) and not isinstance(_get(raw, p), bool)]
    limit = MAX_PAYLOAD_BYTES[topic]
    bad_versions = BAD_VERSIONS + (known_version(type(message)) + 1,)
    chunks = ([(f"deep {k} {d}", deep(d, k)) for d in DEPTHS for k in ("array", "map")]
              + [(f"huge {name}", b) for name, b in huge_headers()]
              + [(f"ext {name}", b) for name, b in ext_values()])
    for i in range(n):
        family = i % 5
        if family <= 2:  # a structural attack, at the top, as an unknown field, or in a real field
            name, chunk = chunks[rng.randrange(len(chunks))]
            where = rng.choice([(), ("zz_unknown",), rng.choice(paths)] if paths else [()])
            payload = spliced(raw, where, chunk)
            if len(payload) > limit:
                payload = payload[:limit + 1]  # the size cap must refuse it unread
            yield name, payload, True
        elif family == 3:
            yield "version", msgspec.msgpack.encode({**raw, "v": rng.choice(bad_versions)}), True
        elif numeric:
            value = rng.choice(BOUNDARY)
            yield "boundary", msgspec.msgpack.encode(_with(raw, rng.choice(numeric), value)), False
        else:
            yield "oversized", b"\xdb" + struct.pack(">I", limit) + b"x" * limit, True


def _get(node, path):
    for p in path:
        node = node[p]
    return node
