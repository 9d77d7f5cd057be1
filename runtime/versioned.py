"""Files that are one JSON document naming its ``format`` and ``version`` (models, profiles):
read with the format and version checked before the rest is decoded, so an old or foreign file is
refused with the reason, the path and the command that writes a good one."""
from __future__ import annotations

from pathlib import Path
from typing import TypeVar

import msgspec

T = TypeVar("T")


class _Header(msgspec.Struct):
    format: str = ""
    version: int = 0


def read_versioned(path: str | Path, kind: type[T], fmt: str, version: int, what: str, writer: str,
                   error: type[Exception]) -> T:
    """The document at ``path`` decoded as ``kind``; ``error(message)`` names ``what`` and the path
    for an unreadable file, another format, another version or fields that do not fit, and
    ``writer``, the command that makes a current one."""
    path = Path(path)
    try:
        raw = path.read_bytes()
        head = msgspec.json.decode(raw, type=_Header)
    except (OSError, msgspec.DecodeError) as e:
        raise error(f"{what} {path}: cannot read it ({e})") from e
    if head.format != fmt:
        raise error(f"{what} {path}: format {head.format!r} is not {fmt!r} (a {what}, written by '{writer}')")
    if head.version != version:
        raise error(f"{what} {path}: version {head.version} is not supported (this code reads version {version}; "
                    f"make a new one with '{writer}')")
    try:
        return msgspec.json.decode(raw, type=kind)
    except (msgspec.ValidationError, ValueError) as e:
        raise error(f"{what} {path}: {e}") from e


def write_versioned(doc: msgspec.Struct, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(msgspec.json.encode(doc))
    return path
