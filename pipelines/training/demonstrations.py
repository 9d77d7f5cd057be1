"""A person's swipe demonstrations, taken from live hand frames (``gesturebot calibrate swipes --live``).

The person is prompted for ``k`` takes of each swipe and a few takes of "anything else" (a motion
that is not a swipe: the templates that keep their own habits from firing). A take is the first
hand's palm and index fingertip during ``take_s`` of frame time from its prompt; frames without a
hand add nothing. Time comes only from frame stamps (``DemoTakes`` is pure: the command feeds it
frames; at each change of what the person is to do it returns a schemas.CalibrationPrompt, whose
``text`` the terminal prints and which the command publishes for the viewer).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from schemas.calibration import OTHER, CalibrationPhase, CalibrationPrompt
from schemas.gesture import DYNAMIC_GESTURES
from schemas.hand import FINGER_NAMES, HandFrame

from .dynamic import Recording

SAY = {"swipe_left": "swipe LEFT", "swipe_right": "swipe RIGHT", "swipe_up": "swipe UP", "swipe_down": "swipe DOWN",
       OTHER: "anything else that is NOT a swipe (wave, point, scratch, reach ...)"}
_INDEX = FINGER_NAMES.index("index")


def prompts(k: int, others: int) -> list[str]:
    """The labels to demonstrate, in order: k of each swipe, then ``others`` other motions."""
    if k < 1 or others < 0:
        raise ValueError(f"calibration: k must be >= 1 and others >= 0 (got k={k}, others={others})")
    return [c for c in DYNAMIC_GESTURES for _ in range(k)] + [OTHER] * others


@dataclass
class Take:
    label: str
    start: float
    times: list[float] = field(default_factory=list)
    points: list = field(default_factory=list)       # per frame, what DemoTakes.keep returns (palm and index tip)


class DemoTakes:
    """Feed hand frames; ``feed`` returns the prompt to show when what the person is to do changes
    (a take starts, its held part starts, it ends); ``done`` when every take is in. ``source`` is
    the frames' sensor (a profile applies to that one only). ``held_from``: the fraction of a take
    after which it counts (None: all of it, no ``hold`` prompt)."""

    calibrating = "swipes"
    held_from: Optional[float] = None

    def __init__(self, labels: list[str], take_s: float = 3.0, pause_s: float = 1.0) -> None:
        if take_s <= 0.5 or pause_s < 0:
            raise ValueError(f"calibration: take_s must be > 0.5 s and pause_s >= 0 (got {take_s}, {pause_s})")
        self.labels, self.take_s, self.pause_s = list(labels), take_s, pause_s
        self.takes: list[Take] = []
        self.source: Optional[str] = None
        self.now = -np.inf
        self.phase: Optional[CalibrationPhase] = None

    @property
    def done(self) -> bool:
        return len(self.takes) == len(self.labels) and self.now >= self.takes[-1].start + self.take_s

    def feed(self, frame: HandFrame) -> Optional[CalibrationPrompt]:
        if self.done:
            return None
        if self.source is None:
            self.source = frame.source
        elif frame.source != self.source:
            raise ValueError(f"calibration: frames from {frame.source!r} after frames from {self.source!r}: "
                             "one profile is for one sensor")
        self.now = frame.stamp
        take, prompt = (self.takes[-1] if self.takes else None), None
        if take is None or frame.stamp >= take.start + self.take_s:          # between takes
            if take is not None and self.phase != "relax":
                prompt = self.prompt("relax", frame.stamp)
            due = frame.stamp if take is None else take.start + self.take_s + self.pause_s
            if self.done or frame.stamp < due:
                return prompt
            take = Take(self.labels[len(self.takes)], frame.stamp)
            self.takes.append(take)
            prompt = self.prompt("show", frame.stamp)
        elif self.phase == "show" and self.held_from is not None \
                and frame.stamp >= take.start + self.held_from * self.take_s:
            prompt = self.prompt("hold", frame.stamp)
        if frame.hands:
            take.times.append(frame.stamp)
            take.points.append(self.keep(frame.hands[0]))
        return prompt

    def prompt(self, phase: CalibrationPhase, stamp: float) -> CalibrationPrompt:
        """The prompt of ``phase`` for the latest take, its ``text`` as the terminal prints it."""
        self.phase = phase
        take = self.takes[-1]
        i, n = len(self.takes), len(self.labels)
        k, of = sum(t.label == take.label for t in self.takes), self.labels.count(take.label)
        show_s = self.take_s if self.held_from is None else self.held_from * self.take_s
        if phase == "show":
            text, seconds = f"[{i}/{n}] {self.say(take.label)} ({k} of {of}), within {self.take_s:.0f} s", show_s
        elif phase == "hold":
            seconds = self.take_s - show_s
            text = f"    hold it still: the last {seconds:.1f} s count"
        elif i < n:
            text, seconds = f"    relax; next: {self.say(self.labels[i])}", self.pause_s
        else:
            text, seconds = f"    all {n} takes in: making the profile", 0.0
        return CalibrationPrompt(stamp=stamp, calibrating=self.calibrating, phase=phase, text=text,
                                 label=take.label, say=self.say(take.label), take=i, takes=n, label_take=k,
                                 label_takes=of, seconds=seconds)

    def say(self, label: str) -> str:
        return SAY.get(label, label)

    def keep(self, hand):
        """What a take keeps of a frame's first hand: palm and index tip (static takes keep the hand)."""
        return hand.palm_position, hand.fingers[_INDEX].bones[-1].next_joint

    def recordings(self, fps: float = 60.0) -> list[Recording]:
        """Every take with a hand in it for at least half its time, resampled to ``fps``, as a
        Recording (palm and index tip)."""
        out = []
        for i, take in enumerate(self.takes):
            if len(take.times) < 2 or take.times[-1] - take.times[0] < self.take_s / 2:
                continue
            T = np.asarray(take.times)
            P = np.asarray(take.points, float).reshape(len(T), 6)
            tq = np.arange(T[0], T[-1], 1.0 / fps)
            path = np.stack([np.interp(tq, T, P[:, j]) for j in range(6)], 1).reshape(len(tq), 2, 3)
            out.append(Recording(path, fps, take.label, "calibration", "user", trial=i))
        return out
