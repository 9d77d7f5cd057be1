"""Viewer: the pure translation from bus messages to draw records, the Rerun sink, and an end-to-end
check that `gesturebot view` serves a web viewer that headless Chromium renders offline."""
from __future__ import annotations

import io
import math
import os
import subprocess
import sys
from pathlib import Path

import msgspec
import numpy as np
import pytest

from schemas import (Bone, BtNode, BtStatus, CalibrationPrompt, CameraImage, Deixis, DeixisCandidate, DynamicGesture,
                     Feedback, Finger, Hand, HandFrame, HandGesture, Intent, Pose, RobotState, SceneObject, SceneObjects,
                     Sentence, SimState, Slot, StaticGesture)
from schemas.camera import ImageHand
from schemas.scene import BodyState
from services.viewer.node import OBJECT, SELECTED, TARGET, Viewer, ViewerConfig
from services.viewer.shapes import rgba8

ROOT = Path(__file__).resolve().parent.parent
SENSOR = Pose(position=(1.05, 0.0, 0.0), orientation=(0.5, 0.5, 0.5, 0.5))
GRID = [(f"obj{i}", (x, y)) for i, (x, y) in enumerate((x, y) for x in (0.35, 0.55, 0.75) for y in (-0.2, 0.0, 0.2))]


def sensor_to_world(p):
    """Leap x = world +y, Leap y = world +z, Leap z = world +x; the sensor at (1.05, 0, 0)."""
    return np.array([1.05 + p[2], p[0], p[1]])


def make_hand(side="right", height=0.2, dx=0.0) -> Hand:
    """A flat hand over the sensor, fingers toward the robot (Leap -z), in the sensor frame."""
    fingers = []
    for i in range(5):
        x = dx + (i - 2) * 0.02
        joints = [(x, height, 0.02 - 0.025 * k) for k in range(5)]
        fingers.append(Finger(bones=[Bone(prev_joint=joints[k], next_joint=joints[k + 1]) for k in range(4)]))
    return Hand(side=side, palm_position=(dx, height, 0.0), palm_normal=(0.0, -1.0, 0.0), direction=(0.0, 0.0, -1.0),
                wrist=(dx, height, 0.06), fingers=fingers)


def scene(stamp=0.0) -> SceneObjects:
    return SceneObjects(stamp=stamp, objects=[SceneObject(id=oid, kind="cube", pose=Pose(position=(x, y, 0.03)),
                                                          size=(0.06, 0.06, 0.06)) for oid, (x, y) in GRID])


def deixis(stamp=0.1, target="obj4") -> Deixis:
    origin = (0.95, 0.0, 0.25)
    tp = (0.55, 0.0, 0.0)
    d = np.subtract(tp, origin)
    return Deixis(stamp=stamp, episode_id=1, side="right", ray_origin=origin,
                  ray_direction=tuple((d / np.linalg.norm(d)).tolist()), target_object=target, table_point=tp,
                  candidates=[DeixisCandidate(object_id=target, likelihood=0.8, angle_deg=2.0),
                              DeixisCandidate(object_id="obj3", likelihood=0.2, angle_deg=9.0)])


def sentence(stamp=0.2) -> Sentence:
    return Sentence(stamp=stamp, episode_id=1, state="building", action="put", gesture="grab",
                    slots=[Slot(name="object", kind="object", filled=True, value="obj1", objects=["obj1"]),
                           Slot(name="location", kind="location")], missing=["location"], complexity=2)


def by_path(draws):
    return {d.path: d for d in draws}


# ----------------------------------------------------------------------------- translation


def test_hand_frame_gives_five_finger_strips_in_world():
    v = Viewer()
    hand = make_hand()
    draws = by_path(v.draw("hand/frame", HandFrame(stamp=1.0, seq=1, hands=[hand], sensor_pose=SENSOR)))
    fingers = draws["world/hand/right/fingers"]
    assert fingers.kind == "LineStrips3D"
    strips = fingers.data["strips"]
    assert len(strips) == 5
    for strip, finger in zip(strips, hand.fingers):
        assert np.asarray(strip).shape == (5, 3)
        np.testing.assert_allclose(strip[0], sensor_to_world(finger.bones[0].prev_joint), atol=1e-9)
        np.testing.assert_allclose(strip[-1], sensor_to_world(finger.bones[3].next_joint), atol=1e-9)
        assert np.allclose(np.asarray(strip)[:, 2], 0.2)  # 0.2 m above the sensor = world z 0.2
    assert "world/table" in draws and draws["world/table"].static
    assert draws["world/sensor"].data["positions"] == [(1.05, 0.0, 0.0)]


def test_hand_drawing_is_throttled_by_stamp_and_cleared_when_the_hand_leaves():
    v = Viewer(ViewerConfig(hand_hz=30))
    drawn = 0
    for i in range(120):  # 1 s at 120 Hz
        out = v.draw("hand/frame", HandFrame(stamp=i / 120, seq=i, hands=[make_hand()], sensor_pose=SENSOR))
        drawn += any(d.path == "world/hand/right/fingers" for d in out)
    assert 28 <= drawn <= 31
    out = v.draw("hand/frame", HandFrame(stamp=1.5, seq=200, hands=[], sensor_pose=SENSOR))
    assert [(d.path, d.kind) for d in out] == [("world/hand/right", "Clear")]


def test_deixis_gives_a_ray_and_highlights_the_target():
    v = Viewer()
    v.draw("scene/objects", scene())
    draws = by_path(v.draw("deixis", deixis()))
    ray = draws["world/hand/right/ray"]
    assert ray.kind == "Arrows3D"
    assert ray.data["origins"] == [(0.95, 0.0, 0.25)]
    vec = np.asarray(ray.data["vectors"][0])
    # 0.8 m long, or shorter when it meets the table first (here after ~0.47 m)
    assert math.isclose(np.linalg.norm(vec), np.linalg.norm(np.subtract((0.55, 0, 0), (0.95, 0, 0.25))), rel_tol=1e-6)
    far = Viewer().draw("deixis", Deixis(stamp=0, episode_id=1, side="left", ray_origin=(1.0, 0, 0.3),
                                         ray_direction=(0.0, 0.0, 1.0)))
    assert math.isclose(np.linalg.norm(by_path(far)["world/hand/left/ray"].data["vectors"][0]), 0.8)
    assert vec[0] < 0 and vec[2] < 0  # toward the robot and down to the table
    assert draws["world/hand/right/table_point"].data["positions"] == [(0.55, 0.0, 0.0)]
    target = draws["world/objects/obj4/box"]
    assert target.kind == "Boxes3D" and tuple(target.data["colors"][0]) == TARGET
    assert "world/objects/obj3/box" in draws  # a candidate is tinted
    assert "world/objects/obj0/box" not in draws  # unchanged boxes are not re-sent
    # pointing elsewhere: the old target goes back to its plain colour
    draws = by_path(v.draw("deixis", deixis(0.2, target="obj7")))
    assert tuple(draws["world/objects/obj7/box"].data["colors"][0]) == TARGET
    assert tuple(draws["world/objects/obj4/box"].data["colors"][0]) != TARGET
    # pointed at long enough to count: shown as taken, so the user may move on
    draws = by_path(v.draw("deixis", msgspec.structs.replace(deixis(0.3, target="obj7"), dwelt=True)))
    assert tuple(draws["world/objects/obj7/box"].data["colors"][0]) == SELECTED
    assert draws["world/hand/right/ray"].data["labels"] == ["-> obj7 (counts)"]
    # no deixis for longer than ray_hold_s: the ray is cleared at the next hand frame
    out = v.draw("hand/frame", HandFrame(stamp=1.0, seq=1, hands=[make_hand()], sensor_pose=SENSOR))
    assert ("world/hand/right/ray", "Clear") in [(d.path, d.kind) for d in out]


def test_sim_state_gives_boxes_for_bodies_until_perception_speaks():
    v = Viewer()
    q = (0.0, 0.0, math.sin(0.3), math.cos(0.3))
    sim = SimState(stamp=0.0, step=1, bodies=[
        BodyState(name="mug", kind="mug", pose=Pose(position=(0.5, 0.1, 0.05), orientation=q), size=(0.08, 0.08, 0.1)),
        BodyState(name="drawer", kind="drawer", pose=Pose(position=(0.6, -0.3, 0.1)), size=(0.3, 0.2, 0.2),
                  open_fraction=0.5)])
    draws = by_path(v.draw("sim/state", sim))
    # no sim/geometry yet: each body a box of its size, placed by its body's transform
    place, mug = draws["world/objects/mug"], draws["world/objects/mug/box"]
    assert place.kind == "Transform3D" and place.data == {"translation": (0.5, 0.1, 0.05), "quaternion": q}
    assert mug.kind == "Boxes3D" and mug.data["centers"] == [(0.0, 0.0, 0.0)]
    np.testing.assert_allclose(mug.data["half_sizes"][0], (0.04, 0.04, 0.05))
    assert "open 50%" in draws["world/objects/drawer/label"].data["labels"][0]
    assert not v.draw("sim/state", SimState(stamp=0.01, step=2, bodies=sim.bodies))  # 10 Hz throttle
    v.draw("scene/objects", scene(0.2))
    assert not v.draw("sim/state", SimState(stamp=0.5, step=50, bodies=sim.bodies))
    # objects that vanish from the scene are cleared
    out = v.draw("scene/objects", SceneObjects(stamp=0.9, objects=scene().objects[1:]))
    assert ("world/objects/obj0", "Clear") in [(d.path, d.kind) for d in out]


def test_sentence_gives_text_with_filled_and_missing_slots_and_selects_objects():
    v = Viewer()
    v.draw("scene/objects", scene())
    draws = by_path(v.draw("sentence", sentence()))
    doc = draws["sentence"]
    assert doc.kind == "TextDocument" and doc.data["media_type"] == "text/markdown"
    text = doc.data["text"]
    assert "put" in text and "building" in text
    assert "[x] **object**" in text and "obj1" in text
    assert "[ ] **location**" in text and "*missing*" in text
    assert "**missing:** location" in text
    assert tuple(draws["world/objects/obj1/box"].data["colors"][0]) == SELECTED
    assert not v.draw("sentence", sentence(0.3))  # unchanged text is not re-sent


def test_a_refused_sentence_shows_its_refusal_not_as_missing_slots():
    v = Viewer()
    reason = "teleoperating: the hand drives the arm (thumbs up hands it back)"
    text = by_path(v.draw("sentence", Sentence(stamp=0.5, episode_id=2, state="rejected",
                                               refusal=reason)))["sentence"].data["text"]
    assert "rejected" in text and f"**refused:** {reason}" in text and "missing" not in text


def test_plan_marks_done_active_and_reason():
    v = Viewer()
    msg = BtStatus(stamp=1.0, intent_id="i1", state="running", active_node="MoveTo", plan_index=1,
                   plan=["open drawer", "pick mug", "place mug"],
                   tree=[BtNode(name="root", kind="Sequence", status="RUNNING", depth=0)])
    text = by_path(v.draw("bt/status", msg))["plan"].data["text"]
    assert "1. \u2713 open drawer" in text and "2. \u25b6 **pick mug**" in text and "3. \u00b7 place mug" in text
    assert "MoveTo" in text and "root [RUNNING]" in text
    failed = BtStatus(stamp=2.0, intent_id="i1", state="refused", reason="the bowl is full", plan=["pour"])
    text = by_path(v.draw("bt/status", failed))["plan"].data["text"]
    assert "\u2717 pour" in text and "the bowl is full" in text


def calibration_prompt(stamp, phase, take, text, label="swipe_left", say="swipe LEFT", profile=""):
    return CalibrationPrompt(stamp=stamp, calibrating="swipes", phase=phase, text=text, label=label, say=say,
                             take=take, takes=11, label_take=1, label_takes=2, seconds=3.0, profile=profile)


def test_a_calibration_prompt_is_drawn_big_with_its_progress_and_logged():
    v = Viewer()
    line = "[3/11] swipe LEFT (1 of 2), within 3 s"
    draws = by_path(v.draw("calibration/prompt", calibration_prompt(5.0, "show", 3, line)))
    doc, log = draws["calibration/prompt"], draws["calibration/log"]
    assert doc.kind == "TextDocument" and doc.data["media_type"] == "text/markdown"
    assert doc.data["text"].splitlines()[0] == "# \u25b6 swipe LEFT"            # what to do: the heading
    assert f"**{line}**" in doc.data["text"]                                     # the terminal's own line
    assert "### \u25a0\u25a0" + "\u25a1" * 9 + "  2 of 11 takes done" in doc.data["text"]
    assert log.kind == "TextLog" and log.data == {"text": line, "level": "INFO"}
    text = by_path(v.draw("calibration/prompt", calibration_prompt(8.0, "relax", 3, "    relax; next: swipe LEFT")))
    assert text["calibration/prompt"].data["text"].startswith("# relax\n\n**relax; next: swipe LEFT**")
    assert "3 of 11 takes done" in text["calibration/prompt"].data["text"]
    done = by_path(v.draw("calibration/prompt", calibration_prompt(
        40.0, "done", 11, "wrote me.json: 10 demonstrations", label=None, say="", profile="me.json")))
    assert done["calibration/prompt"].data["text"].startswith("# \u2713 calibration done")
    assert "profile: `me.json`" in done["calibration/prompt"].data["text"]
    assert "11 of 11 takes done" in done["calibration/prompt"].data["text"]
    failed = by_path(v.draw("calibration/prompt", calibration_prompt(
        41.0, "failed", 0, "the hand source stopped after 0 of 11 takes", label=None, say="")))
    assert failed["calibration/prompt"].data["text"].startswith("# \u2717 calibration failed")
    assert failed["calibration/log"].data["level"] == "ERROR"
    # a hostile count (no takes, more done than there are) still draws a bounded line
    odd = v.draw("calibration/prompt", msgspec.structs.replace(calibration_prompt(42.0, "relax", 10**6, "x"),
                                                               takes=10**6))
    assert len(by_path(odd)["calibration/prompt"].data["text"]) < 400


def test_gestures_feedback_intent_and_robot():
    v = Viewer()
    probs = {"point": 0.7, "grab": 0.1, "none": 0.2}
    draws = v.draw("gesture/static", StaticGesture(stamp=0.0, frame_seq=1, hands=[
        HandGesture(side="left", label="point", confidence=0.7, probabilities=probs)]))
    scal = {d.path: d.data["scalars"] for d in draws if d.kind == "Scalars"}
    assert {d.path for d in draws if d.kind == "SeriesLines" and d.static} == set(scal)
    assert scal == {"gestures/static/left/point": 0.7, "gestures/static/left/grab": 0.1,
                    "gestures/static/left/none": 0.2}
    assert not v.draw("gesture/dynamic", DynamicGesture(stamp=0.1, side="left", label="none", confidence=0.9,
                                                        scores={}, window_start=-0.9))
    dyn = v.draw("gesture/dynamic", DynamicGesture(stamp=0.2, side="left", label="swipe_left", confidence=0.9,
                                                   scores={}, window_start=-0.8))
    assert dyn[0].kind == "TextLog" and "swipe_left" in dyn[0].data["text"]
    fb = v.draw("feedback", Feedback(stamp=0.3, text="point at a place", level="warning", missing=["location"]))
    assert fb[0].data["level"] == "WARN" and "location" in fb[0].data["text"]
    it = v.draw("intent", Intent(stamp=0.4, id="i1", action="put", objects=["obj1"], target_location=(0.5, 0.1, 0.0)))
    assert "put obj1 at (0.50, 0.10, 0.00)" in it[0].data["text"]
    ready = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    draws = by_path(v.draw("robot/state", RobotState(stamp=0.5, q=ready, ee_pose=Pose(position=(0.31, 0.0, 0.49)),
                                                     gripper_width=0.04, holding="obj1")))
    assert draws["world/robot/ee"].data["positions"] == [(0.31, 0.0, 0.49)]
    assert "holding obj1" in draws["world/robot/ee"].data["labels"][0]
    assert len(draws["world/robot/ee_axes"].data["vectors"]) == 3
    assert not any(p.startswith("world/robot/links") for p in draws)  # the arm comes from the simulator


def test_camera_image_is_drawn_with_its_hands_bones_at_a_bounded_rate():
    v = Viewer(ViewerConfig(image_hz=10.0))
    hand = ImageHand(side="right", landmarks=[(float(i), float(2 * i)) for i in range(21)])
    image = lambda t, hands: CameraImage(stamp=t, frame_seq=0, width=4, height=3, data=b"\xff\xd8jpeg",  # noqa: E731
                                         hands=hands)
    d = by_path(v.draw("camera/image", image(0.0, [hand])))
    assert d["camera/image"].kind == "EncodedImage" and d["camera/image"].data["media_type"] == "image/jpeg"
    strips = d["camera/hands"].data["strips"]
    assert len(strips) == 6 and strips[1] == [(0.0, 0.0), (5.0, 10.0), (6.0, 12.0), (7.0, 14.0), (8.0, 16.0)]
    assert v.draw("camera/image", image(0.05, [hand])) == []             # 20 Hz in: every other one drawn
    assert by_path(v.draw("camera/image", image(0.1, [])))["camera/hands"].kind == "Clear"


@pytest.mark.parametrize("backend", ["mujoco", "kinematic"])
def test_the_arm_and_objects_are_drawn_from_the_simulators_geometry(backend):
    from services.sim_robot.node import SimRobotConfig, SimRobotNode

    sim = SimRobotNode(SimRobotConfig(backend=backend, snapshot=""))
    out = sim.tick(0.0) + sim.advance(0.05)
    geometry = next(m for t, m in out if t == "sim/geometry")
    links = [m for t, m in out if t == "sim/links"][-1]
    v = Viewer()
    draws = by_path(d for t, m in out for d in v.draw(t, m))
    bodies = {b.name: b for b in geometry.bodies}
    # every arm link: its geoms in its own frame, placed where the simulator has the link now
    for link in ("link0", "link4", "hand", "finger_left"):
        assert bodies[link].frame == "link"
        shapes = [d for p, d in draws.items() if p.startswith(f"world/robot/links/{link}/")]
        assert sum(len(d.data["colors"]) for d in shapes) == len(bodies[link].geoms)
        assert draws[f"world/robot/links/{link}"].data["translation"] == links.poses[link].position
    capsule = draws["world/robot/links/link4/capsule"]
    assert capsule.kind == "Capsules3D" and capsule.data["radii"] == [pytest.approx(0.055)]
    # the mug: its simulated cylinder bottom and wall boxes, in its own colours, at its pose
    mug = next(b for b in sim.sim_state().bodies if b.name == "mug")
    assert draws["world/objects/mug"].data["translation"] == pytest.approx(mug.pose.position, abs=1e-3)
    assert draws["world/objects/mug/cylinder"].kind == "Cylinders3D"
    # the can was a box of its size until the geometry came (sim/state first): now its cylinder only
    assert draws["world/objects/can/cylinder"].kind == "Cylinders3D" and draws["world/objects/can/box"].kind == "Clear"
    assert tuple(draws["world/objects/mug/box"].data["colors"][0]) == rgba8(bodies["mug"].geoms[1].rgba) != OBJECT
    assert draws["world/fixed/world/box"].data["half_sizes"] == [pytest.approx((0.75, 0.8, 0.025))]  # the table
    # the repeated geometry is not drawn again; pointing at the mug tints all of its geoms
    assert v.draw("sim/geometry", msgspec.structs.replace(geometry, stamp=2.0)) == []
    tinted = by_path(v.draw("deixis", deixis(0.2, target="mug")))
    assert {tuple(c) for c in tinted["world/objects/mug/box"].data["colors"]} == {TARGET}


def test_rerun_sink_writes_an_rrd(tmp_path):
    pytest.importorskip("rerun")
    from services.viewer.sink import RerunSink

    out = tmp_path / "s.rrd"
    sink = RerunSink(save=str(out))
    v = Viewer(sink=sink)
    for topic, msg in session():
        v.handle(topic, msg)
    sink.close()
    assert sink.logged > 100
    assert out.stat().st_size > 10_000


# ----------------------------------------------------------------------------- end to end


TARGET_OBJECT = "bowl"


def session(seconds=2.0):
    """A small scripted session in the simulated default scene (sim_robot's real outputs: its geometry,
    link poses, states): a right hand pointing at the bowl, gestures, sentence, plan."""
    from services.sim_robot.node import SimRobotConfig, SimRobotNode

    sim = SimRobotNode(SimRobotConfig(snapshot=""))
    yield from sim.tick(0.0)
    n = int(seconds * 60)
    for i in range(n):
        t = i / 60
        yield "hand/frame", HandFrame(stamp=t, seq=i, sensor_pose=SENSOR,
                                      hands=[make_hand("right", 0.2 + 0.03 * math.sin(t * 3), 0.05),
                                             make_hand("left", 0.25, -0.12)])
        p = 0.5 + 0.4 * math.sin(t * 2)
        yield "gesture/static", StaticGesture(stamp=t, frame_seq=i, hands=[HandGesture(
            side="right", label="point", confidence=p,
            probabilities={"point": p, "grab": (1 - p) * 0.6, "none": (1 - p) * 0.4})])
        if i % 6 == 0:
            yield from sim.advance_to(t)
        if i >= n // 2 and i % 3 == 0:
            yield "deixis", deixis(t, target=TARGET_OBJECT)
    t = seconds
    yield "camera/image", camera_image(t)
    yield "sentence", sentence(t)
    yield "feedback", Feedback(stamp=t, text="put obj1: point at where it should go", missing=["location"])
    yield "bt/status", BtStatus(stamp=t, intent_id="i0", state="running", plan=["open drawer", "pick obj1",
                                                                                   "place obj1"],
                                plan_index=1, active_node="pick obj1")


CAMERA_GREEN = (40, 200, 70)


def camera_image(stamp: float) -> CameraImage:
    """A 160x120 camera frame of one flat colour with a hand's landmarks on it."""
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (160, 120), CAMERA_GREEN).save(buf, format="JPEG")
    marks = [(20.0 + 5 * i, 100.0 - 4 * i) for i in range(21)]
    return CameraImage(stamp=stamp, frame_seq=0, width=160, height=120, data=buf.getvalue(),
                       hands=[ImageHand(side="right", landmarks=marks)])


def calibrating(takes_shown=3):
    """What a viewer hears while `gesturebot calibrate swipes --live operator` runs beside it: the
    prompts (the command's own DemoTakes, fed the simulated person's frames), up to the start of
    take ``takes_shown`` of 11 (k = 2, 3 others)."""
    from pipelines.training.demonstrations import DemoTakes, prompts
    from services.hand_source.node import HandSource, HandSourceConfig

    src = HandSource(HandSourceConfig(script="swipe left; swipe right", loop=True, rate_hz=60, drop_rate=0.0,
                                      start_delay_s=0.0))
    takes, t = DemoTakes(prompts(2, 3)), 0.0
    while t < 60.0:
        for _, frame in src.tick(t):
            prompt = takes.feed(frame)
            if prompt:
                yield "calibration/prompt", prompt
                if prompt.phase == "show" and prompt.take == takes_shown:
                    return
        t += 0.02


def write_recording(path: Path, messages=None) -> None:
    """An MCAP of ``messages`` ((topic, message) pairs; default: session())."""
    from runtime.codec import encode
    from services.recorder.node import McapSink

    sink = McapSink(path, "gb", {"namespace": "gb"})
    for topic, msg in messages or session():
        sink.put(f"gb/{topic}", encode(msg), int(1e9 + msg.stamp * 1e9))
    sink.close()


def colour_stats(png: bytes):
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    flat = img.reshape(-1, 3)
    _, counts = np.unique(flat[::7], axis=0, return_counts=True)
    near = lambda c, tol=40: int((np.abs(flat.astype(int) - np.array(c)).max(axis=1) < tol).sum())  # noqa: E731
    return {"distinct": len(counts), "dominant": float(counts.max() / counts.sum()),
            "std": float(img.std()), "target_px": near(TARGET), "hand_px": near((255, 120, 160)),
            "camera_px": near(CAMERA_GREEN, 25)}


def screenshot_of(tmp_path, messages, keep_as: str):
    """`gesturebot view` of a recording of ``messages`` in headless Chromium: (PNG, its stderr); the
    PNG is also written where the environment variable ``keep_as`` says (the docs' images)."""
    pytest.importorskip("rerun")
    pytest.importorskip("PIL")
    from services.viewer.browser import find_chromium
    from services.viewer.web import free_port

    if find_chromium() is None:
        pytest.skip("chromium is not installed (Debian: apt-get install chromium); the web viewer is untested")
    rec = tmp_path / "session.mcap"
    write_recording(rec, messages)
    shot = tmp_path / "viewer.png"
    cmd = [sys.executable, "-m", "pipelines.cli", "view", str(rec), "--web", "--port", str(free_port()),
           "--grpc-port", str(free_port()), "--bind", "127.0.0.1", "--screenshot", str(shot), "--wait", "60"]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=150,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr[-3000:]
    assert shot.exists(), r.stderr[-3000:]
    png = shot.read_bytes()
    if os.environ.get(keep_as):
        Path(os.environ[keep_as]).write_bytes(png)
    return png, r.stderr


def test_view_serves_a_web_viewer_that_chromium_renders(tmp_path):
    png, stderr = screenshot_of(tmp_path, session(), "GB_VIEWER_SHOT")
    stats = colour_stats(png)
    print("screenshot", stats, stderr.strip().splitlines()[-1])
    assert stats["distinct"] > 300, stats          # the viewer drew its UI and a scene, not a blank page
    assert stats["dominant"] < 0.9, stats           # no single colour covers the page (blank / loading screen)
    assert stats["std"] > 25, stats
    assert stats["target_px"] > 50, stats          # the highlighted target box is on screen (yellow)
    assert stats["hand_px"] > 20, stats            # and the right hand's skeleton (pink)
    assert stats["camera_px"] > 2000, stats        # and the camera panel's image (green)
    assert ", 0 to other hosts" in stderr, stderr[-2000:]  # offline: nothing fetched from the internet


@pytest.mark.slow  # a second headless Chromium session (25-60 s on 2 cores): the slow tier, run by CI
def test_a_calibration_in_chromium_shows_its_prompt_panel(tmp_path):
    from PIL import Image

    png, stderr = screenshot_of(tmp_path, calibrating(), "GB_VIEWER_CALIBRATION_SHOT")
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    h, w, _ = img.shape
    # the right column's middle row, below its title bar: the prompt's heading and progress marks
    # (dark on the light theme; ~2,300 px). Without the calibrating layout the row holds the empty
    # sentence and plan panels: 0 px
    panel = img[int(0.43 * h):int(0.62 * h), int(0.6 * w):].max(axis=2)
    text_px = int((panel < 60).sum())
    print("screenshot: calibration panel text px", text_px, stderr.strip().splitlines()[-1])
    assert text_px > 800, text_px
    assert ", 0 to other hosts" in stderr, stderr[-2000:]


def stop_service(proc: subprocess.Popen, grace: float = 20.0) -> str:
    """SIGTERM (the service closes its sink and the .rrd), SIGKILL after ``grace``; its stderr."""
    import signal

    proc.send_signal(signal.SIGTERM)
    try:
        return proc.communicate(timeout=grace)[1]
    except subprocess.TimeoutExpired:
        proc.kill()
    return "killed after SIGTERM grace: " + proc.communicate()[1]


def test_live_viewer_service_draws_the_bus_and_serves_the_offline_page(tmp_path, bus_config):
    pytest.importorskip("rerun")
    import time
    import urllib.request

    from runtime.bus import Bus
    from runtime.codec import encode
    from services.viewer.web import free_port

    web, grpc, rrd = free_port(), free_port(), tmp_path / "live.rrd"
    env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port), PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "pipelines.cli", "service", "viewer", "--set", f"web_port={web}",
                             "--set", f"grpc_port={grpc}", "--set", "bind=127.0.0.1", "--set", f"save={rrd}"],
                            env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        with Bus(bus_config) as bus:
            deadline = time.monotonic() + 30
            while "viewer" not in bus.alive(timeout=0.5) and time.monotonic() < deadline:
                assert proc.poll() is None, proc.stderr.read()[-3000:]
                time.sleep(0.05)
            topics = sorted({t for t, _ in session(0.5)})
            assert bus.wait_matched(topics, 10), "viewer never subscribed"
            sent = 0
            for topic, msg in session(0.5):
                bus.put(topic, encode(msg))
                sent += 1
            deadline = time.monotonic() + 10
            stats = {}
            while time.monotonic() < deadline:
                stats = bus.query_stats("viewer") or {}
                if sum(stats.get("received", {}).values()) >= sent:
                    break
                time.sleep(0.1)
        assert sum(stats["received"].values()) == sent and not stats["rejected"] and not stats["errors"], stats
        # the page: a bare URL redirects to the viewer connected to this host's data server ...
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as r:
            page, final = r.read().decode(), r.geturl()
        assert f"url=rerun%2Bhttp://127.0.0.1:{grpc}/proxy" in final
        # ... served without external links and with the offline guard in front of the viewer
        assert "fonts.googleapis.com" not in page and "gesturebot viewer is offline" in page
        assert "re_viewer.js" in page
    finally:
        err = stop_service(proc)
    assert proc.returncode == 0, err[-3000:]
    assert rrd.stat().st_size > 5_000


def test_a_backlog_is_drawn_from_its_newest_frames_and_every_event():
    from collections import Counter

    from runtime.inbox import Inbox

    inbox = Inbox(Viewer())
    dropped: Counter = Counter()
    inbox.on_coalesce = lambda topic: dropped.update([topic])
    for item in [("hand/frame", b"1"), ("intent", b"a"), ("hand/frame", b"2"), ("sentence", b"s"),
                 ("robot/state", b"r1"), ("hand/frame", b"3"), ("intent", b"b"), ("robot/state", b"r2")]:
        inbox.put(*item)
    kept = []
    while (item := inbox.get(timeout=0.0)) is not None:
        kept.append(item[:2])
    assert kept == [("intent", b"a"), ("sentence", b"s"), ("hand/frame", b"3"), ("intent", b"b"),
                    ("robot/state", b"r2")]
    assert dropped == {"hand/frame": 2, "robot/state": 1}
    assert Viewer(ViewerConfig(keep_up=False)).coalesce_topics == frozenset()
