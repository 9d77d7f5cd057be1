"""The simulated operator: performs a script of gesture sentences with human timing.

Each sentence: the hand enters the field (rising from below, toward the sensor), performs its
steps, then leaves; no hands are seen for a gap. Transitions between poses are minimum-jerk in
palm position, orientation and joint angles; static gestures are held (``hold_s``, default the
user's ~0.6-1.0 s); swipes and other motions use motion.py's profiles. Per user (from the seed):
hand size, tempo, stroke style, tremor, pointing bias. Per frame: sensor noise on joints,
frame-time jitter, dropped frames.

Pointing aims the index finger (knuckle -> tip) at a world target from the hand's position, with
a systematic per-user angular offset and a per-pointing jitter. With ``use_feedback`` the
operator watches which object the system selects (``deixis`` target_object or ``feedback``
selected_object) and, when it is not its target, re-aims with a reduced error and holds longer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import hand_model as hm
from .motion import Style, motion_path, tremor
from .script import Sentence, Step
from .skeleton import to_hand

D = np.pi / 180.0
HOME = np.array([0.0, 0.22, 0.02])            # sensor frame, m: above the sensor
ENTRY = np.array([0.03, -0.13, 0.12])         # offset of where the hand appears, relative to home
DOWN_D, DOWN_N = np.array([0.0, 0.0, -1.0]), np.array([0.0, -1.0, 0.0])
OFFER = np.array([0.0, 0.03, -0.10])          # where an offered hand goes by default, relative to home
SPOT_TOLERANCE = 0.02                         # m: a table marker this close to the spot looks on it
CORRECTION_GAIN = 0.5                         # a re-aim goes this fraction of the seen miss beyond the target


def _unit(v):
    return v / max(np.linalg.norm(v), 1e-12)


def frame_of(d, n):
    """Rotation matrix with columns (d x n, d, n)."""
    d = _unit(d)
    n = _unit(n - np.dot(n, d) * d)
    return np.stack([np.cross(d, n), d, n], axis=1)


def rot(axis, angle):
    return hm.rot_axis(np.asarray(axis, float)[None], np.array([float(angle)]))[0]


def log_rot(R):
    """(axis, angle) of a rotation matrix."""
    c = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    angle = float(np.arccos(c))
    if angle < 1e-9:
        return np.array([1.0, 0.0, 0.0]), 0.0
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if np.linalg.norm(axis) < 1e-9:   # 180 degrees
        w, v = np.linalg.eigh(R + np.eye(3))
        axis = v[:, -1]
    return _unit(axis), angle


@dataclass
class Key:
    """A hand state: palm position, orientation frame (columns e1, d, n), joint angles (5, 4)."""

    palm: np.ndarray
    R: np.ndarray
    P: np.ndarray

    def copy(self) -> "Key":
        return Key(self.palm.copy(), self.R.copy(), self.P.copy())


def blend(a: Key, b: Key, s: float) -> Key:
    m = float(np.clip(s, 0, 1))
    m = m * m * m * (10 + m * (-15 + 6 * m))
    axis, angle = log_rot(b.R @ a.R.T)
    return Key(a.palm + m * (b.palm - a.palm), rot(axis, angle * m) @ a.R, a.P + m * (b.P - a.P))


class Activity:
    """A timed piece of the performance; ``at(t)`` gives the hand state (None: no hand);
    ``stroke``: for a swipe, when the swipe stroke itself runs (training's ground truth)."""

    def __init__(self, t0: float, duration: float, fn, label: str = "") -> None:
        self.t0, self.duration, self.fn, self.label = t0, duration, fn, label
        self.stroke: tuple[float, float] | None = None

    @property
    def t1(self) -> float:
        return self.t0 + self.duration

    def at(self, t: float):
        return self.fn(min(max(t - self.t0, 0.0), self.duration))


class Operator:
    """Turns sentences into hand states over time; ``state(t)`` is called with increasing t."""

    def __init__(self, sentences: list[Sentence], seed: int = 0, side: str = "right", hold_s: float | None = None,
                 gap_s: float = 1.0, point_bias_deg: float = 3.0, point_jitter_deg: float = 1.5,
                 use_feedback: bool = False, loop: bool = False, objects: dict | None = None,
                 sensor_R: np.ndarray | None = None, sensor_t: np.ndarray | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        self.user = hm.sample_users(self.rng, 1)
        self.style = Style.sample(self.rng)
        self.hold_s = hold_s if hold_s is not None else self.style.hold_s
        self.gap_s = gap_s
        self.side = side
        b = self.rng.normal(0, 1, 2)
        self.point_bias = b / max(np.linalg.norm(b), 1e-9) * abs(self.rng.normal(point_bias_deg, point_bias_deg / 3)) * D
        self.point_jitter = point_jitter_deg * D
        self.use_feedback = use_feedback
        # visual reaction time to what the viewer shows (own generator: the user's other traits stay)
        self.rt = float(np.clip(np.random.default_rng([seed, 1]).normal(0.25, 0.03), 0.15, 0.45))
        self._acknowledged: Activity | None = None
        self.loop = loop
        self.objects = objects if objects is not None else {}
        self.sensor_R = np.eye(3) if sensor_R is None else sensor_R
        self.sensor_t = np.zeros(3) if sensor_t is None else sensor_t
        self.sentences = sentences
        self.queue: list[Step] = []
        self.sentence_index = -1
        self.cur: Activity | None = None
        self.key: Key | None = None           # last hand state (None while out of view)
        self.pointing: dict | None = None      # current pointing step: target and corrections
        self.offering = False                  # the hand is held out palm up (until it leaves)
        self.done = False
        self._shapes: dict[str, np.ndarray] = {}
        self._tremor = tremor(self.rng, 6000, 100.0, self.style.tremor_mm)

    # ---------------------------------------------------------------- shapes and aiming
    def shape(self, gesture: str, width: float | None = None) -> np.ndarray:
        """This user's way of making a gesture (fixed per user, small variation per use)."""
        key = gesture if width is None else f"{gesture}:{width:.3f}"
        if key not in self._shapes:
            P = hm.sample_shape(self.rng, gesture, 1, users=self.user, width=None if width is None else np.array([width]))
            if gesture == "point":
                P[0, 1, 1:] = [2 * D, 4 * D, 2 * D]        # pointing: index straight
            self._shapes[key] = P[0]
        P = self._shapes[key].copy()
        if gesture != "pinch":
            P = P + self.rng.normal(0, 1.5 * D, P.shape)
        return P

    def world_to_sensor(self, p) -> np.ndarray:
        return self.sensor_R.T @ (np.asarray(p, float) - self.sensor_t)

    def target_point(self, target) -> np.ndarray | None:
        if isinstance(target, (tuple, list)):
            return self.world_to_sensor(target)
        if target in self.objects:
            return self.world_to_sensor(self.objects[target])
        return None

    def index_ray(self, key: Key):
        hb = self.pose(key)
        knuckle, tip = hb.J[0, 1, 1], hb.J[0, 1, 4]
        return tip, _unit(tip - knuckle)

    def aim(self, palm: np.ndarray, P: np.ndarray, target: np.ndarray, error: np.ndarray) -> Key:
        """Orientation pointing the index ray at ``target`` from ``palm``, then turned by ``error``
        (yaw, pitch rad)."""
        d = _unit(target - palm)
        key = Key(palm, frame_of(d, DOWN_N), P)
        for _ in range(12):  # until the index ray really passes through the target (a bent finger
            tip, ray = self.index_ray(key)  # and the palm-down constraint make this converge slowly)
            want = _unit(target - tip)
            axis = np.cross(ray, want)
            s = np.linalg.norm(axis)
            if s < 1e-4:
                break
            key.R = rot(axis / s, np.arcsin(min(s, 1.0))) @ key.R
            key.R = frame_of(key.R[:, 1], DOWN_N)           # keep the palm facing down (no roll)
        d = key.R[:, 1]
        side = _unit(np.cross(d, [0.0, 1.0, 0.0]))
        up = np.cross(side, d)
        R_err = rot(up, error[0]) @ rot(side, error[1])
        key.R = frame_of(R_err @ key.R[:, 1], DOWN_N)
        return key

    # ---------------------------------------------------------------- activities
    def _hold(self, t0: float, key: Key, duration: float, label: str) -> Activity:
        k = key.copy()
        return Activity(t0, duration, lambda s: k, label)

    def _move(self, t0: float, a: Key, b: Key, duration: float, label: str) -> Activity:
        a, b = a.copy(), b.copy()
        return Activity(t0, duration, lambda s: blend(a, b, s / duration), label)

    def _then(self, *acts: Activity) -> Activity:
        acts = list(acts)
        t0 = acts[0].t0
        total = sum(a.duration for a in acts)

        def fn(s):
            for a in acts:
                if s <= a.duration or a is acts[-1]:
                    return a.fn(min(s, a.duration))
                s -= a.duration
        act = Activity(t0, total, fn, acts[-1].label)
        act.arrive = t0 + total - acts[-1].duration     # when the last part (a hold) begins
        return act

    def _transition_time(self, a: Key, b: Key) -> float:
        dist = np.linalg.norm(b.palm - a.palm)
        _, ang = log_rot(b.R @ a.R.T)
        joints = np.abs(b.P - a.P).max()
        return self.style.tempo * (0.25 + 1.2 * dist + 0.15 * ang + 0.12 * joints)

    def build(self, step: Step, t0: float) -> Activity:
        cur = self.key
        hold = float(step.opts.get("hold", self.hold_s))
        tempo = self.style.tempo
        if step.kind == "enter":
            P = self.shape("five") * 0.5 + self.shape("grab") * 0.2
            home = Key(HOME + self.rng.normal(0, 0.02, 3), frame_of(DOWN_D, DOWN_N), P)
            start = Key(home.palm + ENTRY, frame_of(rot([1, 0, 0], 25 * D) @ DOWN_D, DOWN_N), P)
            return self._then(self._move(t0, start, home, 0.6 * tempo, "enter"), self._hold(0, home, 0.25, "enter"))
        if step.kind == "leave":
            away = cur.copy()
            away.palm = away.palm + np.array([0.0, -0.12, 0.15])
            out = self._move(t0, cur, away, 0.45 * tempo, "leave")
            gap = float(step.opts.get("gap", self.gap_s))
            return self._then(out, Activity(0, gap, lambda s: None, "gap"))
        if step.kind == "wait":
            return self._hold(t0, cur, float(step.arg), "wait")
        if step.kind == "point":
            return self._point(step, t0, hold)
        if step.kind == "offer":  # fingers toward the robot, palm up, where the thing is to come
            palm = self.world_to_sensor(step.arg) if step.arg is not None else HOME + OFFER
            b = Key(palm, frame_of(DOWN_D, -DOWN_N), self.shape("five"))
            self.offering = True
            return self._then(self._move(t0, cur, b, self._transition_time(cur, b), "five"),
                              self._hold(0, b, hold, "five"))
        if step.kind == "stop":  # fingers up, palm toward the robot (away from the user)
            b = Key(cur.palm, frame_of(np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, -1.0])), self.shape("five"))
            return self._then(self._move(t0, cur, b, self._transition_time(cur, b), "five"),
                              self._hold(0, b, hold, "five"))
        if step.kind in hm.SHAPES:
            width = float(step.arg) if step.kind == "pinch" and step.arg is not None else None
            b = Key(cur.palm, frame_of(cur.R[:, 1], cur.R[:, 2]), self.shape(step.kind, width))
            if self.pointing is None and step.kind != "pinch" and not self.offering:
                b.R = frame_of(DOWN_D, DOWN_N)
            return self._then(self._move(t0, cur, b, self._transition_time(cur, b), step.kind),
                              self._hold(0, b, hold, step.kind))
        if step.kind == "roll":
            b = cur.copy()
            b.R = rot(cur.R[:, 1], float(step.arg) * D) @ cur.R
            dur = tempo * (0.35 + abs(float(step.arg)) / 180.0)
            return self._then(self._move(t0, cur, b, dur, "roll"), self._hold(0, b, hold, "roll"))
        if step.kind in ("swipe", "motion"):
            kind = step.arg
            dur, path = motion_path(kind, self.rng, self.style)
            shape = self.shape("five") if step.kind == "swipe" else cur.P
            R0 = frame_of(DOWN_D, DOWN_N) if step.kind == "swipe" else cur.R
            end_disp = path(np.array([dur]))[0]
            start = Key(HOME - 0.5 * end_disp * (step.kind == "swipe") + self.rng.normal(0, 0.01, 3), R0, shape)
            prep = self._move(t0, cur, start, self._transition_time(cur, start), kind)
            settle = self._hold(0, start, 0.2 * tempo, kind)

            def fn(s, start=start, path=path):
                k = start.copy()
                k.palm = start.palm + path(np.array([s]))[0]
                return k
            motion = Activity(0, dur, fn, kind)
            final = fn(dur)
            act = self._then(prep, settle, motion, self._hold(0, final, 0.3 * tempo, kind))
            begin = t0 + prep.duration + settle.duration
            act.stroke = (begin, begin + dur)
            return act
        raise ValueError(f"cannot perform step {step.kind!r}")

    def _point(self, step: Step, t0: float, hold: float, corrections: int = 0, error_scale: float = 1.0,
               shift=None) -> Activity:
        """Point at ``step.arg`` (aiming ``shift`` beside it, sensor frame m: a correction)."""
        cur = self.key
        target = self.target_point(step.arg) if step.arg is not None else None
        P = self.shape("point")
        palm = HOME + self.rng.normal(0, 0.015, 3)
        if target is None:                      # unknown object: point ahead and down
            target = palm + np.array([0.0, -0.25, -0.35])
        shift = np.zeros(3) if shift is None else np.asarray(shift, float)
        target = target + shift
        err_deg = step.opts.get("error")
        bias = self.point_bias if err_deg is None else self.point_bias / max(np.linalg.norm(self.point_bias), 1e-9) * float(err_deg) * D
        error = error_scale * (bias + self.rng.normal(0, self.point_jitter, 2))
        b = self.aim(palm, P, target, error)
        self.pointing = dict(step=step, hold=hold, corrections=corrections, target_id=step.arg, shift=shift)
        return self._then(self._move(t0, cur, b, self._transition_time(cur, b), "point"), self._hold(0, b, hold, "point"))

    def feedback(self, selected: str | None, now: float, marker=None) -> None:
        """The system says it selects ``selected`` (and shows the ray's table point at
        ``marker``); re-aim if that is not the target object, or, aiming at a table spot, if the
        marker sits more than ``SPOT_TOLERANCE`` from it."""
        if not (self.use_feedback and self.pointing and self.cur is not None and self.cur.label == "point"):
            return
        p = self.pointing
        target = p["target_id"]
        if isinstance(target, str):
            wrong = selected is not None and selected != target
        else:
            wrong = (marker is not None and target is not None
                     and float(np.hypot(marker[0] - target[0], marker[1] - target[1])) > SPOT_TOLERANCE)
        if not wrong:
            p.pop("wrong_since", None)
            return
        # judged once the hand has stopped: re-aim when the shown candidate has stayed wrong for
        # a reaction time (the finger sweeps over other objects on its way)
        since = p.setdefault("wrong_since", max(now, getattr(self.cur, "arrive", self.cur.t0)))
        if p["corrections"] >= 3 or now - since < self.rt:
            return
        # the user moves the highlight, not its idea of the object: it aims a little beyond the
        # target, away from what is shown (the wrong object, or the table marker)
        seen = self.target_point(selected) if isinstance(target, str) else self.world_to_sensor(marker)
        shift = p["shift"] + (CORRECTION_GAIN * (self.target_point(target) - seen) if seen is not None else 0.0)
        self.key = self.cur.at(now)
        self.cur = self._point(p["step"], now, p["hold"] + 0.3, p["corrections"] + 1,
                               error_scale=0.3 ** (p["corrections"] + 1), shift=shift)

    def confirmed(self, gesture: str | None, objects: set[str], now: float) -> None:
        """Pace by the system's confirmation (``use_feedback``): a user who sees the held gesture
        (``gesture``) or the pointed object (in ``objects``) taken into the sentence, or shown as
        pointed at long enough, moves on a reaction time later instead of holding for the whole
        hold time; holds only get shorter."""
        cur = self.cur
        if not self.use_feedback or cur is None or cur is self._acknowledged or now < cur.t0:
            return
        if cur.label == "point":
            target = self.pointing["target_id"] if self.pointing else None
            seen = isinstance(target, str) and target in objects
        else:
            seen = cur.label in hm.SHAPES and cur.label == gesture
        if seen:
            self._acknowledged = cur
            end = max(now + self.rt, getattr(cur, "arrive", cur.t0))
            cur.duration = min(cur.duration, end - cur.t0)

    # ---------------------------------------------------------------- timeline
    def _next(self, t0: float) -> bool:
        if not self.queue:
            self.sentence_index += 1
            if self.sentence_index >= len(self.sentences):
                if not self.loop or not self.sentences:
                    self.done = True
                    return False
                self.sentence_index = 0
            self.queue = [Step("enter")] + list(self.sentences[self.sentence_index])
        step = self.queue.pop(0)
        if step.kind == "hand":
            self.side = str(step.arg)
            return self._next(t0)
        if step.kind != "point":
            self.pointing = None
        if step.kind in ("enter", "leave"):
            self.offering = False
        if self.key is None and step.kind != "enter":
            self.queue.insert(0, step)
            step = Step("enter")
        self.cur = self.build(step, t0)
        return True

    def state(self, t: float) -> Key | None:
        """The hand at time t (None: out of view). Times must not decrease."""
        while self.cur is None or t >= self.cur.t1:
            start = self.cur.t1 if self.cur is not None else t
            if self.cur is not None:
                self.key = self.cur.at(self.cur.t1)
            if self.done or not self._next(start):
                self.key = None
                return None
        k = self.cur.at(t)
        if k is not None:
            k = k.copy()
            k.palm = k.palm + self._tremor[int(t * 100) % len(self._tremor)]
        return k

    def pose(self, key: Key):
        sign = np.array([1.0 if self.side == "right" else -1.0])
        return hm.pose_hands(self.user, key.P[None], key.palm[None], key.R[:, 1][None], key.R[:, 2][None], sign)

    def hand(self, key: Key, noise_m: float, velocity=(0.0, 0.0, 0.0)):
        hb = self.pose(key)
        J = hb.J[0] + self.rng.normal(0, noise_m, hb.J[0].shape)
        return to_hand(J, hb.palm[0], hb.wrist[0], hb.direction[0], hb.normal[0], self.side, hb.width[0],
                       velocity=velocity)
