"""intent_fuser: hand frames + gestures + scene + robot state -> deixis, sentence, intent, feedback.

An episode lasts while the primary hand is in view (ended ``leave_s`` after it leaves, or at
``timeout_s``). Within it, gestures activate after holding ``hold_s``; pointing holds select the
objects (or table point) the ray dwelt on (see pointing.py); stable hand roll and
pinch aperture become parameters. The action gesture is the non-pointing gesture with the most
evidence; the grammar maps it to an action given the context. When the episode ends, a complete,
feasible sentence becomes an intent; otherwise the operator is told what is missing or wrong.
"""
from __future__ import annotations

from collections import deque
from typing import Literal, Optional

import msgspec
import numpy as np

from runtime.geometry import quat_to_matrix
from runtime.node import Node, Output, on
from runtime.ordering import InOrder
from runtime.service import data_dir
from schemas import (BtStatus, Deixis, DynamicGesture, Feedback, HandFrame, Intent, IntentAlternative, Pose, RobotState,
                     SceneObjects, Sentence, StaticGesture)
from schemas.domain import StaticLabel, domain

from .align import StreamAligner
from .deixis import PointingCalibration, object_likelihoods, table_point
from .grammar import Context, Grammar, actions_for, load_grammar
from .handgeo import WorldHand
from .holds import Hold, HoldTracker, StableValue
from .pointing import PointingSegmenter
from .sentence import Gathered, Pointing, fill

STILL_WINDOW_S = 0.1


class FuserConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    grammar: str = ""  # path; empty = data/gestures/grammar.yaml
    primary_hand: Literal["right", "left"] = "right"
    threshold: float = 0.6
    hold_s: float = 0.3
    leave_s: float = 0.04  # a tracker may drop a hand for a frame or two; longer means a new episode
    timeout_s: float = 8.0
    ray: Literal["index", "palm"] = "index"
    sigma_deg: float = 4.0  # residual spread of the measured ray (Leap: ~3 deg RMS held-pose jitter)
    max_angle_deg: float = 20.0
    min_likelihood: float = 0.35
    calibrate: bool = False  # learn the user's systematic pointing offset (docs/results.md: off by default)
    calibration_max_deg: float = 10.0
    smooth_s: float = 0.2
    dwell_s: float = 0.4
    still_speed: float = 0.08  # m/s: a palm slower than this holds its aim (dwells count, table points are read)
    deixis_rate_hz: float = 30.0
    roll_min_deg: float = 25.0
    roll_tolerance_deg: float = 12.0
    aperture_range: tuple[float, float] = (0.012, 0.15)
    aperture_tolerance: float = 0.012
    swipe_evidence_s: float = 0.6
    neutral_gesture: StaticLabel = "five"  # the relaxed open hand: an action only when nothing else was shown
    entry_grace_s: float = 0.5  # what the hand does while entering does not trigger stop or teleop
    immediate_hold_s: float = 0.45  # stop and teleop fire after this much deliberate hold
    swipe_min_confidence: float = 0.5
    table_z: float = 0.0
    max_frame_gap_s: float = 0.5  # no hand frame at all this long mid-episode: the sentence is dropped
    static_wait_s: float = 2.0  # a frame waits this long (frame time) for its static classification (align.py)

    def __post_init__(self) -> None:
        if not 0 < self.threshold < 1:
            raise ValueError("threshold must be in (0, 1)")
        if self.hold_s <= 0 or self.timeout_s <= self.hold_s:
            raise ValueError("need 0 < hold_s < timeout_s")
        if not self.static_wait_s >= 0:
            raise ValueError(f"static_wait_s must be >= 0, got {self.static_wait_s}")


class Episode:
    """Everything one episode has seen."""

    def __init__(self, number: int, start: float, cfg: FuserConfig) -> None:
        self.number = number
        self.start = start
        self.last_seen = start
        self.holds = HoldTracker(cfg.threshold, cfg.hold_s)
        self.action_holds: list[Hold] = []
        self.swipes: list[DynamicGesture] = []
        self.gathered = Gathered()
        self.pointing = PointingSegmenter(cfg.smooth_s, cfg.dwell_s, cfg.min_likelihood)
        self.roll = StableValue(cfg.hold_s, np.radians(cfg.roll_tolerance_deg))
        self.aperture = StableValue(cfg.hold_s, cfg.aperture_tolerance)
        self.done = False  # an immediate intent was already sent
        self.cfg = cfg
        self.palms: deque = deque()  # (stamp, palm) over the last STILL_WINDOW_S
        self.table_points: deque = deque()  # (stamp, point) over the last smooth_s

    def marker(self, stamp: float, point: Optional[tuple]) -> Optional[tuple]:
        """The table point shown to the user: the ray's meeting points with the table averaged over
        ``smooth_s`` (at a grazing angle one frame's point jitters by several cm)."""
        if point is None:
            self.table_points.clear()
            return None
        self.table_points.append((stamp, point))
        while self.table_points[0][0] < stamp - self.cfg.smooth_s:
            self.table_points.popleft()
        return tuple(float(v) for v in np.mean([p for _, p in self.table_points], axis=0))

    def still(self, stamp: float, palm: np.ndarray) -> bool:
        """The palm's net speed over the last STILL_WINDOW_S is below ``still_speed`` (tremor and
        tracking noise net out over the window; a hand moving to or from a pose does not)."""
        self.palms.append((stamp, np.asarray(palm, dtype=float)))
        while len(self.palms) > 2 and self.palms[1][0] <= stamp - STILL_WINDOW_S:
            self.palms.popleft()
        t0, p0 = self.palms[0]
        if stamp - t0 < 0.5 * STILL_WINDOW_S:
            return False
        return float(np.linalg.norm(palm - p0)) / (stamp - t0) < self.cfg.still_speed

    @property
    def id(self) -> str:
        return f"ep{self.number}-{int(round(self.start * 1000))}"


class IntentFuser(Node):
    name = "intent_fuser"
    publishes = ("deixis", "sentence", "intent", "feedback")

    def __init__(self, config: FuserConfig) -> None:
        self.cfg = config
        self.grammar: Grammar = load_grammar(config.grammar or data_dir() / "gestures" / "grammar.yaml")
        self.scene: Optional[SceneObjects] = None
        self.robot: Optional[RobotState] = None
        self.robot_order = InOrder()
        self.episode: Optional[Episode] = None
        self.episodes = 0
        self.last_static: Optional[StaticGesture] = None
        self.last_deixis_stamp = -1e9
        self.last_sentence: Optional[bytes] = None
        self.last_feedback: Optional[tuple] = None
        self.calibration = PointingCalibration(config.calibration_max_deg)
        self.executing_until = -1.0  # the executor is carrying out an intent until then
        self.palm_toward_robot = False
        self.palm_up = False
        self.wait_for_leave = False  # after a timeout, the hand must leave before a new episode
        self.last_seq: Optional[int] = None
        self.sensor_pose = Pose()
        self.aligner = StreamAligner(config.static_wait_s)

    # ---- inputs -------------------------------------------------------------------------
    @on("scene/objects")
    def on_scene(self, msg: SceneObjects) -> list[Output]:
        self.scene = msg
        return []

    @on("robot/state")
    def on_robot(self, msg: RobotState) -> list[Output]:
        if self.robot_order.fresh(msg):  # an older state that overtook the newest on the bus is not the arm now
            self.robot = msg
        return []

    @on("bt/status")
    def on_bt(self, msg: BtStatus) -> list[Output]:
        # the executor repeats "running" every 0.2 s; silence means it is gone (e.g. restarting)
        self.executing_until = msg.stamp + 1.0 if msg.state == "running" else -1.0
        return []

    # ---- the hand's streams, in the order of its frames (align.py) ----------------------------
    @on("hand/frame")
    def on_frame(self, msg: HandFrame) -> list[Output]:
        return self._fuse(self.aligner.frame(msg))

    @on("gesture/static")
    def on_static(self, msg: StaticGesture) -> list[Output]:
        return self._fuse(self.aligner.static(msg))

    @on("gesture/dynamic")
    def on_dynamic(self, msg: DynamicGesture) -> list[Output]:
        return self._fuse(self.aligner.swipe(msg))

    def _fuse(self, released) -> list[Output]:
        out: list[Output] = []
        for msg in released:
            fuse = (self._frame if isinstance(msg, HandFrame) else self._static if isinstance(msg, StaticGesture)
                    else self._swipe)
            out += fuse(msg)
        return out

    def service_status(self) -> dict:
        return {"frames_fused_unclassified": self.aligner.unclassified}

    def _swipe(self, msg: DynamicGesture) -> list[Output]:
        ep = self.episode
        if (ep is None or msg.side != self.cfg.primary_hand or msg.label == "none"
                or msg.confidence < self.cfg.swipe_min_confidence or msg.label not in self.grammar.gestures):
            return []
        if "point" in ep.holds.current:
            return []   # a pointing hand moving on to the next object is deixis, not a swipe
        ep.swipes.append(msg)
        return self._sentence_outputs(msg.stamp, f"swipe {msg.label.split('_')[-1]}")

    def _static(self, msg: StaticGesture) -> list[Output]:
        ep = self.episode
        hand = next((h for h in msg.hands if h.side == self.cfg.primary_hand), None)
        if ep is None or hand is None:
            return []
        activated, ended = ep.holds.update(msg.stamp, hand.probabilities)
        out: list[Output] = []
        for hold in activated:
            if hold.label != "point":
                ep.action_holds.append(hold)
        out += self._immediate(msg.stamp)
        for hold in ended:
            if hold.label == "point":
                self._add_pointing(ep.pointing.finish())
        if "point" not in ep.holds.current and ep.pointing.active and not any(h.label == "point" for h in ended):
            ep.pointing.reset()  # a pointing shape too brief to count
        if activated or ended:
            out += self._sentence_outputs(msg.stamp)
        return out

    def _frame(self, msg: HandFrame) -> list[Output]:
        hand = next((h for h in msg.hands if h.side == self.cfg.primary_hand), None)
        ep = self.episode
        out: list[Output] = []
        restarted = self.last_seq is not None and msg.seq < self.last_seq
        self.last_seq = msg.seq
        if ep is not None and msg.stamp - ep.last_seen > self.cfg.max_frame_gap_s:
            # the frames stopped mid-sentence (the hand source or its tracker died, a link was cut):
            # what the hand did meanwhile is unknown, so the sentence is dropped, never fused from
            # its halves. A restarted source (seq back) performs anew at once; a resumed one is
            # mid-gesture: the hand must leave first.
            if not ep.done:
                out += self._refuse(msg.stamp, "rejected", f"no hand frames for {msg.stamp - ep.last_seen:.1f} s "
                                                           "mid-sentence: sentence dropped")
            self.episode, ep = None, None
            self.wait_for_leave = not restarted
        if ep is not None and (msg.stamp - ep.start > self.cfg.timeout_s
                               or (hand is None and msg.stamp - ep.last_seen > self.cfg.leave_s)):
            out += self._end_episode(msg.stamp, timed_out=hand is not None)
            ep = None
        if hand is None:
            self.wait_for_leave = False
            return out
        self.sensor_pose = msg.sensor_pose
        if ep is None:
            if self.wait_for_leave:
                return out
            ep = self._start_episode(msg.stamp)
            out += self._sentence_outputs(msg.stamp)
        ep.last_seen = msg.stamp
        world = WorldHand(hand, msg.sensor_pose)
        # facing the robot: the palm's normal points back toward the robot base (world origin)
        toward_robot = -world.palm / max(float(np.linalg.norm(world.palm)), 1e-9)
        self.palm_toward_robot = float(np.dot(world.normal, toward_robot)) > 0.6
        self.palm_up = float(world.normal[2]) > 0.6  # held out to receive something
        out += self._track_pointing(msg, world)
        self._track_metrics(msg.stamp, world, msg)
        return out

    # ---- episodes -------------------------------------------------------------------------
    def _start_episode(self, stamp: float) -> Episode:
        self.episodes += 1
        self.episode = Episode(self.episodes, stamp, self.cfg)
        self.last_sentence = None
        self.last_feedback = None
        return self.episode

    def _end_episode(self, stamp: float, timed_out: bool) -> list[Output]:
        ep = self.episode
        self.wait_for_leave = timed_out
        for hold in ep.holds.end_all():
            if hold.label == "point":
                self._add_pointing(ep.pointing.finish())
        out: list[Output] = []
        if not ep.done:
            out += self._conclude(stamp, timed_out)
        self.episode = None
        return out

    # ---- deixis and metrics ----------------------------------------------------------------
    def _track_pointing(self, msg: HandFrame, world: WorldHand) -> list[Output]:
        ep = self.episode
        if "point" not in ep.holds.current:
            return []
        if abs(world.roll()) >= np.radians(self.cfg.roll_min_deg):
            # a rolled hand is giving an angle, not pointing: what it pointed at so far stands
            self._add_pointing(ep.pointing.finish())
            return []
        origin, raw = world.ray(self.cfg.ray)
        direction = self.calibration.correct(raw) if self.cfg.calibrate else raw
        objects = self.scene.objects if self.scene else []
        cands = object_likelihoods(origin, direction, objects, self.cfg.sigma_deg, self.cfg.max_angle_deg)
        point = table_point(origin, direction, self.cfg.table_z)
        self._add_pointing(ep.pointing.update(msg.stamp, cands, point, (origin, raw),
                                              still=ep.still(msg.stamp, world.palm)))
        if msg.stamp - self.last_deixis_stamp < 1.0 / self.cfg.deixis_rate_hz:
            return []
        self.last_deixis_stamp = msg.stamp
        # the candidate shown is the one the pointing would commit now (smoothed, with hysteresis)
        seg = ep.pointing.segment
        shown = seg.target if seg is not None else None
        return [("deixis", Deixis(stamp=msg.stamp, episode_id=ep.number, side=self.cfg.primary_hand,
                                  ray_origin=tuple(map(float, origin)), ray_direction=tuple(map(float, direction)),
                                  candidates=cands[:5], target_object=shown, table_point=ep.marker(msg.stamp, point),
                                  dwelt=shown is not None and seg.dwell >= self.cfg.dwell_s))]

    def _add_pointing(self, pointing: Optional[Pointing]) -> None:
        if pointing is not None and self.episode is not None:
            self.episode.gathered.pointings.append(pointing)

    def _learn_offset(self, objects: list[str]) -> None:
        """The sentence is final: the pointings it used (corrections dropped) teach the offset."""
        used = [p for p in self.episode.gathered.pointings if p.object is not None][-len(objects):] if objects else []
        for p in used:
            target = self._object(p.object)
            if target is not None:
                self.calibration.learn(p.rays, np.asarray(target.pose.position),
                                       p.runner_up_ratio if p.runner_up else 0.0)

    def _track_metrics(self, stamp: float, world: WorldHand, msg: HandFrame) -> None:
        ep = self.episode
        roll = world.roll()
        captured = ep.roll.update(stamp, roll if abs(roll) >= np.radians(self.cfg.roll_min_deg) else None)
        if captured is not None:
            ep.gathered.params["roll"] = abs(captured)
        top = self._top_label()
        lo, hi = self.cfg.aperture_range
        aperture = world.aperture()
        shape_ok = top in ("pinch", "none") and all(world.extended(f) for f in (2, 3, 4))
        captured = ep.aperture.update(stamp, aperture if shape_ok and lo <= aperture <= hi else None)
        if captured is not None:
            ep.gathered.params["aperture"] = captured
        if len(msg.hands) == 2:
            a, b = (WorldHand(h, msg.sensor_pose).palm for h in msg.hands)
            ep.gathered.params["hands_distance"] = float(np.linalg.norm(a - b))

    def _top_label(self) -> str:
        ep = self.episode
        live = [h for h in ep.holds.current.values()]
        return max(live, key=lambda h: h.evidence).label if live else "none"

    # ---- the sentence ---------------------------------------------------------------------
    def _action_gesture(self) -> tuple[Optional[str], float]:
        """The gesture with the most evidence: static holds (not overlapping a swipe) or swipes;
        the neutral open hand only when nothing else was shown."""
        ep = self.episode
        windows = [(s.window_start, s.stamp) for s in ep.swipes]
        scored: dict[str, float] = {}
        for hold in ep.action_holds:
            if hold.label in self.grammar.gestures and not any(hold.start < end and hold.last > start
                                                                for start, end in windows):
                scored[hold.label] = max(scored.get(hold.label, 0.0), hold.evidence)
        for swipe in ep.swipes:
            scored[swipe.label] = max(scored.get(swipe.label, 0.0), swipe.confidence * self.cfg.swipe_evidence_s)
        if len(scored) > 1:
            scored.pop(self.cfg.neutral_gesture, None)
        return max(scored.items(), key=lambda kv: kv[1], default=(None, 0.0))

    def _context(self) -> Context:
        kinds = self._kinds()
        objects = self.episode.gathered.objects if self.episode else []
        last = self._object(objects[-1]) if objects else None
        now = self.robot.stamp if self.robot is not None else 0.0
        busy = now < self.executing_until and not self.teleoperating
        return Context(holding=bool(self.robot and self.robot.holding), robot_busy=busy,
                       palm_toward_robot=self.palm_toward_robot, palm_up=self.palm_up,
                       object_kinds=[kinds.get(o, "unknown") for o in objects],
                       last_open=bool(last and last.state.open_fraction and last.state.open_fraction > 0.5))

    @property
    def teleoperating(self) -> bool:
        return self.robot is not None and self.robot.mode == "teleop"

    def _kinds(self) -> dict[str, str]:
        return {o.id: o.kind for o in (self.scene.objects if self.scene else [])}

    def _contents(self) -> dict[str, list[str]]:
        return {o.id: list(o.state.contains) for o in (self.scene.objects if self.scene else []) if o.state.contains}

    def _object(self, object_id: str):
        return next((o for o in (self.scene.objects if self.scene else []) if o.id == object_id), None)

    def _reading(self):
        """(gesture, actions, filled) for the current episode."""
        gesture, evidence = self._action_gesture()
        if gesture is None:
            return None, [], None, 0.0
        actions = actions_for(self.grammar, gesture, self._context())
        return gesture, actions, self._fill(actions[0]), evidence

    def _fill(self, action: str):
        held = self.robot.holding if self.robot else None
        return fill(self.grammar.actions[action], self.episode.gathered, self._kinds(), held, self._contents())

    def _sentence_outputs(self, stamp: float, note: str = "") -> list[Output]:
        ep = self.episode
        gesture, actions, filled, _ = self._reading()
        if filled is None:
            sentence = Sentence(stamp=stamp, episode_id=ep.number, state="building",
                                missing=["action gesture"])
            text = "show an action gesture"
        else:
            sentence = Sentence(stamp=stamp, episode_id=ep.number, state="building", action=actions[0],
                                gesture=gesture, slots=filled.slots, missing=filled.missing,
                                complexity=filled.complexity)
            text = self._describe(actions[0], filled)
        wire = msgspec.msgpack.encode(msgspec.structs.replace(sentence, stamp=0.0))
        if wire == self.last_sentence:
            return []
        self.last_sentence = wire
        out: list[Output] = [("sentence", sentence)]
        selected = ep.gathered.objects[-1] if ep.gathered.objects else None
        if (text, selected) != self.last_feedback:
            self.last_feedback = (text, selected)
            out.append(("feedback", Feedback(stamp=stamp, text=text, episode_id=ep.number, selected_object=selected,
                                             missing=sentence.missing)))
        return out

    @staticmethod
    def _describe(action: str, filled) -> str:
        parts = [action] + filled.objects
        if filled.missing:
            return f"{' '.join(parts)}: point at the {filled.missing[0]}"
        return f"{' '.join(parts)}: ready"

    def _is_immediate(self, actions: list[str]) -> bool:
        return bool(actions) and self.grammar.actions[actions[0]].immediate

    def _immediate(self, stamp: float) -> list[Output]:
        """Immediate actions (stop, teleop, hand over) act at once, without waiting for the hand
        to leave, once held deliberately (counted from the end of the hand's entry) and with
        their sentence complete (hand over needs the object: held, or pointed at first)."""
        ep = self.episode
        if ep.done:
            return []
        for hold in ep.holds.current.values():
            if not hold.active or stamp - max(hold.start, ep.start + self.cfg.entry_grace_s) < self.cfg.immediate_hold_s:
                continue
            actions = actions_for(self.grammar, hold.label, self._context())
            if not self._is_immediate(actions):
                continue
            filled = self._fill(actions[0])
            if not (filled.missing or filled.problems):
                ep.done = True
                return self._emit(stamp, hold.label, actions, filled, hold.mean_probability)
        return []

    def _conclude(self, stamp: float, timed_out: bool) -> list[Output]:
        ep = self.episode
        gesture, actions, filled, evidence = self._reading()
        if self.teleoperating and not self._is_immediate(actions):
            return self._refuse(stamp, "rejected", "teleoperating: the hand drives the arm (thumbs up hands it back)")
        if filled is None:
            return self._refuse(stamp, "timeout" if timed_out else "rejected", "no action gesture seen")
        if filled.missing:
            return self._refuse(stamp, "timeout" if timed_out else "rejected",
                                f"{actions[0]} needs the {', '.join(filled.missing)}", actions[0], filled.missing)
        if filled.problems:
            return self._refuse(stamp, "rejected", "; ".join(filled.problems), actions[0])
        unknown = [o for o in filled.objects if self._object(o) is None and o != (self.robot and self.robot.holding)]
        if unknown:
            return self._refuse(stamp, "rejected", f"{', '.join(unknown)} not in the scene", actions[0])
        hold = max((h for h in ep.action_holds if h.label == gesture), key=lambda h: h.evidence, default=None)
        confidence = hold.mean_probability if hold else min(1.0, evidence / self.cfg.swipe_evidence_s)
        return self._emit(stamp, gesture, actions, filled, confidence)

    def _emit(self, stamp, gesture, actions, filled, confidence) -> list[Output]:
        ep = self.episode
        params = dict(filled.params) if filled else {}
        if gesture.startswith("swipe_"):
            params.update(self._swipe_displacement(gesture, params.pop("distance", 0.1)))
        # teleop takes the arm, or hands it back when the hand already drives it
        active = not self.teleoperating if actions[0] == "teleop" else None
        objects = filled.objects if filled else []
        if self.cfg.calibrate:
            self._learn_offset([o for o in objects if o != (self.robot.holding if self.robot else None)])
        intent = Intent(stamp=stamp, id=ep.id, action=actions[0], episode_id=ep.number,
                        target_object=objects[0] if objects else None, objects=objects,
                        target_location=filled.location if filled else None, params=params, active=active,
                        confidence=float(min(1.0, confidence)), gestures=[gesture],
                        alternatives=self._alternatives(actions, objects, confidence))
        sentence = Sentence(stamp=stamp, episode_id=ep.number, state="complete", action=actions[0], gesture=gesture,
                            slots=filled.slots if filled else [], complexity=filled.complexity if filled else 0)
        words = " ".join([actions[0]] + objects)
        return [("sentence", sentence), ("intent", intent),
                ("feedback", Feedback(stamp=stamp, text=f"command: {words}", episode_id=ep.number,
                                      selected_object=intent.target_object))]

    def _alternatives(self, actions: list[str], objects: list[str], confidence: float) -> list[IntentAlternative]:
        """Other readings: the same action with a pointing's runner-up object, where that still
        makes a valid sentence (a cube lying in the bowl is no rival for "into the bowl"), ranked by
        how near it came; then the other actions the gesture can mean."""
        ep = self.episode
        spec = self.grammar.actions[actions[0]]
        held = self.robot.holding if self.robot else None
        out = []
        for i, p in enumerate(ep.gathered.pointings):
            if p.object not in objects or not p.runner_up or p.runner_up_ratio < 0.25:
                continue
            swapped = list(ep.gathered.pointings)
            swapped[i] = msgspec.structs.replace(p, object=p.runner_up)
            if not fill(spec, Gathered(pointings=swapped, params=ep.gathered.params), self._kinds(), held,
                        self._contents()).problems:
                out.append(IntentAlternative(action=actions[0], target_object=p.runner_up,
                                             confidence=float(min(1.0, confidence) * p.runner_up_ratio)))
        out.sort(key=lambda a: -a.confidence)
        return out + [IntentAlternative(action=a, target_object=objects[0] if objects else None) for a in actions[1:3]]

    def _refuse(self, stamp, state, reason, action=None, missing=()) -> list[Output]:
        ep = self.episode
        return [("sentence", Sentence(stamp=stamp, episode_id=ep.number, state=state, action=action,
                                      missing=list(missing), refusal=reason)),
                ("feedback", Feedback(stamp=stamp, text=f"not understood: {reason}", level="warning",
                                      episode_id=ep.number))]

    def _swipe_displacement(self, gesture: str, distance: float) -> dict[str, float]:
        """A swipe moves the gripper the way the hand moved, as the operator sees it: the swipe's
        direction in the sensor frame, turned into the world by the sensor's pose."""
        d = quat_to_matrix(self.sensor_pose.orientation) @ np.asarray(domain().swipe_directions[gesture], float) * distance
        return {"dx": float(d[0]), "dy": float(d[1]), "dz": float(d[2])}


NODE = IntentFuser
CONFIG = FuserConfig
