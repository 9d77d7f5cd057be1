"""Reading gesturebot recordings (MCAP) for replay, export, checks and viewers.

Messages come back in log-time order (a small reorder buffer absorbs the recorder's
receive-thread jitter), and a truncated file -- a recorder killed mid-write -- yields every
message of every chunk that was closed, then stops: ``Recording.truncated`` says so.
"""
from __future__ import annotations

import heapq
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional

import msgspec

from runtime.config import ConfigError
from schemas.keys import TOPICS

REORDER_WINDOW = 4096  # messages held back to restore log-time order
MCAP_MAGIC = b"\x89MCAP0\r\n"


class RecordingError(ConfigError):
    """A file that is no recording to read (one line naming the problem). A ConfigError, so a
    command given one is refused before it starts, like any other bad file (pipelines/cli.py)."""


def check_file(path: str | Path) -> Path:
    """``path`` if it names a readable MCAP file, else RecordingError saying what it is instead."""
    p = Path(path)
    try:
        if not p.exists():
            raise RecordingError(f"{path}: no such file")
        if p.is_dir():
            raise RecordingError(f"{path}: a folder, not an MCAP file")
        with open(p, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read it: {exc.strerror or exc}") from None
    if not head:
        raise RecordingError(f"{path}: empty file (0 bytes), not a recording")
    if head != MCAP_MAGIC:
        raise RecordingError(f"{path}: not an MCAP file (it starts with {head[:8]!r})")
    return p


def read_checked(path: str | Path) -> tuple["Recording", list["Recorded"]]:
    """Every readable message of an MCAP file, or RecordingError when it holds none."""
    rec = Recording(check_file(path))
    messages = list(rec)
    if not messages:
        why = f"truncated, {rec.error}" if rec.truncated else "the file ends before any message"
        raise RecordingError(f"{path}: no message in it ({why})")
    return rec, messages


@dataclass(frozen=True)
class Recorded:
    log_time: int          # ns
    key: str               # the key it was recorded on (MCAP channel topic)
    topic: Optional[str]   # registry topic (hand/frame), None when unregistered
    payload: bytes
    sequence: int = 0


@dataclass
class Recording:
    """One pass over an MCAP file. Iterate it for messages; metadata fills in as it is read
    (the recorder writes its metadata first), ``truncated``/``error`` once the end is reached."""

    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    truncated: bool = False
    error: str = ""

    def _records(self):
        from mcap.records import Channel, Message, Metadata
        from mcap.stream_reader import StreamReader

        channels: dict[int, Channel] = {}
        with open(self.path, "rb") as f:
            reader = StreamReader(f, validate_crcs=False, record_size_limit=1 << 31)
            records = reader.records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    return
                except Exception as exc:  # truncated or corrupt tail: keep what was read
                    why = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
                    self.truncated = True
                    self.error = f"the file ends mid-record after {f.tell()} bytes ({why})"
                    return
                if isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    self.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Message):
                    ch = channels.get(record.channel_id)
                    if ch is None:
                        continue
                    topic = ch.metadata.get("topic") or None
                    yield Recorded(record.log_time, ch.topic, topic if topic in TOPICS else None,
                                   record.data, record.sequence)

    def __iter__(self) -> Iterator[Recorded]:
        heap: list = []
        n = 0
        for rec in self._records():
            heapq.heappush(heap, (rec.log_time, n, rec))
            n += 1
            if len(heap) > REORDER_WINDOW:
                yield heapq.heappop(heap)[2]
        while heap:
            yield heapq.heappop(heap)[2]

    @property
    def namespace(self) -> Optional[str]:
        return self.metadata.get("gesturebot", {}).get("namespace")


def read(path: str | Path) -> list[Recorded]:
    """Every readable message of a recording, in log-time order."""
    return list(Recording(Path(path)))


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The metadata records of a recording (from the summary when the file is complete)."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            return {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except Exception:  # no summary (truncated): scan until the first message is read
        rec = Recording(Path(path))
        for _ in rec._records():
            break
        return rec.metadata


RAW_MAX_DEPTH = 32  # an unregistered payload nested deeper than this is shown as bytes, not data


def problem(topic: Optional[str], payload: bytes) -> Optional[str]:
    """Why a message does not decode as its registered type (None when it does, or has none)."""
    from runtime.codec import Rejected, decode

    if topic not in TOPICS:
        return None
    try:
        decode(payload, TOPICS[topic])
    except Rejected as exc:
        return str(exc)
    return None


def to_builtins(topic: Optional[str], payload: bytes):
    """A message as plain data: decoded with its registered type when it validates, else raw
    msgpack (ext values as ``{"_ext": code, "hex": ...}``), else ``{"_undecodable": why, ...}``.
    Never raises, whatever the bytes: echo, export and the viewers print what they are given."""
    from runtime.codec import Rejected, decode

    if topic in TOPICS:
        try:
            return msgspec.to_builtins(decode(payload, TOPICS[topic]))
        except Rejected:
            pass
    try:
        data = msgspec.msgpack.decode(payload, ext_hook=lambda code, raw: {"_ext": code, "hex": raw.hex()})
        why = "" if _depth_at_most(data, RAW_MAX_DEPTH) else f"nested deeper than {RAW_MAX_DEPTH}"
    except Exception as exc:  # malformed, truncated, nested past the interpreter's recursion limit
        why = f"{type(exc).__name__}: {exc}"[:200]
    if not why:
        return data
    return {"_undecodable": why, "bytes": len(payload), "hex": payload[:256].hex()}


def _depth_at_most(data, limit: int) -> bool:
    """Whether ``data``'s containers nest at most ``limit`` deep (iteratively: no recursion)."""
    level = [data]
    for _ in range(limit + 1):
        level = [x for c in level if isinstance(c, (list, dict))
                 for x in (c.values() if isinstance(c, dict) else c)]
        if not level:
            return True
    return False


def to_json(topic: Optional[str], payload: bytes) -> bytes:
    """JSON bytes of a message (see to_builtins); non-JSON values such as raw bytes become strings."""
    return msgspec.json.encode(to_builtins(topic, payload), enc_hook=repr)


def describe(topic: Optional[str], payload: bytes) -> str:
    return json.dumps(to_builtins(topic, payload), sort_keys=True, default=repr)
