"""Activation: a gesture counts once its probability stays above a threshold for ``hold_s``.

``HoldTracker`` follows one hand's per-frame probabilities and reports holds: a hold starts when
a label's probability first exceeds the threshold, activates after ``hold_s``, and ends when it
drops below. Evidence (probability integrated over the hold, in seconds) ranks competing gestures,
so the action gesture does not depend on the order in which gestures happened to activate.
"""
from __future__ import annotations

from typing import Optional

import msgspec


class Hold(msgspec.Struct, kw_only=True):
    label: str
    start: float
    last: float
    evidence: float = 0.0
    active: bool = False
    ended: bool = False
    samples: int = 0

    @property
    def mean_probability(self) -> float:
        return self.evidence / max(self.last - self.start, 1e-6)


class HoldTracker:
    def __init__(self, threshold: float, hold_s: float, ignore: tuple[str, ...] = ("none",)) -> None:
        self.threshold = threshold
        self.hold_s = hold_s
        self.ignore = ignore
        self.current: dict[str, Hold] = {}
        self.last_stamp: Optional[float] = None

    def update(self, stamp: float, probabilities: dict[str, float]) -> tuple[list[Hold], list[Hold]]:
        """Feed one frame; returns (holds that activated now, activated holds that ended now)."""
        dt = 0.0 if self.last_stamp is None else max(0.0, min(stamp - self.last_stamp, 0.1))
        self.last_stamp = stamp
        activated, ended = [], []
        for label, p in probabilities.items():
            if label in self.ignore:
                continue
            hold = self.current.get(label)
            if p >= self.threshold:
                if hold is None:
                    hold = self.current[label] = Hold(label=label, start=stamp, last=stamp)
                hold.evidence += p * dt
                hold.last = stamp
                hold.samples += 1
                if not hold.active and stamp - hold.start >= self.hold_s:
                    hold.active = True
                    activated.append(hold)
            elif hold is not None:
                del self.current[label]
                if hold.active:
                    hold.ended = True
                    ended.append(hold)
        return activated, ended

    def end_all(self) -> list[Hold]:
        """The hand left: every active hold ends."""
        ended = [h for h in self.current.values() if h.active]
        for h in ended:
            h.ended = True
        self.current.clear()
        self.last_stamp = None
        return ended


class StableValue:
    """Captures a metric (roll, aperture) once it stays within ``tolerance`` for ``hold_s``."""

    def __init__(self, hold_s: float, tolerance: float) -> None:
        self.hold_s = hold_s
        self.tolerance = tolerance
        self.window: list[tuple[float, float]] = []

    def update(self, stamp: float, value: Optional[float]) -> Optional[float]:
        if value is None:
            self.window.clear()
            return None
        self.window.append((stamp, value))
        while self.window[-1][0] - self.window[0][0] > 2 * self.hold_s:
            self.window.pop(0)
        values = [v for _, v in self.window]
        while max(values) - min(values) > self.tolerance:
            self.window.pop(0)
            values = values[1:]
        if self.window[-1][0] - self.window[0][0] >= self.hold_s:
            return sum(values) / len(values)
        return None
