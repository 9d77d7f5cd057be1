"""The simulated teleoperator: steers the end effector with its palm, the way a person reaches.

Teleoperation (services/bt_executor Teleop) maps palm displacement x``scale`` (1.5) onto the end
effector, relative to where the hand entered the field, and grab strength onto the gripper opening.
This operator receives a *task plan* (see ``parse_plan``), watches the scene (scene/objects), the
robot (robot/state) and the system's intents (teleop on/off), and moves its hand so that the end
effector reaches each waypoint:

* every movement is a minimum-jerk palm trajectory whose duration follows Fitts' law,
  ``MT = a + b log2(2D/W)``, D the end-effector distance and W twice the waypoint's tolerance
  (the index of difficulty is the same in palm space: scale cancels). Per simulated user
  a ~ N(0.20, 0.03) s and b ~ N(0.20, 0.03) s/bit, the range measured for uninstrumented in-air
  pointing with a Leap-style tracker (effective throughput 3-4 bit/s; Brown & Stuerzlinger 2016,
  Bachmann et al. 2015, Sensors 15:214) - slower than direct reaching (b ~ 0.1 s/bit, Fitts 1954);
* the primary movement ends short or long: amplitude gain ~ N(0.97, 0.04) (primary sub-movements
  typically undershoot by a few %, Meyer et al. 1988; Elliott et al. 2001) with a directional error
  of 2 % of the distance per perpendicular axis;
* after each movement the operator waits for the arm to settle (it is speed-limited, 0.5 m/s), then
  reacts to what it sees (visual reaction time ~ N(0.25, 0.03) s, Carlton 1981 / Welford) and makes
  corrective sub-movements, each also Fitts-timed, until the end effector is within tolerance
  (at most 10 sub-movements per waypoint);
* clutch: a hand that would leave the comfortable volume above the sensor (sensor frame
  x +-0.12, y 0.12..0.34, z -0.10..0.12 m) moves as far as it comfortably can, then leaves the
  field through the nearest face of the tracking volume (the comfortable one + 2 cm; frames outside
  it show no hand), travels back outside the field (Fitts-timed, W = 0.1 m) and re-enters through
  the nearest face at a point chosen so that the rest of the movement fits; the executor re-anchors
  there. What the sensor sees of the exit and entry moves the arm too: the operator corrects it;
* seeing where the gripper is: every look (before each corrective sub-movement, and when judging
  that a waypoint is reached) estimates the gripper-to-target offset with an error that grows
  with the viewing distance from the operator's eyes (standing behind the sensor) and is far
  larger along the line of sight (depth) than across it: sd ``depth_error`` x distance along it
  and ``lateral_error`` x distance across it (defaults 1.5 % and 0.3 %: at ~1 m, 15 mm and 3 mm).
  Each further look at the same waypoint sees sqrt(n) times better (the operator watches longer);
  lowering a held object, its height above the support is judged from the visible gap (lateral sd).
  The operator stops correcting when the offset *looks* within tolerance, so it ends where it
  believes it is; a grasp that closes on nothing (the robot holds nothing afterwards) is seen and
  retried: open, up a little, aim again, close (at most 3 tries);
* hand shape: a relaxed open hand while moving, a fist (grab_strength ~1 and a fist skeleton) to
  close the gripper, open again to release; closing/opening the hand takes ~0.35 s, then the
  operator waits until the fingers have stopped;
* gesture sentences (``thumbsup`` to start and end teleoperation) are performed by the gesture
  operator (operator.py); one whose effect does not show (intent teleop active=1 / 0) is repeated,
  up to 3 times.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from schemas.domain import kinds_where

from .operator import DOWN_D, DOWN_N, Activity, Key, Operator, blend, frame_of
from .script import ScriptError, Step, parse_step

COMFORT_LO = np.array([-0.12, 0.12, -0.10])    # sensor frame (m): x right, y up, z toward the user
COMFORT_HI = np.array([0.12, 0.34, 0.12])
TRACK_MARGIN = 0.02                            # the tracker still sees the hand this far beyond it
CENTRE = (COMFORT_LO + COMFORT_HI) / 2
SETTLED = 0.02                                 # m/s net over SETTLE_WINDOW: the arm has stopped to the eye
SETTLE_WINDOW = 0.3                            # s (the tremor's mm-sized jitter nets out over it)
LOSS_M = 0.03                                  # palm travel the tracker sees of a quick exit / entry
MANIP = ("reach", "over", "lower", "lift", "close", "open", "grip", "release", "wait")
EYE_FROM_SENSOR = np.array([0.35, 0.0, 0.50])  # world offset (m): a standing operator's eyes behind the sensor
GRASP_TRIES = 3
ALIASES = {"grip": "close", "release": "open"}
PHASES = {"primary": "move", "correct": "correct", "partial": "move", "settle": "wait for arm", "react": "react",
          "clutch out": "clutch", "clutch return": "clutch", "clutch in": "clutch", "close": "grip", "open": "grip",
          "grip": "grip", "gap": "gap", "wait": "wait", "wait robot": "wait for arm", "hold": "wait"}


@dataclass
class PlanStep:
    kind: str                 # reach, over, lower, lift, close, open, wait, or "gesture"
    target: object = None     # object id, "id@start", or a world point (x, y[, z])
    opts: dict = field(default_factory=dict)
    gesture: Step | None = None


def _target(words: list[str]):
    text = " ".join(words)
    if not text:
        return None
    if "," in text:
        try:
            xyz = tuple(float(c) for c in text.split(","))
        except ValueError:
            raise ScriptError(f"bad point {text!r}") from None
        if len(xyz) not in (2, 3):
            raise ScriptError(f"point {text!r}: x,y or x,y,z")
        return xyz
    return text


def parse_plan(text: str) -> list[list[PlanStep]]:
    """Sentences separated by ``|`` (or newlines), steps by ``;``. A sentence of manipulation steps
    is one teleoperation stretch (the hand may clutch in between); gesture steps (script.py's
    grammar, e.g. ``thumbsup``) make their own sentence.

        thumbsup | reach can; close; lift; over bowl; lower; open; lift | thumbsup

    reach TARGET [rim]   above the target at cruise height, then down to its grasp point
                         (``rim``: a bowl's wall on its -y side)
    over TARGET          above TARGET at cruise height; holding something: the held object's
                         centre over it. TARGET: object id, ``id@start`` (where it first was), x,y
    lower [H]            down at the current spot: holding, until the held object's bottom is H
                         (default 0.012 m) above the support (the container of the last ``over``,
                         else the table); otherwise to height H (m)
    lift [Z]             up to cruise height (or to Z m)
    close | grip         make a fist (gripper closes);   open | release   open the hand
    wait S               keep still
    Options ``dx=``, ``dy=`` (m) shift a target; ``tol=`` sets the tolerance (m).
    """
    sentences: list[list[PlanStep]] = []
    for chunk in text.replace("\n", "|").split("|"):
        cur: list[PlanStep] = []
        for part in chunk.split(";"):
            part = part.split("#", 1)[0].strip()
            if not part:
                continue
            words = part.split()
            head = ALIASES.get(words[0].lower(), words[0].lower())
            if head not in MANIP:
                if cur:
                    sentences.append(cur)
                    cur = []
                step = parse_step(part)
                if step.kind == "leave":
                    continue
                if sentences and sentences[-1] and sentences[-1][0].kind == "gesture" and not cur:
                    sentences[-1].append(PlanStep("gesture", gesture=step))
                else:
                    sentences.append([PlanStep("gesture", gesture=step)])
                continue
            opts, args = {}, []
            for w in words[1:]:
                if "=" in w:
                    k, v = w.split("=", 1)
                    opts[k] = float(v)
                elif w == "rim":
                    opts["rim"] = True
                else:
                    args.append(w)
            if head in ("reach", "over") and not args:
                raise ScriptError(f"{head} needs a target")
            if head == "wait":
                opts["s"] = float(args[0]) if args else 1.0
                args = []
            if head in ("lower", "lift") and args:
                opts["h" if head == "lower" else "z"] = float(args[0])
                args = []
            cur.append(PlanStep(head, _target(args), opts))
        if cur:
            sentences.append(cur)
    if not sentences:
        raise ScriptError("empty teleoperation plan")
    return sentences


class HKey(Key):
    """A hand state with the grip (0 open .. 1 fist) the device reports as grab strength."""

    def __init__(self, palm, R, P, grip: float = 0.0) -> None:
        super().__init__(palm, R, P)
        self.grip = grip

    def copy(self) -> "HKey":
        return HKey(self.palm.copy(), self.R.copy(), self.P.copy(), self.grip)


def hblend(a: HKey, b: HKey, s: float) -> HKey:
    k = blend(a, b, s)
    m = float(np.clip(s, 0, 1))
    m = m * m * m * (10 + m * (-15 + 6 * m))
    return HKey(k.palm, k.R, k.P, a.grip + m * (b.grip - a.grip))


def inside(p, lo, hi) -> bool:
    return bool(np.all(p >= lo - 1e-9) and np.all(p <= hi + 1e-9))


class Teleoperator(Operator):
    """``state(t)`` / ``hand(key, noise)`` / ``done`` like Operator; fed with ``on_robot``,
    ``on_intent`` and ``objects`` (positions) / ``sizes`` by the hand_source node."""

    def __init__(self, plan: list[list[PlanStep]], seed: int = 0, side: str = "right", scale: float = 1.5,
                 fitts_a: float = 0.20, fitts_b: float = 0.20, reaction_s: float = 0.25,
                 sensor_R=None, sensor_t=None, hold_s=None, gap_s: float = 1.0,
                 depth_error: float = 0.015, lateral_error: float = 0.003) -> None:
        super().__init__([], seed=seed, side=side, hold_s=hold_s, gap_s=gap_s, sensor_R=sensor_R, sensor_t=sensor_t)
        r = self.rng
        # perception: its own generator, so the motor parameters below stay what they were per seed
        self.look_rng = np.random.default_rng([seed, 2])
        self.eye = self.sensor_t + EYE_FROM_SENSOR
        acuity = float(np.clip(self.look_rng.normal(1.0, 0.15), 0.6, 1.4))   # this user's eyesight
        self.depth_sd, self.lateral_sd = depth_error * acuity, lateral_error * acuity
        self.plan = plan
        self.scale = scale
        self.a = float(np.clip(r.normal(fitts_a, 0.03), 0.5 * fitts_a, 2 * fitts_a))
        self.b = float(np.clip(r.normal(fitts_b, 0.03), 0.5 * fitts_b, 2 * fitts_b))
        self.rt = float(np.clip(r.normal(reaction_s, 0.03), 0.15, 0.45))
        self.gain_mean, self.gain_sd, self.dir_sd = 0.97, 0.04, 0.02
        self.sizes: dict[str, np.ndarray] = {}
        self.kinds: dict[str, str] = {}
        self.start_pos: dict[str, np.ndarray] = {}
        self.ee: np.ndarray | None = None
        self.ee_speed = 0.0
        self.width = 0.08
        self.width_speed = 0.0
        self.holding: str | None = None
        self.held_offset: np.ndarray | None = None    # ee - held object's centre, at the grasp
        self.teleop_on = False
        self.support: str | None = None               # container named by the last ``over``
        self.aim_xy: np.ndarray | None = None          # where the last over/reach put the gripper
        self.last_reach: PlanStep | None = None        # the reach a close grasps at (retried if it misses)
        self.grasp_retries = 0
        self._robot_hist: deque = deque()
        self._t = 0.0
        self.moves = 0
        self.clutches = 0
        self.corrections = 0
        self.log: list[tuple[float, str]] = []
        self.phases: dict[str, float] = {}              # seconds spent per kind of activity
        self._program = self._run()

    # ---------------------------------------------------------------- observations
    def on_objects(self, objects) -> None:
        for o in objects:
            p = np.asarray(o.pose.position, float)
            self.objects[o.id] = p
            self.sizes[o.id] = np.asarray(o.size, float)
            self.kinds[o.id] = o.kind
            self.start_pos.setdefault(o.id, p.copy())

    def on_robot(self, msg) -> None:
        ee = np.asarray(msg.ee_pose.position, float)
        hist = self._robot_hist
        hist.append((msg.stamp, ee, msg.gripper_width))
        while len(hist) > 2 and hist[1][0] <= msg.stamp - SETTLE_WINDOW:
            hist.popleft()
        t0, ee0, w0 = hist[0]
        if msg.stamp - t0 >= 0.5 * SETTLE_WINDOW:   # net speeds over the last SETTLE_WINDOW
            self.ee_speed = float(np.linalg.norm(ee - ee0)) / (msg.stamp - t0)
            self.width_speed = abs(msg.gripper_width - w0) / (msg.stamp - t0)
        self.ee, self.width = ee, msg.gripper_width
        if msg.holding != self.holding:
            self.holding = msg.holding
            if msg.holding is not None and msg.holding in self.objects:
                self.held_offset = ee - self.objects[msg.holding]
            else:
                self.held_offset = None

    def on_intent(self, msg) -> None:
        if msg.action == "teleop":
            self.teleop_on = msg.active is not False

    # ---------------------------------------------------------------- geometry
    def to_sensor_dir(self, d_world) -> np.ndarray:
        return self.sensor_R.T @ np.asarray(d_world, float)

    def seen_offset(self, target: np.ndarray, looks: int = 1, gap: bool = False) -> np.ndarray:
        """Target minus end effector as this look sees it: the true offset plus an error along
        the line of sight (depth) and across it, both growing with the viewing distance; the
        ``looks``-th look at the same waypoint sees sqrt(looks) times better (watching longer).
        ``gap``: lowering something onto a support, the height is judged from the visible gap
        between the two, as precisely as across the line of sight."""
        err = target - self.ee
        sight = target - self.eye
        dist = float(np.linalg.norm(sight))
        u = sight / max(dist, 1e-9)
        scale = dist / np.sqrt(max(looks, 1))
        across = self.look_rng.normal(0.0, self.lateral_sd * scale, 3)
        across -= np.dot(across, u) * u
        seen = err + across + self.look_rng.normal(0.0, self.depth_sd * scale) * u
        if gap:
            seen[2] = err[2] + self.look_rng.normal(0.0, self.lateral_sd * scale)
        return seen

    def fitts(self, distance: float, width: float) -> float:
        ident = np.log2(max(2.0 * distance / max(width, 1e-4), 1.0))
        return max(0.15, self.a + self.b * float(ident))

    def _point(self, target) -> np.ndarray:
        if isinstance(target, tuple):
            return np.array([target[0], target[1], target[2] if len(target) > 2 else 0.0])
        name, _, when = str(target).partition("@")
        src = self.start_pos if when == "start" else self.objects
        if name not in src:
            raise ScriptError(f"teleoperation plan: no object {name!r} in the scene")
        return src[name].copy()

    def _top(self, oid: str) -> float:
        return float(self.objects[oid][2] + self.sizes[oid][2] / 2)

    def cruise(self) -> float:
        tops = [self._top(o) for o in self.objects if o != self.holding and self.kinds.get(o) not in kinds_where(fixed=True)]
        held = self.sizes[self.holding][2] if self.holding in self.sizes else 0.0
        return max(tops + [0.1]) + held + 0.10

    def rim_xy(self, oid: str) -> np.ndarray:
        p = self.objects[oid]
        return np.array([p[0], p[1] - (self.sizes[oid][0] / 2 - 0.003)])

    # ---------------------------------------------------------------- timeline
    def _next(self, t0: float) -> bool:
        self._t = t0
        try:
            self.cur = next(self._program)
        except StopIteration:
            self.done = True
            return False
        label = self.cur.label if self.cur.label in PHASES else "gesture"
        self.phases[PHASES.get(label, label)] = self.phases.get(PHASES.get(label, label), 0.0) + self.cur.duration
        return True

    def state(self, t: float):
        k = super().state(t)
        if k is not None and not inside(k.palm, COMFORT_LO - TRACK_MARGIN, COMFORT_HI + TRACK_MARGIN):
            return None                         # outside the tracking volume: no hand
        return k

    def hand(self, key, noise_m: float, velocity=(0.0, 0.0, 0.0)):
        h = super().hand(key, noise_m, velocity)
        grip = getattr(key, "grip", None)
        if grip is not None:
            h.grab_strength = float(np.clip(grip + self.rng.normal(0, 0.005), 0.0, 1.0))
        return h

    # ---------------------------------------------------------------- activities
    def _act(self, duration: float, fn, label: str) -> Activity:
        return Activity(self._t, duration, fn, label)

    def _hold_for(self, duration: float, label: str = "hold") -> Activity:
        k = None if self.key is None else self.key.copy()
        return self._act(duration, lambda s: k, label)

    def _move_to(self, b: HKey, duration: float, label: str, track=None) -> Activity:
        """Minimum-jerk move to ``b``; ``track`` = (from, to): the hand is seen only within
        ``LOSS_M`` of ``from`` (leaving) or of ``to`` (entering)."""
        a = self.key.copy()
        if not isinstance(a, HKey):
            a = HKey(a.palm, a.R, a.P, 0.0)
        if track is None:
            return self._act(duration, lambda s: hblend(a, b, s / duration), label)
        near_a, near_b = track

        def fn(s):
            k = hblend(a, b, s / duration)
            ref = near_a if near_a is not None else near_b
            return k if np.linalg.norm(k.palm - ref) <= LOSS_M else None
        return self._act(duration, fn, label)

    def open_shape(self):
        return self.shape("five") * 0.5 + self.shape("grab") * 0.2

    def _say(self, text: str) -> None:
        self.log.append((round(self._t, 3), text))

    # ---------------------------------------------------------------- the program
    def _run(self):
        for sentence in self.plan:
            if sentence[0].kind == "gesture":
                yield from self._gestures(sentence)
            else:
                for step in sentence:
                    yield from self._manip(step)
                if self.key is not None:
                    yield from self._clutch_out()
                    yield self._act(self.gap_s * 0.5, lambda s: None, "gap")

    def _gestures(self, sentence: list[PlanStep]):
        thumbs = any(s.gesture.kind == "thumbsup" for s in sentence)
        want = not self.teleop_on
        for attempt in range(3):
            if self.key is not None:
                yield from self._clutch_out()
            self.key = None
            self.pointing = None
            for step in [Step("enter")] + [s.gesture for s in sentence]:
                yield self.build(step, self._t)
            yield from self._clutch_out()
            gap = self._act(self.gap_s, lambda s: None, "gap")
            yield gap
            if not thumbs or self.teleop_on == want:
                self._say(f"gestures {[s.gesture.kind for s in sentence]} done (teleop {self.teleop_on})")
                return
            self._say(f"no effect seen: repeating (attempt {attempt + 2})")

    def _manip(self, step: PlanStep):
        self._say(f"{step.kind} {step.target or ''}".strip())
        if step.kind == "wait":
            if self.key is None:
                yield self._act(step.opts["s"], lambda s: None, "gap")
            else:
                yield self._hold_for(step.opts["s"], "wait")
            return
        if step.kind == "open":
            yield from self._grip(0.0)
            return
        if step.kind == "close":
            yield from self._grip(1.0)
            for _ in range(GRASP_TRIES - 1):
                if self.holding is not None or self.last_reach is None:
                    break
                # closed on nothing: open, back up a little, look again and go down once more
                self.grasp_retries += 1
                self._say("missed the grasp: trying again")
                yield from self._grip(0.0)
                z = min(self.ee[2] + 0.04, self.cruise())
                yield from self._reach(np.array([self.ee[0], self.ee[1], z]), 0.02, 0.015)
                yield from self._manip(self.last_reach)
                yield from self._grip(1.0)
            return
        dx, dy = step.opts.get("dx", 0.0), step.opts.get("dy", 0.0)
        if step.kind in ("reach", "over"):
            self.last_reach = step if step.kind == "reach" else None
            p = self._point(step.target)
            oid = None if isinstance(step.target, tuple) else str(step.target).partition("@")[0]
            if step.kind == "reach" and step.opts.get("rim") and oid is not None:
                xy = self.rim_xy(oid)
            elif self.holding is not None and self.held_offset is not None:
                xy = p[:2] + self.held_offset[:2]      # the held object's centre over the target
            else:
                xy = p[:2]
            xy = xy + np.array([dx, dy])
            self.aim_xy = xy
            self.support = oid if (step.kind == "over" and oid and self.kinds.get(oid) in kinds_where(container=True)) else None
            precise = step.kind == "reach" or self.holding is not None
            tol = step.opts.get("tol", 0.006 if precise else 0.012)
            yield from self._reach(np.array([xy[0], xy[1], step.opts.get("z", self.cruise())]), tol, 0.03)
            if step.kind == "reach":
                if step.opts.get("rim"):
                    z = self._top(oid) - 0.012
                else:
                    z = max(self._top(oid) - min(0.025, self.sizes[oid][2] / 2), 0.022)
                yield from self._reach(np.array([xy[0], xy[1], z]), tol, 0.008, descend=True)
            return
        xy = self.aim_xy if self.aim_xy is not None else self.ee[:2].copy()
        if step.kind == "lift":
            z = step.opts.get("z", self.cruise())
            yield from self._reach(np.array([xy[0], xy[1], z]), step.opts.get("tol", 0.02), 0.03)
        elif step.kind == "lower":
            if self.holding is not None and self.held_offset is not None:
                surface = 0.0
                if self.support is not None and self.support in self.objects:
                    surface = float(self.objects[self.support][2] - self.sizes[self.support][2] / 2) + 0.01
                bottom_to_ee = self.held_offset[2] + self.sizes[self.holding][2] / 2
                z = surface + step.opts.get("h", 0.012) + bottom_to_ee
            else:
                z = step.opts.get("h", 0.05)
            yield from self._reach(np.array([xy[0], xy[1], z]), step.opts.get("tol", 0.01), 0.01, descend=True,
                                   gap=self.holding is not None)

    def _observe(self):
        """Wait for the arm to settle (net end-effector speed over the last 0.3 s below 2 cm/s, i.e.
        under 6 mm: the user's tremor, x1.5, jitters it by a few mm; at most 2 s), then the
        visual reaction time."""
        waited = 0.0
        while self.ee is not None and (self.ee_speed > SETTLED or self.width_speed > 0.01) and waited < 2.0:
            yield self._hold_for(0.05, "settle")
            waited += 0.05
        yield self._hold_for(self.rt, "react")

    def _reach(self, target: np.ndarray, tol_xy: float, tol_z: float, descend: bool = False, gap: bool = False):
        """Sub-movements until the end effector is within (tol_xy, tol_z) of ``target``;
        ``descend``: going down onto something, so the horizontal error is corrected first;
        ``gap``: the height is judged from the gap to the support (``seen_offset``)."""
        while self.ee is None:
            yield self._hold_for(0.05, "wait robot")
        tol = min(tol_xy, tol_z)
        primary = True
        for sub in range(16):
            if self.key is not None and sub > 0:
                yield from self._observe()
            err = self.seen_offset(target, looks=sub + 1, gap=gap)
            if np.linalg.norm(err[:2]) <= tol_xy and abs(err[2]) <= tol_z:
                return
            if descend and np.linalg.norm(err[:2]) > tol_xy and err[2] < -tol_z:
                err = np.array([err[0], err[1], 0.0])     # line up above it, then go straight down
            dp = self.to_sensor_dir(err) / self.scale
            if self.key is None:
                yield from self._clutch_in(dp)
                continue
            palm = self.key.palm
            dist = float(np.linalg.norm(err))
            gain = self.rng.normal(self.gain_mean, self.gain_sd)
            u = dp / max(np.linalg.norm(dp), 1e-9)
            perp = self.rng.normal(0, self.dir_sd * np.linalg.norm(dp), 3)
            perp -= np.dot(perp, u) * u
            goal = palm + gain * dp + perp
            if inside(goal, COMFORT_LO - 0.01, COMFORT_HI + 0.01):
                goal = np.clip(goal, COMFORT_LO, COMFORT_HI)      # a little further is still fine
            if not inside(goal, COMFORT_LO, COMFORT_HI):
                f = self._fit(palm, dp)
                span = COMFORT_HI - COMFORT_LO - 0.02
                if np.all(np.abs(dp) <= span) or f * np.linalg.norm(dp) * self.scale < 0.03:
                    # would fit from a better start (or at the edge already): clutch first
                    yield from self._clutch_out()
                    continue
                goal = palm + f * dp
                dur = self.fitts(f * dist, 0.1)
                label = "partial"
            else:
                dur = self.fitts(dist, 2 * tol)
                label = "primary" if primary else "correct"
                self.corrections += not primary
                primary = False
            self.moves += 1
            self._say(f"  {label} {dur:.2f}s D={dist:.3f} v={self.ee_speed:.3f} wv={self.width_speed:.3f}")
            b = HKey(goal, frame_of(DOWN_D, DOWN_N), self.key.P if getattr(self.key, "grip", 0.0) > 0.5 else self.open_shape(),
                     getattr(self.key, "grip", 0.0))
            yield self._move_to(b, dur, label)
        self._say("gave up on a waypoint")

    @staticmethod
    def _fit(palm: np.ndarray, d: np.ndarray) -> float:
        """The largest fraction of displacement ``d`` that keeps the palm comfortable."""
        f = 1.0
        for i in range(3):
            if d[i] > 1e-9:
                f = min(f, (COMFORT_HI[i] - palm[i]) / d[i])
            elif d[i] < -1e-9:
                f = min(f, (COMFORT_LO[i] - palm[i]) / d[i])
        return max(0.0, f)

    def _clutch_out(self):
        """Leave the field: a quick withdrawal upward, away from the table (the tracker loses the
        fast hand after ``LOSS_M`` of travel)."""
        if self.key is None:
            return
        palm = self.key.palm
        u = np.array([0.0, 1.0, 0.0])
        out = HKey(palm + 0.12 * u, self.key.R.copy(), self.key.P.copy(), getattr(self.key, "grip", 0.0))
        self.clutches += 1
        self._say("clutch out")
        yield self._move_to(out, 0.25 * self.style.tempo, "clutch out", track=(palm, None))
        self._exit_point = out.palm.copy()
        self.key = None

    def _clutch_in(self, dp: np.ndarray):
        """Travel back outside the field, then come in toward a start point ``p_in`` chosen so
        that displacement ``dp`` fits (centred in the comfortable volume), moving the way the arm
        must go; the tracker picks the hand up ``LOSS_M`` before it stops (the executor anchors
        there), so what it sees of the entry moves the arm a little in the wanted direction."""
        p_in = np.clip(CENTRE - 0.5 * dp, COMFORT_LO + 0.01, COMFORT_HI - 0.01)
        u = dp / np.linalg.norm(dp) if np.linalg.norm(dp) > 1e-6 else np.array([0.0, 0.0, -1.0])
        start = p_in - 0.12 * u
        back = getattr(self, "_exit_point", start)
        travel = self.fitts(float(np.linalg.norm(start - back)) * self.scale, 0.1)
        yield self._act(travel, lambda s: None, "clutch return")
        grip = 1.0 if self.holding is not None else 0.0
        P = self.shape("grab") if grip > 0.5 else self.open_shape()
        self.key = HKey(start, frame_of(DOWN_D, DOWN_N), P, grip)
        self._say("clutch in")
        yield self._move_to(HKey(p_in, frame_of(DOWN_D, DOWN_N), P, grip), 0.25 * self.style.tempo, "clutch in",
                            track=(None, p_in))

    def _grip(self, grip: float):
        if self.key is None:
            yield from self._clutch_in(np.zeros(3))
        P = self.shape("grab") if grip > 0.5 else self.open_shape()
        b = HKey(self.key.palm.copy(), self.key.R.copy(), P, grip)
        yield self._move_to(b, 0.35 * self.style.tempo, "close" if grip > 0.5 else "open")
        yield self._hold_for(0.1, "grip")
        yield from self._observe()
