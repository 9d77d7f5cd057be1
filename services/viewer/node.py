"""The viewer: bus messages -> "draw" records -> Rerun.

``Viewer.draw(topic, msg)`` is a pure translation from one message to a list of ``Draw`` records
(entity path, archetype kind, keyword data, static flag), in world metres, with time taken only
from the message stamp; it needs no rerun and is what the tests check. ``RerunSink`` (sink.py)
turns records into ``rr.log`` calls on the ``sim_time`` timeline; ``Viewer.serve`` runs the node
live on the bus through the shared Zenoh adapter and serves Rerun's web viewer; ``gesturebot view``
feeds a recording through the same node.

What is drawn (entity paths):
  world/table, world/sensor                      a placeholder table (until sim/geometry) and the hand sensor
  world/fixed/<body>/<shape>                     the world's fixed bodies (table, drawer housings) from
                                                 sim/geometry
  world/objects/<id>[/<shape>|/label]            a Transform3D at the pose from scene/objects (or sim/state
                                                 until perception speaks), under it the object's geoms
                                                 from sim/geometry (a box of its size without them):
                                                 yellow = pointed-at target, orange = other candidates,
                                                 green = in the sentence
  world/robot/links/<link>/<shape>               the arm: each link's geoms from sim/geometry, placed by
                                                 a Transform3D per sim/links message (rate robot_hz)
  world/robot/ee(_axes)                          the end effector pose from robot/state
  world/hand/<side>/fingers|palm                 5 finger line strips (+ palm) moved into the world
                                                 by HandFrame.sensor_pose, throttled to hand_hz
  world/hand/<side>/ray|table_point              the deixis ray (Arrows3D) and where it meets z=0
  camera/image, camera/hands                     a camera source's image (EncodedImage) with the
                                                 tracked hands' landmarks and bones drawn on it
  gestures/static/<side>/<label>                 Scalars: calibrated probabilities over time
  gestures/dynamic, feedback, intent             TextLog lines
  sentence, plan                                 TextDocument (markdown)
  calibration/prompt, calibration/log            a live calibration's prompt now (TextDocument, markdown:
                                                 what to do, take i of n, progress; the profile at the
                                                 end) and every prompt line (TextLog)
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Optional

import msgspec
import numpy as np

from runtime.geometry import quat_to_matrix
from runtime.node import Node, on
from runtime.ordering import InOrder
from schemas import (BtStatus, CalibrationPrompt, CameraImage, Deixis, DynamicGesture, Feedback, HandFrame, Intent,
                     RobotState, SceneObjects, Sentence, SimGeometry, SimLinks, SimState, StaticGesture)
from schemas.domain import NO_GESTURE, domain
from schemas.scene import Geom

from .draw import CALIBRATION_PANEL, Draw
from .shapes import geom_draws, transform

# colours (RGB)
OBJECT = (120, 150, 190)
CANDIDATE = (255, 140, 40)
TARGET = (255, 220, 0)
SELECTED = (60, 200, 90)
TABLE = (150, 120, 90)
HAND = {"left": (90, 170, 255), "right": (255, 120, 160)}
RAY = (255, 80, 80)
ROBOT = (200, 200, 200)
AXES = ((230, 60, 60), (60, 200, 60), (60, 110, 240))

# MediaPipe's 21 landmarks as bone chains: each finger from the wrist, and the palm's knuckle line
LANDMARK_CHAINS = ((0, 1, 2, 3, 4), (0, 5, 6, 7, 8), (0, 9, 10, 11, 12), (0, 13, 14, 15, 16), (0, 17, 18, 19, 20),
                   (5, 9, 13, 17))

class ViewerConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Rates are upper bounds by message stamp (a 120 Hz two-hand stream is drawn at ``hand_hz``).
    ``objects``: draw world/objects from ``scene`` (perception), ``sim`` (ground truth) or
    ``auto`` (sim/state until the first scene/objects arrives, then perception only)."""

    hand_hz: float = 30.0
    image_hz: float = 10.0             # camera images drawn (each is a JPEG: bound the browser's load)
    gesture_hz: float = 30.0
    scene_hz: float = 10.0
    robot_hz: float = 30.0
    ray_length: float = 0.8            # m
    ray_hold_s: float = 0.5            # a ray with no new deixis for this long is cleared
    objects: Literal["auto", "scene", "sim"] = "auto"
    timeline: str = "sim_time"
    # live service: where the web viewer and its data server listen; optional .rrd copy
    web_port: int = 9090
    grpc_port: int = 9876
    bind: str = "127.0.0.1"
    save: Optional[str] = None
    memory_limit: str = "25%"          # of RAM the data server keeps for late-joining browsers
    keep_up: bool = True               # live: draw only the newest pending frame / state per topic

    def __post_init__(self) -> None:
        for name in ("hand_hz", "image_hz", "gesture_hz", "scene_hz", "robot_hz"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


def to_world(pose, points) -> np.ndarray:
    """Points (N x 3, in the frame ``pose`` places) moved into the world."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    return pts @ quat_to_matrix(pose.orientation).T + np.asarray(pose.position, dtype=float)


def _text(path: str, text: str) -> Draw:
    return Draw(path, "TextDocument", {"text": text, "media_type": "text/markdown"})


def _fmt_value(slot) -> str:
    v = slot.value
    if slot.point is not None:
        return "(" + ", ".join(f"{x:.2f}" for x in slot.point) + ") m"
    if len(slot.objects) > 1:
        return ", ".join(slot.objects)
    if isinstance(v, float):
        return f"{v:.3g} {slot.unit}".strip()
    return str(v)


CALIBRATION_HEADING = {"show": "\u25b6 {say}", "hold": "\u25b6 {say}", "relax": "relax",
                       "done": "\u2713 calibration done", "failed": "\u2717 calibration failed"}
TAKE_MARKS = ("\u25a0", "\u25a1")   # a take done, a take to come
MAX_TAKE_MARKS = 40                  # the progress line's length at most


def calibration_text(msg: CalibrationPrompt) -> str:
    """The calibration panel: what to do now as a heading, the prompt's own line (what the terminal
    printed), the profile when written, and the takes done as a line of marks."""
    lines = [f"# {CALIBRATION_HEADING[msg.phase].format(say=msg.say)}", "", f"**{msg.text.strip()}**", ""]
    if msg.profile:
        lines += [f"profile: `{msg.profile}`", ""]
    if msg.takes > 0:
        done = {"show": msg.take - 1, "hold": msg.take - 1, "done": msg.takes}.get(msg.phase, msg.take)
        done = max(0, min(done, msg.takes))
        marks = min(msg.takes, MAX_TAKE_MARKS)
        filled = round(marks * done / msg.takes)
        bar = TAKE_MARKS[0] * filled + TAKE_MARKS[1] * (marks - filled)
        lines.append(f"### {bar}  {done} of {msg.takes} takes done")
    return "\n".join(lines)


class Throttle:
    """Lets an event through at most ``hz`` times per second of stamp time, per key; a stamp that
    goes back in time (a new run, a replay restarted) always passes."""

    def __init__(self, hz: float) -> None:
        self.period = 1.0 / hz
        self.last: dict = {}

    def __call__(self, stamp: float, key=None) -> bool:
        last = self.last.get(key)
        if last is None or stamp < last or stamp - last >= self.period - 1e-9:
            self.last[key] = stamp
            return True
        return False


@dataclass
class _Box:
    center: tuple
    half: tuple
    quat: tuple
    label: str


class Viewer(Node):
    """Pure translation node; ``serve`` (its own adapter, see runtime.service.main) runs it live."""

    name = "viewer"
    publishes = ()

    def __init__(self, config: ViewerConfig | None = None, sink=None) -> None:
        self.config = config or ViewerConfig()
        self.sink = sink
        c = self.config
        self._hand = Throttle(c.hand_hz)
        self._image = Throttle(c.image_hz)
        self._gesture = Throttle(c.gesture_hz)
        self._scene = Throttle(c.scene_hz)
        self._robot = Throttle(c.robot_hz)
        self._links = Throttle(c.robot_hz)
        self.robot_order = InOrder()
        self._geometry: Optional[list] = None        # SimGeometry.bodies last drawn
        self._object_geoms: dict[str, list[Geom]] = {}
        self._link_names: set[str] = set()
        self._started = False
        self._sensor: Optional[tuple] = None
        self._hands_drawn: set[str] = set()
        self._rays: dict[str, float] = {}            # side -> stamp of its last deixis
        self._boxes: dict[str, _Box] = {}
        self._object_looks: dict[str, tuple] = {}
        self._scene_seen = False
        self._target: Optional[str] = None
        self._target_dwelt = False
        self._candidates: dict[str, float] = {}
        self._selected: set[str] = set()
        self._docs: dict[str, str] = {}              # last text per document: log only changes
        self._series: set[str] = set()

    # hands, images, poses and probabilities are redrawn by the next message anyway; events are not
    KEEP_UP_TOPICS = frozenset({"hand/frame", "camera/image", "gesture/static", "scene/objects", "sim/state",
                                "sim/links", "robot/state"})

    @property
    def coalesce_topics(self) -> frozenset[str]:
        return self.KEEP_UP_TOPICS if self.config.keep_up else frozenset()

    def service_status(self) -> dict:
        """Live: how far behind the bus the drawing is (wall-clock stamps only)."""
        lag = getattr(self.sink, "lag", None)
        return {} if lag is None else {"lag_s": lag.last, "max_lag_s": lag.max, "lag_samples": lag.n}

    # ------------------------------------------------------------------ Node API
    def handle(self, topic: str, msg) -> list:
        """Dispatch adapter entry point: draw, hand the records to the sink, publish nothing."""
        draws = self.draw(topic, msg)
        if self.sink is not None and draws:
            self.sink.log(msg.stamp, draws)
        return []

    def draw(self, topic: str, msg) -> list[Draw]:
        """The draw records for one message (empty when throttled or nothing changed)."""
        out = [] if self._started else self._static()
        self._started = True
        out += getattr(self, self.handlers[topic])(msg) or []
        return out

    def _static(self) -> list[Draw]:
        return [Draw("world/table", "Boxes3D", {"centers": [(0.6, 0.0, -0.01)], "half_sizes": [(0.55, 0.5, 0.01)],
                                                "colors": [TABLE], "fill_mode": "solid"}, static=True)]

    # ------------------------------------------------------------------ hands
    @on("hand/frame")
    def on_hand(self, msg: HandFrame) -> list[Draw]:
        out: list[Draw] = []
        pose = msg.sensor_pose
        key = (pose.position, pose.orientation)
        if key != self._sensor:
            self._sensor = key
            out.append(Draw("world/sensor", "Points3D", {"positions": [pose.position], "radii": [0.02],
                                                          "colors": [(40, 40, 40)], "labels": ["hand sensor"]}))
        seen = {h.side for h in msg.hands}
        for side in sorted(self._hands_drawn - seen):  # a hand that left: wipe it, ray included
            out.append(Draw(f"world/hand/{side}", "Clear", {"recursive": True}))
            self._hands_drawn.discard(side)
            self._rays.pop(side, None)
        for side, t in list(self._rays.items()):  # pointing stopped: no deixis for ray_hold_s
            if msg.stamp - t > self.config.ray_hold_s or msg.stamp < t:
                out += [Draw(f"world/hand/{side}/ray", "Clear", {"recursive": False}),
                        Draw(f"world/hand/{side}/table_point", "Clear", {"recursive": False})]
                del self._rays[side]
        if not msg.hands or not self._hand(msg.stamp):
            return out
        for hand in msg.hands:
            joints = [[f.bones[0].prev_joint] + [b.next_joint for b in f.bones] for f in hand.fingers]
            palm = [hand.fingers[0].bones[0].prev_joint] + [f.bones[1].prev_joint for f in hand.fingers[1:]] \
                + [hand.fingers[4].bones[0].prev_joint, hand.wrist, hand.fingers[0].bones[0].prev_joint]
            pts = to_world(pose, np.vstack([np.asarray(joints, float).reshape(-1, 3), np.asarray(palm, float)]))
            strips = pts[:25].reshape(5, 5, 3)
            colour = HAND.get(hand.side, (255, 255, 255))
            out.append(Draw(f"world/hand/{hand.side}/fingers", "LineStrips3D",
                            {"strips": list(strips), "radii": [0.004], "colors": [colour]}))
            out.append(Draw(f"world/hand/{hand.side}/palm", "LineStrips3D",
                            {"strips": [pts[25:]], "radii": [0.003], "colors": [colour],
                             "labels": [f"{hand.side} hand"]}))
            self._hands_drawn.add(hand.side)
        return out

    @on("camera/image")
    def on_camera(self, msg: CameraImage) -> list[Draw]:
        if not self._image(msg.stamp):
            return []
        out = [Draw("camera/image", "EncodedImage", {"contents": msg.data, "media_type": f"image/{msg.encoding}"})]
        if not msg.hands:
            return out + [Draw("camera/hands", "Clear", {"recursive": False})]
        strips, colours = [], []
        for hand in msg.hands:
            for chain in LANDMARK_CHAINS:
                strips.append([hand.landmarks[i] for i in chain])
                colours.append(HAND.get(hand.side, (255, 255, 255)))
        return out + [Draw("camera/hands", "LineStrips2D", {"strips": strips, "colors": colours, "radii": [1.5]})]

    # ------------------------------------------------------------------ gestures
    @on("gesture/static")
    def on_static(self, msg: StaticGesture) -> list[Draw]:
        out = []
        for hand in msg.hands:
            if not self._gesture(msg.stamp, hand.side):
                continue
            for label, p in sorted(hand.probabilities.items()):
                path = f"gestures/static/{hand.side}/{label}"
                if path not in self._series:  # one fixed colour per label, the same for both hands
                    self._series.add(path)
                    out.append(Draw(path, "SeriesLines", {"colors": [domain().gesture_color(label)],
                                                          "names": [f"{hand.side} {label}"]}, static=True))
                out.append(Draw(path, "Scalars", {"scalars": float(p)}))
        return out

    @on("gesture/dynamic")
    def on_dynamic(self, msg: DynamicGesture) -> list[Draw]:
        if msg.label == NO_GESTURE:
            return []
        return [Draw("gestures/dynamic", "TextLog",
                     {"text": f"{msg.side} {msg.label} ({msg.confidence:.2f}, DTW {msg.distance:.2f})",
                      "level": "INFO", "color": domain().gesture_color(msg.label)})]

    # ------------------------------------------------------------------ deixis and objects
    @on("deixis")
    def on_deixis(self, msg: Deixis) -> list[Draw]:
        side = msg.side
        self._rays[side] = msg.stamp
        d = np.asarray(msg.ray_direction, float)
        n = np.linalg.norm(d)
        d = d / n if n > 1e-9 else d
        label = msg.target_object or ("table" if msg.table_point is not None else "nothing")
        if msg.dwelt:
            label += " (counts)"   # pointed at long enough: the user may move on
        length = self.config.ray_length
        if msg.table_point is not None:  # the ray stops where it meets the table
            length = min(length, float(np.linalg.norm(np.subtract(msg.table_point, msg.ray_origin))))
        out = [Draw(f"world/hand/{side}/ray", "Arrows3D",
                    {"origins": [msg.ray_origin], "vectors": [tuple(d * length)],
                     "radii": [0.004], "colors": [RAY], "labels": [f"-> {label}"]})]
        if msg.table_point is not None:
            out.append(Draw(f"world/hand/{side}/table_point", "Points3D",
                            {"positions": [msg.table_point], "radii": [0.012], "colors": [RAY]}))
        else:
            out.append(Draw(f"world/hand/{side}/table_point", "Clear", {"recursive": False}))
        self._target = msg.target_object
        self._target_dwelt = msg.dwelt
        self._candidates = {c.object_id: c.likelihood for c in msg.candidates}
        return out + self._draw_boxes()

    @on("scene/objects")
    def on_scene(self, msg: SceneObjects) -> list[Draw]:
        if self.config.objects == "sim":
            return []
        first = not self._scene_seen
        self._scene_seen = True
        if not (first or self._scene(msg.stamp, "scene")):
            return []
        boxes = {}
        for o in msg.objects:
            st = o.state
            extra = [f"open {st.open_fraction:.0%}" if st.open_fraction is not None else "",
                     "held" if st.held else "", "full" if st.full else "",
                     f"on {st.on_top_of}" if st.on_top_of else "", f"in {st.inside}" if st.inside else ""]
            label = " ".join([o.id] + [e for e in extra if e])
            boxes[o.id] = _Box(o.pose.position, tuple(s / 2 for s in o.size), o.pose.orientation, label)
        return self._set_boxes(boxes)

    @on("sim/state")
    def on_sim(self, msg: SimState) -> list[Draw]:
        if self.config.objects == "scene" or (self.config.objects == "auto" and self._scene_seen):
            return []
        if not self._scene(msg.stamp, "sim"):
            return []
        boxes = {}
        for b in msg.bodies:
            label = b.name + (f" open {b.open_fraction:.0%}" if b.open_fraction is not None else "")
            boxes[b.name] = _Box(b.pose.position, tuple(s / 2 for s in b.size), b.pose.orientation, label)
        return self._set_boxes(boxes)

    def _set_boxes(self, boxes: dict[str, _Box]) -> list[Draw]:
        gone = sorted(set(self._boxes) - set(boxes))
        self._boxes = boxes
        out = [Draw(f"world/objects/{oid}", "Clear", {"recursive": True}) for oid in gone]
        for oid in gone:
            self._object_looks.pop(oid, None)
        return out + self._draw_boxes(force=True)

    def colour_of(self, oid: str) -> tuple:
        if oid == self._target:
            return SELECTED if self._target_dwelt else TARGET
        if oid in self._selected:
            return SELECTED
        if oid in self._candidates:  # fade from the plain colour toward orange by likelihood
            w = max(0.3, min(1.0, float(self._candidates[oid])))
            return tuple(int(round(a + (b - a) * w)) for a, b in zip(OBJECT, CANDIDATE))
        return OBJECT

    def _draw_boxes(self, force: bool = False) -> list[Draw]:
        """Objects whose pose was refreshed (``force``: their transform) or whose look changed (highlight
        colour, label, size, geometry: their shapes). An object the simulator's geometry names is drawn
        as its geoms, in their own colours unless highlighted; any other as a box of its size."""
        out = []
        for oid, box in self._boxes.items():
            path = f"world/objects/{oid}"
            if force:
                out.append(transform(path, box.center, box.quat))
            colour = self.colour_of(oid)
            look = (colour, box.label, box.half)
            drawn_look, drawn_shapes = self._object_looks.get(oid, (None, set()))
            if drawn_look == look:
                continue
            own = oid in self._object_geoms and colour == OBJECT  # not highlighted: the simulator's own colours
            geoms = self._object_geoms.get(oid) or [Geom(shape="box", size=box.half)]
            shapes = {g.shape for g in geoms}
            out += [Draw(f"{path}/{shape}", "Clear", {"recursive": False}) for shape in sorted(drawn_shapes - shapes)]
            out += geom_draws(path, geoms, None if own else colour)
            self._object_looks[oid] = (look, shapes)
            out.append(Draw(f"{path}/label", "Points3D", {"positions": [(0.0, 0.0, box.half[2])], "radii": [0.002],
                                                          "colors": [colour], "labels": [box.label],
                                                          "show_labels": colour != OBJECT}))
        return out

    # ------------------------------------------------------------------ the simulator's geometry
    @on("sim/geometry")
    def on_geometry(self, msg: SimGeometry) -> list[Draw]:
        """The world's shapes: drawn when they first come or change (the simulator repeats them)."""
        if msg.bodies == self._geometry:
            return []
        first = self._geometry is None
        self._geometry = msg.bodies
        out = [] if first else [Draw("world/fixed", "Clear", {"recursive": True}),
                                Draw("world/robot/links", "Clear", {"recursive": True})]
        out.append(Draw("world/table", "Clear", {"recursive": False}, static=True))  # the placeholder (static)
        self._object_geoms = {}
        self._link_names = set()
        for body in msg.bodies:
            if body.frame == "object":
                self._object_geoms[body.name] = body.geoms
            elif body.frame == "link":
                self._link_names.add(body.name)
                out += geom_draws(f"world/robot/links/{body.name}", body.geoms)
            else:
                out.append(transform(f"world/fixed/{body.name}", body.pose.position, body.pose.orientation))
                out += geom_draws(f"world/fixed/{body.name}", body.geoms)
        # every object's shapes again, from the new geometry (what they were drawn as is kept: the
        # shapes an object no longer has are cleared)
        self._object_looks = {oid: (None, shapes) for oid, (_, shapes) in self._object_looks.items()}
        return out + self._draw_boxes()

    @on("sim/links")
    def on_links(self, msg: SimLinks) -> list[Draw]:
        """The arm: each link's geoms (sim/geometry) placed where the simulator has the link."""
        if not self._link_names or not self._links(msg.stamp):
            return []
        return [transform(f"world/robot/links/{name}", pose.position, pose.orientation)
                for name, pose in sorted(msg.poses.items()) if name in self._link_names]

    # ------------------------------------------------------------------ robot
    @on("robot/state")
    def on_robot(self, msg: RobotState) -> list[Draw]:
        if not self.robot_order.fresh(msg) or not self._robot(msg.stamp):
            return []  # (an older state that overtook the newest on the bus is not drawn)
        ee = msg.ee_pose
        R = quat_to_matrix(ee.orientation)
        label = f"ee {msg.mode}, gripper {msg.gripper_width * 1000:.0f} mm" + (f", holding {msg.holding}"
                                                                              if msg.holding else "")
        out = [Draw("world/robot/ee", "Points3D", {"positions": [ee.position], "radii": [0.012],
                                                   "colors": [ROBOT], "labels": [label]}),
               Draw("world/robot/ee_axes", "Arrows3D",
                    {"origins": [ee.position] * 3, "vectors": [tuple(R[:, i] * 0.08) for i in range(3)],
                     "radii": [0.003], "colors": list(AXES)})]
        return out

    # ------------------------------------------------------------------ language and plan
    @on("sentence")
    def on_sentence(self, msg: Sentence) -> list[Draw]:
        self._selected = ({o for s in msg.slots if s.kind == "object" for o in s.objects}
                          if msg.state in ("building", "complete") else set())
        lines = [f"## {msg.action or '(no action yet)'}  \u2014 {msg.state}",
                 f"episode {msg.episode_id}" + (f", gesture *{msg.gesture}*" if msg.gesture else "")
                 + f", complexity {msg.complexity}", ""]
        for s in msg.slots:
            if s.filled:
                lines.append(f"- [x] **{s.name}** ({s.kind}): {_fmt_value(s)}")
            else:
                lines.append(f"- [ ] **{s.name}** ({s.kind}): *{'optional' if s.optional else 'missing'}*")
        if msg.missing:
            lines += ["", "**missing:** " + ", ".join(msg.missing)]
        if msg.refusal:
            lines += ["", "**refused:** " + msg.refusal]
        return self._doc("sentence", "\n".join(lines)) + self._draw_boxes()

    @on("bt/status")
    def on_bt(self, msg: BtStatus) -> list[Draw]:
        lines = [f"## plan \u2014 {msg.state}" + (f" (intent {msg.intent_id})" if msg.intent_id else ""), ""]
        for i, step in enumerate(msg.plan):
            if msg.state == "succeeded" or i < msg.plan_index:
                mark = "\u2713"
            elif i == msg.plan_index and msg.state == "running":
                mark = "\u25b6"
            elif i == msg.plan_index and msg.state in ("failed", "refused", "cancelled"):
                mark = "\u2717"
            else:
                mark = "\u00b7"
            lines.append(f"{i + 1}. {mark} {'**' + step + '**' if mark == chr(0x25b6) else step}")
        if msg.active_node:
            lines += ["", f"active node: `{msg.active_node}`"]
        if msg.reason:
            lines += ["", f"**reason:** {msg.reason}"]
        if msg.tree:
            lines += ["", "```"] + [f"{'  ' * n.depth}{n.name} [{n.status}]" for n in msg.tree[:40]] + ["```"]
        return self._doc("plan", "\n".join(lines))

    @on("feedback")
    def on_feedback(self, msg: Feedback) -> list[Draw]:
        text = msg.text
        if msg.selected_object:
            text += f"  [selected: {msg.selected_object}]"
        if msg.missing:
            text += f"  [missing: {', '.join(msg.missing)}]"
        if msg.request:
            text += f"  [request: {msg.request}]"
        level = {"info": "INFO", "warning": "WARN", "error": "ERROR"}[msg.level]
        return [Draw("feedback", "TextLog", {"text": text, "level": level})]

    @on("intent")
    def on_intent(self, msg: Intent) -> list[Draw]:
        what = " ".join([msg.action] + msg.objects)
        if msg.target_location is not None:
            what += " at (" + ", ".join(f"{x:.2f}" for x in msg.target_location) + ")"
        if msg.params:
            what += " " + " ".join(f"{k}={v:.3g}" for k, v in sorted(msg.params.items()))
        return [Draw("intent", "TextLog", {"text": f"{msg.id}: {what} ({msg.confidence:.2f})", "level": "INFO"})]

    @on("calibration/prompt")
    def on_calibration(self, msg: CalibrationPrompt) -> list[Draw]:
        level = "ERROR" if msg.phase == "failed" else "INFO"
        return self._doc(CALIBRATION_PANEL, calibration_text(msg)) + [
            Draw("calibration/log", "TextLog", {"text": msg.text.strip(), "level": level})]

    def _doc(self, path: str, text: str) -> list[Draw]:
        if self._docs.get(path) == text:
            return []
        self._docs[path] = text
        return [_text(path, text)]

    # ------------------------------------------------------------------ live adapter
    def serve(self, bus_cfg, stop=None, ready=None) -> int:
        """Live: serve the web viewer, then run this node on the bus (runtime.service.run)."""
        import logging

        from runtime.service import run

        from .sink import RerunSink

        c = self.config
        self.sink = RerunSink(save=c.save, web=True, web_port=c.web_port, grpc_port=c.grpc_port,
                              bind=c.bind, memory_limit=c.memory_limit, timeline=c.timeline)
        logging.getLogger("gesturebot.viewer").info("viewer: open %s", self.sink.url)
        try:
            run(self, bus_cfg, stop=stop, ready=ready)
        finally:
            self.sink.close()
        return 0


NODE = Viewer
CONFIG = ViewerConfig
