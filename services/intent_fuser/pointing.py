"""Splitting a pointing hold into the objects it picked out.

People keep the pointing shape while they move from one object to the next ("point at the can,
then the bowl"), so one pointing hold can select several things. The ray's choice is smoothed over
``smooth_s``; a target counts once the smoothed choice has dwelt on it for ``dwell_s`` with the
hand still (a hand sweeping in, out or on does not dwell), and is
committed when the aim moves on to something else or the hold ends. A brief pass over other
objects on the way (shorter than the dwell) selects nothing; returning to the same target does
not select it twice. Aim corrections shorter than the dwell are therefore free.

How near a rival came (``runner_up_ratio``, which makes the executor ask when it is close) counts
what the ray favoured while it was on the target, not the hand leaving: the frames after the ray
last favoured the target, before the choice moved on to the rival, were the aim travelling to the
next object.
"""
from __future__ import annotations

from collections import deque
from typing import Optional

import numpy as np

from schemas import DeixisCandidate

from .sentence import Pointing


STILL_GAP_S = 0.05  # still table points further apart than this belong to different rests


class Segment:
    def __init__(self, target: Optional[str], stamp: float) -> None:
        self.target = target
        self.start = stamp
        self.last = stamp
        self.points: list[tuple[float, tuple]] = []  # (stamp, table point)
        self.scores: dict[str, float] = {}  # smoothed likelihoods summed over the segment
        self.leaving: dict[str, float] = {}  # the same, since the ray last favoured the target
        self.rays: list = []  # the raw (origin, direction) samples
        self.still_s = 0.0  # how long the hand was still while this was the choice

    def add(self, scores: dict[str, float]) -> None:
        favoured = self.target is None or max(scores, key=scores.get, default=self.target) == self.target
        if favoured:
            self.settle()
        into = self.scores if favoured else self.leaving
        for oid, score in scores.items():
            into[oid] = into.get(oid, 0.0) + score

    def settle(self) -> None:
        """The ray came back (or the hold ended there): what looked like leaving was not."""
        for oid, score in self.leaving.items():
            self.scores[oid] = self.scores.get(oid, 0.0) + score
        self.leaving = {}

    @property
    def dwell(self) -> float:
        """Time on this target with the hand still: a hand sweeping past an object on its way in
        or out of the field does not dwell on it, however slowly the choice moves."""
        return self.still_s


class PointingSegmenter:
    def __init__(self, smooth_s: float, dwell_s: float, min_likelihood: float, final_dwell_s: float = 0.12,
                 switch_ratio: float = 1.2) -> None:
        self.switch_ratio = switch_ratio
        self.smooth_s = smooth_s
        self.dwell_s = dwell_s
        self.min_likelihood = min_likelihood
        self.final_dwell_s = final_dwell_s
        self.reset()

    def reset(self) -> None:
        self.trail: deque = deque()
        self.segment: Optional[Segment] = None
        self.last_committed: object = ()  # nothing yet (None would mean "the table")
        self.prev: Optional[float] = None  # stamp of the last update
        self.commits = 0

    @property
    def active(self) -> bool:
        return self.segment is not None

    def choice(self) -> tuple[Optional[str], dict[str, float]]:
        """The smoothed best object over the trailing window, or None (the table). The current
        target is kept unless another clearly beats it (hysteresis), so two neighbours that the
        ray hovers between do not split the dwell into pieces too short to count."""
        scores: dict[str, float] = {}
        for _, cands in self.trail:
            for c in cands:
                scores[c.object_id] = scores.get(c.object_id, 0.0) + c.likelihood / len(self.trail)
        best = max(scores.items(), key=lambda kv: kv[1], default=None)
        current = self.segment.target if self.segment is not None else None
        if current is not None and scores.get(current, 0.0) >= self.min_likelihood * 0.7:
            if best is None or best[1] < self.switch_ratio * scores[current]:
                return current, scores
        return (best[0] if best is not None and best[1] >= self.min_likelihood else None), scores

    def update(self, stamp: float, cands: list[DeixisCandidate], point: Optional[tuple],
               ray: Optional[tuple] = None, still: bool = True) -> Optional[Pointing]:
        """One ray; ``point`` where it meets the table; ``still``: the hand is holding its aim."""
        dt = min(max(stamp - self.prev, 0.0), 0.1) if self.prev is not None else 0.0
        self.prev = stamp
        self.trail.append((stamp, cands))
        while stamp - self.trail[0][0] > self.smooth_s:
            self.trail.popleft()
        target, scores = self.choice()
        committed = None
        seg = self.segment
        if seg is not None and target != seg.target:
            if seg.dwell >= self.dwell_s:
                committed = self._commit(seg)
            seg = None
        if seg is None:
            seg = self.segment = Segment(target, stamp)
        seg.last = stamp
        if still:
            seg.still_s += dt
        if point is not None and still:
            seg.points.append((stamp, point))
        if ray is not None:
            seg.rays.append(ray)
        seg.add(scores)
        return committed

    def finish(self) -> Optional[Pointing]:
        """The hold ended: the last target counts if it dwelt (briefly, if it is the only one)."""
        seg, self.segment = self.segment, None
        self.trail.clear()
        if seg is None:
            return None
        need = self.final_dwell_s if self.commits == 0 else self.dwell_s
        seg.settle()
        return self._commit(seg) if seg.dwell >= need else None

    def _rested_point(self, seg: Segment) -> Optional[tuple]:
        """Where the aim rested last: the last ``dwell_s`` of the last still stretch that lasted
        half a dwell (a user who corrected the marker meant the corrected spot; the hand slowing
        at the end of its exit is no rest), else of the longest. ``seg.points`` holds only
        points taken while the hand was still."""
        if not seg.points:
            return None
        runs, run = [], [seg.points[0]]
        for prev, cur in zip(seg.points, seg.points[1:]):
            if cur[0] - prev[0] > STILL_GAP_S:
                runs.append(run)
                run = []
            run.append(cur)
        runs.append(run)
        length = [r[-1][0] - r[0][0] for r in runs]
        rest = next((r for r, d in zip(reversed(runs), reversed(length)) if d >= 0.5 * self.dwell_s),
                    runs[int(np.argmax(length))])
        recent = [p for t, p in rest if t >= rest[-1][0] - self.dwell_s]
        return tuple(float(v) for v in np.mean(recent, axis=0))

    def _commit(self, seg: Segment) -> Optional[Pointing]:
        if seg.target == self.last_committed:
            return None
        self.last_committed = seg.target
        self.commits += 1
        point = self._rested_point(seg)
        rivals = sorted(((v, o) for o, v in seg.scores.items() if o != seg.target), reverse=True)
        chosen = seg.scores.get(seg.target, 0.0) if seg.target is not None else 0.0
        if rivals and chosen > 0:
            return Pointing(object=seg.target, point=point, runner_up=rivals[0][1],
                            runner_up_ratio=float(rivals[0][0] / chosen), rays=seg.rays)
        return Pointing(object=seg.target, point=point, rays=seg.rays)
