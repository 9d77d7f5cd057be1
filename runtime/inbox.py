"""A service's inbox: messages in arrival order, except what the node marks urgent, which goes first.

Zenoh callbacks ``put`` wire bytes from their threads; the service loop ``get``s them one at a time.
A node opts in with any of (all optional; a node without them gets a plain FIFO):

- ``urgent(topic, payload) -> bool``: a message that must not wait (the robot's Stop). It is
  delivered before everything queued (``urgent_arrival`` then says when it arrived), and the messages of its topic it overtook are handed back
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
  robot's path planning) can give way to a waiting stop.
- ``coalesce_topics``: topics of which only the newest waiting message is delivered (a display
  that fell behind catches up at once); each one skipped is passed to ``on_coalesce``.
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
        self._urgent_lane: deque[tuple[Item, float]] = deque()  # stops (with their arrival), before anything else
        self._refusals: deque[Item] = deque()  # answered at once, before anything queued
        self._refusal_bytes = 0
        self._queue: deque[Item] = deque()
        self._waiting: Counter[str] = Counter()  # queued per topic
        self._coalesce = frozenset(getattr(node, "coalesce_topics", None) or ())
        self.on_coalesce: Callable[[str], None] = lambda topic: None
        self.counts: Counter[str] = Counter()  # urgent / overtaken / overflow, for stats and benchmarks
        self.urgent_arrival: Optional[float] = None  # time.monotonic() the last item got arrived, if urgent
        self._urgent_ms: deque[tuple[float, float]] = deque(maxlen=1000)  # (waited, in all), latest urgent ones
        self._taken = 0.0

    def put(self, topic: str, payload: bytes) -> None:
        urgent = self._urgent_message(topic, payload)
        with self._ready:
            if urgent:
                for overtaken in self._overtakes or (topic,):
                    self._overtake(overtaken)
                if len(self._urgent_lane) < MAX_URGENT:
                    self._urgent_lane.append(((topic, payload, None), time.monotonic()))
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

    def get(self, timeout: float) -> Optional[Item]:
        """The next message (urgent ones first, then refusals), or None after ``timeout`` seconds."""
        with self._ready:
            self.urgent_arrival = None
            if not (self._urgent_lane or self._refusals or self._queue):
                self._ready.wait(timeout)
            if self._urgent_lane:
                item, self.urgent_arrival = self._urgent_lane.popleft()
                self._taken = time.monotonic()
                return item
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

    def served(self) -> None:
        """The item last got has been handled and its outputs published: for an urgent one, how
        long it waited here and how long it took in all from its arrival go into ``stats``."""
        if self.urgent_arrival is not None:
            now = time.monotonic()
            self._urgent_ms.append(((self._taken - self.urgent_arrival) * 1000, (now - self.urgent_arrival) * 1000))
            self.urgent_arrival = None

    def stats(self) -> dict:
        """Counts, and for urgent messages (the latest 1,000) arrival -> taken by the service's
        thread (``wait``) and -> handled and its outputs published (``total``), in ms."""
        if not (self.counts or self._urgent_ms):
            return {}
        urgent = {}
        if self._urgent_ms:
            for name, values in zip(("wait", "total"), zip(*list(self._urgent_ms))):  # a copy: the service thread appends
                ms = sorted(values)
                urgent[name] = {"p50": round(ms[len(ms) // 2], 3), "max": round(ms[-1], 3)}
            urgent["n"] = len(self._urgent_ms)
        return {"inbox": dict(self.counts), **({"urgent_path": urgent} if urgent else {})}

    def urgent_waiting(self) -> bool:
        return bool(self._urgent_lane)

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
