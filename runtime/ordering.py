"""Newest-first reading of a stream of states that may arrive out of order.

A driver's states can overtake one another on the bus (a stop's answer goes at real-time priority,
the periodic states at data priority; a stop is answered on the bus's thread while the control
loop publishes). A consumer that takes every state it receives as the truth would then believe an
older "running" after the "stopped" that followed it. ``InOrder`` keeps only states at least as new
as the newest seen: by ``stamp``, then by ``seq`` (the driver's count of its states) among equal
stamps. A state older by more than ``restart_s`` of stamp time is a driver that went back in time
(restarted without its snapshot, a new run): it is taken, and the order starts again from it.
"""
from __future__ import annotations


class InOrder:
    def __init__(self, restart_s: float = 1.0) -> None:
        self.restart_s = restart_s
        self.newest: tuple[float, int] | None = None
        self.stale = 0  # states dropped because a newer one had arrived

    def fresh(self, msg) -> bool:
        """Whether ``msg`` (with ``stamp`` and ``seq``) is the newest so far; counts it if not."""
        key = (msg.stamp, getattr(msg, "seq", 0))
        if self.newest is not None and key < self.newest and self.newest[0] - key[0] <= self.restart_s:
            self.stale += 1
            return False
        self.newest = key
        return True
