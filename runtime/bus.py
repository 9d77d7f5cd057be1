"""A Zenoh session with gesturebot's conventions: topics under a namespace, reliable blocking
publishers, callback subscribers feeding a queue, liveliness health tokens and a stats queryable.
Stops and commands (schemas.keys.REAL_TIME_TOPICS), and what is put ``urgent`` (a robot's answer to
a stop), go at real-time priority and express (never batched): they overtake data-priority traffic
queued on the same link. Every publisher blocks when congested rather than drop: a stop is never lost.
Always use it as a context manager: callback subscribers hang the interpreter if the session is
left open at exit.
"""
from __future__ import annotations

import json
import logging
import time
from typing import Callable, Iterable

import zenoh

from schemas.keys import REAL_TIME_TOPICS, health_key

from .config import BusConfig, zenoh_config

log = logging.getLogger("gesturebot.bus")


def stats_key(service: str, namespace: str) -> str:
    return f"@{namespace}/stats/{service}"


class Bus:
    """One Zenoh session. ``put`` takes wire bytes; subscriptions deliver ``(topic, bytes)``."""

    def __init__(self, cfg: BusConfig, match_timeout: float = 1.0) -> None:
        self.cfg = cfg
        self.namespace = cfg.namespace
        self.match_timeout = match_timeout
        self.session = zenoh.open(zenoh_config(cfg))
        self._publishers: dict[tuple[str, bool], zenoh.Publisher] = {}  # (topic, real time)
        self._matched: set[str] = set()
        self._declared: list = []

    def __enter__(self) -> "Bus":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def key(self, topic: str) -> str:
        return f"{self.namespace}/{topic}"

    def publisher(self, topic: str, urgent: bool = False) -> zenoh.Publisher:
        real_time = urgent or topic in REAL_TIME_TOPICS
        pub = self._publishers.get((topic, real_time))
        if pub is None:
            pub = self.session.declare_publisher(
                self.key(topic),
                congestion_control=zenoh.CongestionControl.BLOCK,
                reliability=zenoh.Reliability.RELIABLE,
                priority=zenoh.Priority.REAL_TIME if real_time else zenoh.Priority.DATA,
                express=real_time,
            )
            self._publishers[(topic, real_time)] = pub
        return pub

    def put(self, topic: str, payload: bytes, urgent: bool = False) -> None:
        """Publish; ``urgent``: at real-time priority, ahead of this topic's data-priority puts
        still queued (readers order a driver's states by their count: runtime/ordering.py)."""
        pub = self.publisher(topic, urgent)
        if topic not in self._matched:
            # The first put waits briefly for subscribers, so a fresh pipeline loses nothing.
            deadline = time.monotonic() + self.match_timeout
            while not pub.matching_status.matching and time.monotonic() < deadline:
                time.sleep(0.005)
            self._matched.add(topic)
        pub.put(payload)

    def wait_matched(self, topics: Iterable[str], timeout: float) -> bool:
        """Wait until every topic's publisher has a subscriber; True when all do. Either way the
        topics' first ``put`` waits no more (this was its wait)."""
        topics = list(topics)
        deadline = time.monotonic() + timeout
        pubs = [self.publisher(t) for t in topics]
        try:
            while time.monotonic() < deadline:
                if all(p.matching_status.matching for p in pubs):
                    return True
                time.sleep(0.01)
            return False
        finally:
            self._matched.update(topics)

    def subscribe(self, key_expr: str, callback: Callable[[str, bytes], None]) -> None:
        """Subscribe to a key expression; ``callback(key, payload)`` runs on a Zenoh thread."""

        def on_sample(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.payload.to_bytes())

        self._declared.append(self.session.declare_subscriber(key_expr, on_sample))

    def subscribe_topic(self, topic: str, callback: Callable[[str, bytes], None]) -> None:
        self.subscribe(self.key(topic), lambda _key, payload: callback(topic, payload))

    def declare_health(self, service: str) -> None:
        self._declared.append(self.session.liveliness().declare_token(health_key(service, self.namespace)))

    def serve_stats(self, service: str, stats: Callable[[], dict]) -> None:
        key = stats_key(service, self.namespace)

        def on_query(query: zenoh.Query) -> None:
            query.reply(key, json.dumps(stats()).encode())

        self._declared.append(self.session.declare_queryable(key, on_query))

    def await_health(self, services: Iterable[str], timeout: float) -> list[str]:
        """Wait until this session sees the health token of every one of ``services`` (a service
        declares it after its subscriptions, so from then on its subscriptions are known here and
        the first put reaches it); the ones still unseen after ``timeout``."""
        wanted = {health_key(s, self.namespace) for s in services}
        seen: set[str] = set()
        if not wanted:
            return []
        sub = self.session.liveliness().declare_subscriber(
            health_key("*", self.namespace), lambda sample: seen.add(str(sample.key_expr)), history=True)
        try:
            deadline = time.monotonic() + timeout
            while not wanted <= seen and time.monotonic() < deadline:
                time.sleep(0.01)
        finally:
            sub.undeclare()
        prefix = health_key("", self.namespace)
        return sorted(k[len(prefix):] for k in wanted - seen)

    def alive(self, timeout: float = 1.0) -> list[str]:
        """Names of services whose health token is alive."""
        prefix = health_key("", self.namespace)
        names = []
        for reply in self.session.liveliness().get(prefix + "*", timeout=timeout):
            if reply.ok is not None:
                names.append(str(reply.ok.key_expr)[len(prefix):])
        return sorted(set(names))

    def query_stats(self, service: str, timeout: float = 1.0) -> dict | None:
        for reply in self.session.get(stats_key(service, self.namespace), timeout=timeout):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_bytes())
        return None

    def close(self) -> None:
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except Exception:  # already gone with its session: nothing left to release
                pass
        for pub in self._publishers.values():
            try:
                pub.undeclare()
            except Exception:
                pass
        self._declared.clear()
        self._publishers.clear()
        self.session.close()
