"""The pure node: state plus typed handlers, time taken only from message stamps.

A service subclasses ``Node``, marks handlers with ``@on("topic")`` and returns its outputs as
``(topic, message)`` pairs. Sources also implement ``tick(now)``, called with the run's clock (sim
time from ``sim/state`` stamps in simulation, the wall clock with real devices). The same node runs
under the Zenoh adapter, in lock-step replay and in tests, through the same ``Dispatcher``.
"""
from __future__ import annotations

import logging
from collections import Counter
from typing import Callable, ClassVar, Iterable, Optional

import msgspec

from schemas.keys import MAX_PAYLOAD_BYTES, TOPICS

from .codec import Rejected, decode, encode

Output = tuple[str, msgspec.Struct]
log = logging.getLogger("gesturebot")


def on(topic: str) -> Callable:
    """Mark a Node method as the handler of ``topic`` (a key of schemas.keys.TOPICS)."""
    if topic not in TOPICS:
        raise KeyError(f"unknown topic {topic!r}")

    def mark(fn: Callable) -> Callable:
        fn._gb_topic = topic
        return fn

    return mark


class Node:
    """Base of every service's logic. Subclasses set ``name`` and ``publishes``."""

    name: ClassVar[str] = "node"
    publishes: ClassVar[tuple[str, ...]] = ()
    handlers: ClassVar[dict[str, str]] = {}
    exit_code: Optional[int] = None      # a source that is done (a video ended, a camera lost) sets it: the service stops
    # topics of which the live adapter may drop older pending messages when the node falls behind
    # (a display needs only the newest); empty for every node whose outputs must be reproducible
    coalesce_topics: frozenset[str] = frozenset()

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        found = dict(getattr(cls, "handlers", {}))
        for attr, fn in vars(cls).items():
            topic = getattr(fn, "_gb_topic", None)
            if topic is not None:
                found[topic] = attr
        cls.handlers = found

    @property
    def subscribes(self) -> tuple[str, ...]:
        return tuple(self.handlers)

    @property
    def ticks(self) -> bool:
        return type(self).tick is not Node.tick

    def handle(self, topic: str, msg: msgspec.Struct) -> list[Output]:
        return getattr(self, self.handlers[topic])(msg) or []

    def tick(self, now: float) -> list[Output]:
        """Called with the run's clock; sources emit what is due up to ``now``."""
        return []

    def service_status(self) -> dict:
        """The node's own state for the service's stats (``gesturebot ps``); empty: nothing to say.
        (Not ``status``: nodes keep their own state under that name.)"""
        return {}

    def close(self) -> None:
        """Release resources (files, renderers) at shutdown."""


class Dispatcher:
    """Feeds wire bytes to a node and encodes what it returns, counting everything.

    Undecodable or invalid payloads are rejected (``runtime.codec.decode`` says why; a payload over
    the key's size cap is refused unread): counted per topic, logged with key and reason (the first
    few in full, then one line per thousand), never raised. A handler that raises is counted in
    ``errors``, logged with the node and the input, and the node goes on with the next message; so
    is an output the node did not declare (a topic not in its ``publishes``, or a message of another
    type than the topic carries), which is not published.
    """

    LOG_FIRST = 20

    def __init__(self, node: Node, clock: str = "sim", max_payload_bytes: int = 1 << 20,
                 namespace: str = "gb") -> None:
        self.node = node
        self.clock = clock
        self.max_payload_bytes = max_payload_bytes
        self.namespace = namespace
        self.received: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self.sent: Counter[str] = Counter()
        self.errors: Counter[str] = Counter()
        self.coalesced: Counter[str] = Counter()     # dropped by the adapter: a newer one was pending
        self.last_rejection: Optional[str] = None
        self.last_error: Optional[str] = None

    @property
    def inputs(self) -> tuple[str, ...]:
        """Topics to subscribe: the node's handlers, plus the sim clock for ticking sources."""
        topics = list(self.node.subscribes)
        if self.clock == "sim" and self.node.ticks and "sim/state" not in topics:
            topics.append("sim/state")
        return tuple(topics)

    def deliver(self, topic: str, payload: bytes) -> list[tuple[str, bytes]]:
        self.received[topic] += 1
        key = f"{self.namespace}/{topic}"
        limit = min(self.max_payload_bytes, MAX_PAYLOAD_BYTES[topic])
        if len(payload) > limit:
            self._reject(topic, key, f"payload of {len(payload)} bytes exceeds {limit} for this key")
            return []
        try:
            msg = decode(payload, TOPICS[topic])
        except Rejected as exc:
            self._reject(topic, key, str(exc))
            return []
        out: list[Output] = []
        if topic in self.node.handlers:
            out += self._call(topic, msg, lambda: self.node.handle(topic, msg))
        if topic == "sim/state" and self.clock == "sim" and self.node.ticks:
            out += self._call("tick", msg, lambda: self.node.tick(msg.stamp))
        return self._encode(out)

    def refuse(self, topic: str, payload: bytes, reason: str) -> list[tuple[str, bytes]]:
        """The node's answer to an input it will not handle (the adapter refused it, or it did not
        decode): its ``refuse(topic, payload, reason)`` outputs (the robot reports the command id
        as rejected), encoded; nothing for a node without ``refuse``."""
        answer = getattr(self.node, "refuse", None)
        if answer is None:
            return []
        return self._encode(self._call("refuse", (topic, reason), lambda: answer(topic, payload, reason)))

    def coalesce(self, topic: str) -> None:
        """A message that arrived but was not delivered: a newer one of its topic was pending."""
        self.received[topic] += 1
        self.coalesced[topic] += 1

    def tick(self, now: float) -> list[tuple[str, bytes]]:
        return self._encode(self._call("tick", now, lambda: self.node.tick(now)))

    def _call(self, what: str, given, fn: Callable[[], list[Output]]) -> list[Output]:
        # A bug in a handler must not take the service down with it: count, log, carry on.
        try:
            outputs = list(fn() or [])
        except Exception as exc:
            self._error(what, given, f"raised {type(exc).__name__}: {exc}", exc_info=True)
            return []
        return [output for output in outputs if self._declared(what, given, output)]

    def _declared(self, what: str, given, output) -> bool:
        """Is ``output`` a (topic, message) the node declared: a topic of its ``publishes``, carrying
        that topic's message type? If not, it is a handler error."""
        try:
            topic, msg = output
        except (TypeError, ValueError):
            problem = f"returned {output!r:.100}, not a (topic, message) pair"
        else:
            if topic not in self.node.publishes:
                problem = (f"returned topic {topic!r}, which it does not publish (it declares "
                           f"{', '.join(self.node.publishes) or 'none'})")
            elif not isinstance(msg, TOPICS[topic]):
                problem = f"returned a {type(msg).__name__} on {topic}, which carries {TOPICS[topic].__name__}"
            else:
                return True
        self._error(what, given, problem)
        return False

    def _error(self, what: str, given, problem: str, exc_info: bool = False) -> None:
        self.errors[what] += 1
        self.last_error = f"{what}: {problem}"[:500]
        n = sum(self.errors.values())
        if n <= self.LOG_FIRST or n % 1000 == 0:
            log.error("%s: handler for %s %s (error #%d) on input %.300r", self.node.name, what, problem, n, given,
                      exc_info=exc_info)

    def _encode(self, outputs: Iterable[Output]) -> list[tuple[str, bytes]]:
        wire = []
        for topic, msg in outputs:
            wire.append((topic, encode(msg)))
            self.sent[topic] += 1
        return wire

    def _reject(self, topic: str, key: str, reason: str) -> None:
        self.rejected[topic] += 1
        self.last_rejection = f"{key}: {reason}"
        n = sum(self.rejected.values())
        if n <= self.LOG_FIRST or n % 1000 == 0:
            log.warning("%s: rejected message #%d on %s: %s", self.node.name, n, key, reason)

    def stats(self) -> dict:
        return {
            "service": self.node.name,
            "received": dict(self.received),
            "sent": dict(self.sent),
            "rejected": dict(self.rejected),
            "errors": dict(self.errors),
            "last_rejection": self.last_rejection,
            "last_error": self.last_error,
            **({"coalesced": dict(self.coalesced)} if self.coalesced else {}),
            **({"status": status} if (status := self.node.service_status()) else {}),
        }
