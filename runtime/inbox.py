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
  (ahead of the queue), never queued behind the backlog.
- ``refuse(topic, payload, reason) -> outputs``: how the node answers a refused message (the robot
  reports the command's id ``rejected`` with the reason on robot/state).
- ``urgent_waiting``: an attribute the adapter sets to ``Inbox.urgent_waiting``, so long work (the
  robot's path planning) can give way to a waiting stop.
- ``coalesce_topics``: topics of which only the newest waiting message is delivered (a display
  that fell behind catches up at once); each one skipped is passed to ``on_coalesce``.
"""
from __future__ import annotations

import threading
from collections import Counter, deque
from typing import Callable, Optional

Item = tuple[str, bytes, Optional[str]]  # topic, payload, reason it is refused (None: deliver it)

OVERTAKEN = "overtaken by a stop that arrived after it (a stop preempts everything queued before it)"


class Inbox:
    def __init__(self, node: object) -> None:
        self._is_urgent = getattr(node, "urgent", None)
        self._bounds: dict[str, int] = dict(getattr(node, "inbox_bounds", None) or {})
        self._overtakes: tuple[str, ...] = tuple(getattr(node, "urgent_overtakes", None) or ())
        self._ready = threading.Condition()
        self._urgent_lane: deque[Item] = deque()  # stops, before anything else
        self._refusals: deque[Item] = deque()  # answered at once, before anything queued
        self._queue: deque[Item] = deque()
        self._waiting: Counter[str] = Counter()  # queued per topic
        self._coalesce = frozenset(getattr(node, "coalesce_topics", None) or ())
        self.on_coalesce: Callable[[str], None] = lambda topic: None
        self.counts: Counter[str] = Counter()  # urgent / overtaken / overflow, for stats and benchmarks

    def put(self, topic: str, payload: bytes) -> None:
        urgent = self._urgent_message(topic, payload)
        with self._ready:
            if urgent:
                self._urgent_lane.append((topic, payload, None))
                for overtaken in self._overtakes or (topic,):
                    self._overtake(overtaken)
                self.counts["urgent"] += 1
            elif topic in self._bounds and self._waiting[topic] >= self._bounds[topic]:
                self._refusals.append((topic, payload, f"queue full: {self._waiting[topic]} messages on {topic} "
                                                     f"are waiting (at most {self._bounds[topic]})"))
                self.counts["overflow"] += 1
            else:
                self._queue.append((topic, payload, None))
                self._waiting[topic] += 1
            self._ready.notify()

    def get(self, timeout: float) -> Optional[Item]:
        """The next message (urgent ones first, then refusals), or None after ``timeout`` seconds."""
        with self._ready:
            if not (self._urgent_lane or self._refusals or self._queue):
                self._ready.wait(timeout)
            if self._urgent_lane:
                return self._urgent_lane.popleft()
            if self._refusals:
                return self._refusals.popleft()
            while self._queue:
                item = self._queue.popleft()
                self._waiting[item[0]] -= 1
                if item[0] in self._coalesce and self._waiting[item[0]] > 0:
                    self.on_coalesce(item[0])            # a newer one of its topic waits
                    continue
                return item
            return None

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
                self._refusals.append((topic, item[1], OVERTAKEN))
                self.counts["overtaken"] += 1
            else:
                kept.append(item)
        self._queue = kept
        self._waiting[topic] = 0
