"""What the recorder admits per key: a size cap and a rate cap, with every drop counted and said.

A flood on one key (a stuck publisher, an attacker with valid credentials) must neither fill the
disk nor starve the other keys, and a recording that lost messages must say so: drops are counted
per key and reason, logged (the first per key, then every thousandth), shown in the recorder's
stats and written into the file's metadata when it closes.
"""
from __future__ import annotations

import logging
import threading
from collections import defaultdict
from typing import Optional

import msgspec

from schemas.keys import MAX_PAYLOAD_BYTES

log = logging.getLogger("gesturebot.recorder")


class RecorderCaps(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Per-key limits. A registered key's size cap is its own (schemas.keys.MAX_PAYLOAD_BYTES) when
    that is smaller than ``max_payload_bytes``. Rates are counted in log time (wall time live, sim
    time for in-process recordings), over a burst of ``burst_s`` seconds."""

    max_payload_bytes: int = 1 << 20
    max_rate_hz: float = 2000.0  # per key; hand frames arrive at <= 120 Hz, robot/sim state at 100
    burst_s: float = 1.0

    def __post_init__(self) -> None:
        if self.max_payload_bytes <= 0 or self.max_rate_hz <= 0 or self.burst_s <= 0:
            raise ValueError("recorder caps must be > 0")


class Admission:
    """Decides, per key, whether a message is recorded (token bucket over log time). Thread-safe:
    Zenoh delivers from several threads."""

    def __init__(self, caps: RecorderCaps, namespace: str) -> None:
        self.caps = caps
        self.prefix = namespace + "/"
        self._lock = threading.Lock()
        self._tokens: dict[str, float] = {}
        self._last_ns: dict[str, int] = {}
        self.dropped: defaultdict[str, dict[str, int]] = defaultdict(lambda: {"size": 0, "rate": 0})

    def size_cap(self, key: str) -> int:
        topic = key[len(self.prefix):] if key.startswith(self.prefix) else None
        return min(self.caps.max_payload_bytes, MAX_PAYLOAD_BYTES.get(topic, self.caps.max_payload_bytes))

    def admit(self, key: str, size: int, t_ns: int) -> bool:
        with self._lock:
            cap = self.size_cap(key)
            if size > cap:
                return self._drop(key, "size", f"{size} bytes > {cap}")
            burst = self.caps.max_rate_hz * self.caps.burst_s
            last = self._last_ns.get(key)
            tokens = burst if last is None else min(
                burst, self._tokens[key] + max(0, t_ns - last) * 1e-9 * self.caps.max_rate_hz)
            self._last_ns[key] = t_ns
            if tokens < 1.0:
                self._tokens[key] = tokens
                return self._drop(key, "rate", f"over {self.caps.max_rate_hz:g} msgs/s")
            self._tokens[key] = tokens - 1.0
            return True

    def _drop(self, key: str, reason: str, detail: str) -> bool:
        counts = self.dropped[key]
        counts[reason] += 1
        n = counts[reason]
        if n == 1 or n % 1000 == 0:
            log.warning("recorder: dropped %d message(s) on %s: %s", n, key, detail)
        return False

    def report(self) -> dict[str, dict[str, int]]:
        with self._lock:
            return {k: dict(v) for k, v in self.dropped.items()}


def drop_metadata(report: dict[str, dict[str, int]]) -> Optional[dict[str, str]]:
    """The metadata record a recording that dropped messages carries (MCAP metadata is str->str)."""
    if not report:
        return None
    return {key: f"size={c['size']} rate={c['rate']}" for key, c in sorted(report.items())}
