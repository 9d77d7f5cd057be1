"""Wire codec: msgpack via msgspec, one cached typed decoder per message type."""
from __future__ import annotations

from functools import lru_cache

import msgspec

_encoder = msgspec.msgpack.Encoder()


def encode(msg: msgspec.Struct) -> bytes:
    return _encoder.encode(msg)


@lru_cache(maxsize=None)
def decoder(cls: type) -> msgspec.msgpack.Decoder:
    return msgspec.msgpack.Decoder(cls)


def decode(payload: bytes, cls: type):
    """Decode and validate; raises msgspec.DecodeError / ValidationError naming what was wrong."""
    return decoder(cls).decode(payload)
