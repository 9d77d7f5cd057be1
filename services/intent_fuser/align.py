"""Hand frames, their static classification and swipes, put back in the order of the frames.

The fuser reads three streams made from the same hand frames: the frames themselves, the static
classifier's answer to each (``frame_seq``) and the swipe detector's decisions (stamped with the
frame that ended the swipe). On a busy machine they arrive with different lags: the static
classifier, the heaviest, falls a second of frame time behind at 3x real time. Fused in arrival
order, a frame would then be read with the hand shape of a second before (pointing tracked while
the hand already moved on, the object never dwelt on) and a swipe judged against the wrong pose;
the sentence would depend on the machine's load. ``StreamAligner`` releases each frame together
with its classification, and a swipe once the frames up to its stamp are released, so the fuser
decides the same whatever the arrival order (the lock-step loop's order: frame, its classification,
the swipe it ended).

A frame whose classification has not come within ``wait_s`` of newer frames (the classifier is down
or dropping) is released without it; a classification that comes after its frame was released,
and a swipe that comes after the frames it ends, are released at once.
"""
from __future__ import annotations

from collections import deque
from typing import Union

from schemas import DynamicGesture, HandFrame, StaticGesture

Released = list[Union[HandFrame, StaticGesture, DynamicGesture]]
MAX_WAITING = 2048  # frames or classifications held at most (seconds at any real rate; a bound for odd streams)


class StreamAligner:
    def __init__(self, wait_s: float) -> None:
        self.wait_s = wait_s
        self.frames: deque[HandFrame] = deque()  # waiting for their classification
        self.statics: dict[int, StaticGesture] = {}  # came before their frame
        self.swipes: list[DynamicGesture] = []  # waiting for the frames up to their stamp
        self.released_seq: int = -1
        self.released_stamp = float("-inf")
        self.unclassified = 0  # frames released without their classification

    def frame(self, msg: HandFrame) -> Released:
        out: Released = []
        if msg.seq <= self.released_seq or (self.frames and msg.seq < self.frames[-1].seq):
            out += self.flush()  # the hand source restarted (its seq back): the old run's frames first
            self.released_seq, self.released_stamp = -1, float("-inf")
        self.frames.append(msg)
        return out + self._release(msg.stamp)

    def static(self, msg: StaticGesture) -> Released:
        if msg.frame_seq <= self.released_seq:
            return [msg]  # late: its frame went ahead without it
        self.statics[msg.frame_seq] = msg
        if len(self.statics) > MAX_WAITING:
            del self.statics[min(self.statics)]
        return self._release(self.frames[-1].stamp if self.frames else float("-inf"))

    def swipe(self, msg: DynamicGesture) -> Released:
        if msg.stamp <= self.released_stamp:
            return [msg]
        self.swipes.append(msg)
        return [self.swipes.pop(0)] if len(self.swipes) > MAX_WAITING else []

    def flush(self) -> Released:
        """Everything waiting, in frame order (the source restarted)."""
        return self._release(float("inf"))

    def _release(self, newest: float) -> Released:
        out: Released = []
        while self.frames:
            head = self.frames[0]
            classified = self.statics.pop(head.seq, None)
            if classified is None and newest - head.stamp < self.wait_s and len(self.frames) <= MAX_WAITING:
                break
            self.frames.popleft()
            out.append(head)
            if classified is None:
                self.unclassified += 1
            else:
                out.append(classified)
            self.released_seq, self.released_stamp = head.seq, head.stamp
            out += self._swipes_until(head.stamp)
        for seq in [s for s in self.statics if s <= self.released_seq]:
            out.append(self.statics.pop(seq))  # its frame never came
        return out

    def _swipes_until(self, stamp: float) -> Released:
        due = [s for s in self.swipes if s.stamp <= stamp]
        if due:
            self.swipes = [s for s in self.swipes if s.stamp > stamp]
        return due
