"""The recorder: everything under ``<ns>/**`` to MCAP, wire bytes untouched.

Each key becomes one MCAP channel (topic = the full key, message encoding ``msgpack``) with the
JSON Schema of its registered message type (schema encoding ``jsonschema``, name = class name);
keys outside the registry are kept too, without a schema. Chunks are zstd-compressed and closed
at least every ``flush_s`` seconds (default 0.25 s), then flushed to the OS, so a recorder killed
mid-write leaves a file whose every closed chunk reads back with a non-seeking reader. A metadata
record ``gesturebot`` holds the version, code version, git commit, data file hashes, compose file
and text, profiles, recorder and bus config. Each key is capped in payload size and rate
(caps.py); what is dropped is counted, logged, in the stats, and listed in a ``gesturebot.drops``
metadata record when the file closes.

The Zenoh callbacks only enqueue ``(receive time, key, bytes)``; one writer thread owns the MCAP
writer, so a slow disk delays writing but drops nothing within the caps (the queue is unbounded;
its depth is in the stats).
"""
from __future__ import annotations

import datetime as _dt
import json
import logging
import os
import queue
import signal
import socket
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import msgspec

from runtime.node import Node
from runtime.provenance import provenance
from schemas.export import json_schema_bytes
from schemas.keys import TOPICS, topic_of

from .caps import Admission, RecorderCaps, drop_metadata

log = logging.getLogger("gesturebot.recorder")

MESSAGE_ENCODING = "msgpack"
SCHEMA_ENCODING = "jsonschema"
METADATA_NAME = "gesturebot"
ROOT = Path(__file__).resolve().parent.parent.parent


class RecorderConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """``path`` may hold ``{time}`` (local YYYYmmdd-HHMMSS); an existing file is never overwritten
    (``-1``, ``-2``... is appended). ``keys`` are key expressions, relative to the namespace unless
    they already start with it (``**`` = everything)."""

    path: str = "recordings/{time}.mcap"
    keys: list[str] = msgspec.field(default_factory=lambda: ["**"])
    flush_s: float = 0.25
    chunk_bytes: int = 1 << 20
    compression: Literal["zstd", "lz4", "none"] = "zstd"
    compose_file: Optional[str] = None  # default: $GB_COMPOSE_FILE (set by the runner)
    caps: RecorderCaps = msgspec.field(default_factory=RecorderCaps)

    def __post_init__(self) -> None:
        if not 0 < self.flush_s <= 0.5:
            raise ValueError(f"flush_s must be in (0, 0.5] s, got {self.flush_s}")


def absolute_key(expr: str, namespace: str) -> str:
    """A key expression under the namespace: ``hand/frame`` -> ``gb/hand/frame``; ``**`` ->
    ``gb/**``; an expression already starting with ``<ns>/`` or ``@`` is kept as is."""
    if expr == namespace or expr.startswith(namespace + "/") or expr.startswith("@"):
        return expr
    return f"{namespace}/{expr.lstrip('/')}"


@dataclass(frozen=True)
class ChannelSpec:
    """What the MCAP channel of one key looks like."""

    key: str
    topic: Optional[str]          # registry topic, None when unregistered
    schema_name: str
    schema: bytes
    metadata: dict


def channel_spec(key: str, namespace: str) -> ChannelSpec:
    topic = topic_of(key, namespace)
    meta = {"namespace": namespace, "topic": topic or ""}
    if topic is None:
        return ChannelSpec(key, None, "", b"", meta)
    cls = TOPICS[topic]
    return ChannelSpec(key, topic, cls.__name__, json_schema_bytes(cls), meta)


def unique_path(template: str) -> Path:
    path = Path(template.replace("{time}", _dt.datetime.now().strftime("%Y%m%d-%H%M%S")))
    if not path.exists():
        return path
    n = 1
    while path.with_name(f"{path.stem}-{n}{path.suffix}").exists():
        n += 1
    return path.with_name(f"{path.stem}-{n}{path.suffix}")


def git_commit() -> str:
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                             timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return sha + ("-dirty" if sha and dirty else "") if sha else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_metadata(config: RecorderConfig, bus_cfg, keys: list[str]) -> dict[str, str]:
    compose_path = config.compose_file or os.environ.get("GB_COMPOSE_FILE", "")
    compose_text = ""
    if compose_path:
        try:
            compose_text = Path(compose_path).read_text()
        except OSError as exc:
            compose_text = f"# unreadable: {exc}"
    bus = {k: v for k, v in msgspec.to_builtins(bus_cfg).items() if k not in ("password", "user", "tls")}
    return {
        **provenance(),
        "git_commit": git_commit(),
        "compose_file": compose_path,
        "compose": compose_text,
        "profiles": os.environ.get("GB_PROFILES", ""),
        "config": json.dumps(msgspec.to_builtins(config), sort_keys=True),
        "bus": json.dumps(bus, sort_keys=True),
        "namespace": bus_cfg.namespace,
        "keys": json.dumps(keys),
        "host": socket.gethostname(),
        "started": _dt.datetime.now(_dt.timezone.utc).isoformat(),
    }


class McapSink:
    """An MCAP file fed from any thread; one writer thread, chunks closed every ``flush_s``."""

    def __init__(self, path: str | Path, namespace: str, metadata: dict[str, str],
                 flush_s: float = 0.25, chunk_bytes: int = 1 << 20, compression: str = "zstd",
                 caps: Optional[RecorderCaps] = None) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.namespace = namespace
        self.flush_s = flush_s
        self._file = open(self.path, "wb")
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        self._writer = Writer(self._file, chunk_size=chunk_bytes, compression=comp)
        self._writer.start(profile="", library="gesturebot-recorder")
        self._writer.add_metadata(METADATA_NAME, metadata)
        self._file.flush()
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._stop = threading.Event()
        self.admission = Admission(caps, namespace) if caps is not None else None
        self.received = 0
        self.written = 0
        self.chunks = 0
        self._last_time = 0
        self._thread = threading.Thread(target=self._loop, name="mcap-writer", daemon=True)
        self._thread.start()

    # called from Zenoh threads
    def put(self, key: str, payload: bytes, log_time_ns: Optional[int] = None) -> None:
        self.received += 1
        t = log_time_ns or time.time_ns()
        if self.admission is None or self.admission.admit(key, len(payload), t):
            self._queue.put((t, key, payload))

    def backlog(self) -> int:
        return self._queue.qsize()

    def _channel(self, key: str) -> int:
        cid = self._channels.get(key)
        if cid is None:
            spec = channel_spec(key, self.namespace)
            sid = 0
            if spec.schema_name:
                sid = self._schemas.get(spec.schema_name)
                if sid is None:
                    sid = self._writer.register_schema(spec.schema_name, SCHEMA_ENCODING, spec.schema)
                    self._schemas[spec.schema_name] = sid
            cid = self._writer.register_channel(key, MESSAGE_ENCODING, sid, spec.metadata)
            self._channels[key] = cid
            self._seq[cid] = 0
        return cid

    def _write(self, item) -> None:
        t, key, payload = item
        t = max(t, self._last_time)  # log time never goes back, whatever thread received it
        self._last_time = t
        cid = self._channel(key)
        self._seq[cid] += 1
        self._writer.add_message(cid, log_time=t, data=payload, publish_time=t, sequence=self._seq[cid])
        self.written += 1

    def _flush(self) -> None:
        self._writer.flush()  # closes the chunk in progress and flushes the file to the OS
        self.chunks += 1

    def _loop(self) -> None:
        next_flush = time.monotonic() + self.flush_s
        pending = 0
        while True:
            timeout = max(0.0, next_flush - time.monotonic())
            try:
                item = self._queue.get(timeout=timeout)
            except queue.Empty:
                item = None
            if item is not None:
                self._write(item)
                pending += 1
            elif self._stop.is_set():
                break
            if time.monotonic() >= next_flush:
                if pending:
                    self._flush()
                    pending = 0
                next_flush = time.monotonic() + self.flush_s

    def stats(self) -> dict:
        dropped = self.admission.report() if self.admission is not None else {}
        return {"path": str(self.path), "received": self.received, "written": self.written,
                "dropped": dropped, "backlog": self.backlog(), "chunks": self.chunks,
                "channels": len(self._channels)}

    def close(self) -> dict:
        """Write everything queued, finish the file (summary, indexes) and close it."""
        self._stop.set()
        self._thread.join()
        drops = drop_metadata(self.admission.report()) if self.admission is not None else None
        if drops:
            self._writer.add_metadata(METADATA_NAME + ".drops", drops)
        self._writer.finish()
        self._file.close()
        return self.stats()


class Recorder(Node):
    """Not a dispatch node: ``serve`` is its own Zenoh adapter (see runtime.service.main)."""

    name = "recorder"
    publishes = ()

    def __init__(self, config: RecorderConfig) -> None:
        self.config = config

    def serve(self, bus_cfg, duration: Optional[float] = None, stop: Optional[threading.Event] = None,
              ready: Optional[threading.Event] = None) -> int:
        from runtime.bus import Bus

        stop = stop or threading.Event()
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                signal.signal(sig, lambda *_: stop.set())
        keys = [absolute_key(k, bus_cfg.namespace) for k in self.config.keys]
        path = unique_path(self.config.path)
        sink = McapSink(path, bus_cfg.namespace, run_metadata(self.config, bus_cfg, keys),
                        flush_s=self.config.flush_s, chunk_bytes=self.config.chunk_bytes,
                        compression=self.config.compression, caps=self.config.caps)
        try:
            with Bus(bus_cfg) as bus:
                for k in keys:
                    bus.subscribe(k, sink.put)
                bus.serve_stats(self.name, sink.stats)
                bus.declare_health(self.name)
                log.info("recorder up: %s -> %s", ", ".join(keys), path)
                if ready is not None:
                    ready.set()
                deadline = None if duration is None else time.monotonic() + duration
                while not stop.wait(0.1):
                    if deadline is not None and time.monotonic() >= deadline:
                        break
        finally:
            stats = sink.close()
        log.info("recorder down: %s", stats)
        self.last_stats = stats
        return 0


NODE = Recorder
CONFIG = RecorderConfig
