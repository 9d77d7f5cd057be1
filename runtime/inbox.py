"""A service's inbox: messages in arrival order, except what the node marks urgent, which goes first.

Zenoh callbacks ``put`` wire bytes from their threads; the service loop ``get``s them one at a time.
A node opts in with any of (all optional; a node without them gets a plain FIFO):

- ``urgent(topic, payload) -> bool``: a message that must not wait (the robot's Stop). It is
  delivered before everything queued, and the messages of its topic it overtook are handed back
  refused: a stop preempts whatever was queued before it, so they must not run after it. Called on
  the putting thread, so it must be cheap and touch no node state.
- ``urgent_overtakes``: the topics whose queued messages an urgent one overtakes (default: its own
  topic); the robot's ``robot/stop`` overtakes queued ``robot/cmd`` as a Stop command does.
- ``inbox_bounds``: ``{topic: n}``: at most n messages of ``topic`` wait; one more is refused at once
  (ahead of the queue), never queued behind the backlog. At most MAX_REFUSAL_BYTES of refusals
  wait to be answered (and MAX_URGENT urgent messages): beyond that (a flood faster than the node
  answers) they are counted (``unanswered``, ``urgent_dropped``) and dropped.
- ``refuse(topic, payload, reason) -> outputs``: how the node answers a refused message (the robot
  reports the command's id ``rejected`` with the reason on robot/state).
- ``urgent_waiting``: an attribute the adapter sets to ``Inbox.urgent_waiting``, so long work (the
  robot's path planning, a chunk of physics) can give way to a waiting stop.

- ``coalesce_topics``: topics of which only the newest waiting message is delivered (a display
  that fell behind catches up at once); each one skipped is passed to ``on_coalesce``.

An adapter that sets ``serve_urgent`` has urgent messages handled on the putting (the bus's) thread
at once instead of queued for the service's thread: it is called with the message and returns when
it was taken (``time.monotonic()``); meanwhile ``urgent_waiting`` is true and ``wait_urgent_served``
holds the service's thread off.
"""
from __future__ import annotations

import threading
import time
from collections import Counter, deque
from typing import Callable, Optional

Item = tuple[str, bytes, Optional[str]]  # topic, payload, reason it is refused (None: deliver it)

OVERTAKEN = "overtaken by a stop that arrived after it (a stop preempts everything queued before it)"
# What may wait to be answered: a flood faster than the node answers must not grow the inbox
# without bound (each refusal holds its payload); the rest are dropped and counted.
MAX_REFUSAL_BYTES = 8 << 20  # payload bytes of refusals waiting (~100,000 real commands)
MAX_URGENT = 1024  # stops waiting (one more changes nothing)


class Inbox:
    def __init__(self, node: object) -> None:
        self._is_urgent = getattr(node, "urgent", None)
        self._bounds: dict[str, int] = dict(getattr(node, "inbox_bounds", None) or {})
        self._overtakes: tuple[str, ...] = tuple(getattr(node, "urgent_overtakes", None) or ())
        self._ready = threading.Condition()
        self._urgent_lane: deque[Item] = deque()  # stops, before anything else (without serve_urgent)
        self._refusals: deque[Item] = deque()  # answered at once, before anything queued
        self._refusal_bytes = 0
        self._queue: deque[Item] = deque()
        self._waiting: Counter[str] = Counter()  # queued per topic
        self._coalesce = frozenset(getattr(node, "coalesce_topics", None) or ())
        self.on_coalesce: Callable[[str], None] = lambda topic: None
        self.counts: Counter[str] = Counter()  # urgent / overtaken / overflow, for stats and benchmarks
        self._urgent_ms: deque[tuple[float, float]] = deque(maxlen=1000)  # (waited, in all), latest served at once
        self.serve_urgent: Optional[Callable[[Item], float]] = None
        self._urgent_serving = 0  # urgent messages being served on putting threads now

    def put(self, topic: str, payload: bytes) -> None:
        arrived = time.monotonic()
        urgent = self._urgent_message(topic, payload)
        serve_now = urgent and self.serve_urgent is not None
        with self._ready:
            if urgent:
                for overtaken in self._overtakes or (topic,):
                    self._overtake(overtaken)
                if serve_now:
                    self._urgent_serving += 1
                    self.counts["urgent"] += 1
                elif len(self._urgent_lane) < MAX_URGENT:
                    self._urgent_lane.append((topic, payload, None))
                    self.counts["urgent"] += 1
                else:  # so many stops wait already that one more changes nothing (it still overtook)
                    self.counts["urgent_dropped"] += 1
            elif topic in self._bounds and self._waiting[topic] >= self._bounds[topic]:
                self._refuse((topic, payload, f"queue full: {self._waiting[topic]} messages on {topic} "
                                              f"are waiting (at most {self._bounds[topic]})"))
                self.counts["overflow"] += 1
            else:
                self._queue.append((topic, payload, None))
                self._waiting[topic] += 1
            self._ready.notify()
        if serve_now:
            self._serve_now((topic, payload, None), arrived)

    def _serve_now(self, item: Item, arrived: float) -> None:
        try:
            taken = self.serve_urgent(item)
            self._urgent_ms.append(((taken - arrived) * 1000, (time.monotonic() - arrived) * 1000))
        finally:
            with self._ready:
                self._urgent_serving -= 1
                self._ready.notify_all()

    def wait_urgent_served(self) -> None:
        """Return once no urgent message is being served on a putting thread."""
        with self._ready:
            self._ready.wait_for(lambda: self._urgent_serving == 0)

    def get(self, timeout: float) -> Optional[Item]:
        """The next message (urgent ones first, then refusals), or None after ``timeout`` seconds."""
        with self._ready:
            if not (self._urgent_lane or self._refusals or self._queue):
                self._ready.wait(timeout)
            if self._urgent_lane:
                return self._urgent_lane.popleft()
            if self._refusals:
                item = self._refusals.popleft()
                self._refusal_bytes -= len(item[1])
                return item
            while self._queue:
                item = self._queue.popleft()
                self._waiting[item[0]] -= 1
                if item[0] in self._coalesce and self._waiting[item[0]] > 0:
                    self.on_coalesce(item[0])            # a newer one of its topic waits
                    continue
                return item
            return None

    def stats(self) -> dict:
        """Counts, and for urgent messages served at once (the latest 1,000) arrival -> taken
        (``wait``: the node was free) and -> handled and its outputs published (``total``), in ms."""
        if not (self.counts or self._urgent_ms):
            return {}
        urgent = {}
        if self._urgent_ms:
            for name, values in zip(("wait", "total"), zip(*list(self._urgent_ms))):  # a copy: bus threads append
                ms = sorted(values)
                urgent[name] = {"p50": round(ms[len(ms) // 2], 3), "max": round(ms[-1], 3)}
            urgent["n"] = len(self._urgent_ms)
        return {"inbox": dict(self.counts), **({"urgent_path": urgent} if urgent else {})}

    def urgent_waiting(self) -> bool:
        return bool(self._urgent_lane) or self._urgent_serving > 0

    def _urgent_message(self, topic: str, payload: bytes) -> bool:
        if self._is_urgent is None:
            return False
        try:
            return bool(self._is_urgent(topic, payload))
        except Exception:  # a payload the check cannot read is no stop: the normal path refuses it
            return False

    def _overtake(self, topic: str) -> None:
        """Refuse the queued messages of ``topic``: they arrived before the urgent one."""
        kept: deque[Item] = deque()
        for item in self._queue:
            if item[0] == topic:
                self._refuse((topic, item[1], OVERTAKEN))
                self.counts["overtaken"] += 1
            else:
                kept.append(item)
        self._queue = kept
        self._waiting[topic] = 0

    def _refuse(self, item: Item) -> None:
        if self._refusal_bytes + len(item[1]) <= MAX_REFUSAL_BYTES:
            self._refusals.append(item)
            self._refusal_bytes += len(item[1])
        else:
            self.counts["unanswered"] += 1
