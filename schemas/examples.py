"""One valid example of every message on the bus: the contract's tests, the fuzzers and the
hostile-input benchmark start from these."""
from __future__ import annotations

import schemas


def bone(a, b) -> schemas.Bone:
    return schemas.Bone(prev_joint=a, next_joint=b)


def sample_hand(side="right") -> schemas.Hand:
    fingers = [schemas.Finger(bones=[bone((i, j, 0.0), (i, j + 1, 0.0)) for j in range(4)]) for i in range(5)]
    return schemas.Hand(side=side, palm_position=(0.0, 0.2, 0.0), palm_normal=(0.0, -1.0, 0.0),
                        direction=(0.0, 0.0, -1.0), wrist=(0.0, 0.2, 0.08), fingers=fingers)


SAMPLES = {
    "hand/frame": schemas.HandFrame(seq=3, stamp=1.5, hands=[sample_hand("left"), sample_hand()]),
    "camera/image": schemas.CameraImage(frame_seq=3, stamp=1.5, width=4, height=3, data=b"\xff\xd8", hands=[
        schemas.ImageHand(side="right", landmarks=[(float(i), 2.0) for i in range(21)], score=0.9)]),
    "gesture/static": schemas.StaticGesture(frame_seq=3, hands=[schemas.HandGesture(
        side="right", label="point", confidence=0.9, probabilities={"point": 0.9, "none": 0.1})]),
    "gesture/dynamic": schemas.DynamicGesture(side="right", label="swipe_left", confidence=0.8,
                                              scores={"swipe_left": 0.8}, window_start=0.5),
    "scene/objects": schemas.SceneObjects(objects=[schemas.SceneObject(
        id="bowl", kind="bowl", pose=schemas.Pose(position=(0.5, 0.1, 0.0)), size=(0.16, 0.16, 0.06),
        state=schemas.ObjectState(contains=["cube1"], occupied=True))]),
    "deixis": schemas.Deixis(episode_id=1, side="right", ray_origin=(1, 0, 0.2), ray_direction=(-1, 0, 0),
                             candidates=[schemas.DeixisCandidate(object_id="mug", likelihood=0.7, angle_deg=3.0)]),
    "sentence": schemas.Sentence(episode_id=1, state="building", action="pick",
                                 slots=[schemas.Slot(name="object", kind="object")], missing=["object"]),
    "intent": schemas.Intent(id="ep1", action="put", objects=["can", "bowl"], params={"angle": 1.0}),
    "feedback": schemas.Feedback(text="point at the target", missing=["target"]),
    "bt/status": schemas.BtStatus(intent_id="ep1", state="running", plan=["pick can", "put can bowl"]),
    "robot/cmd": schemas.RobotCommand(id="c1", op=schemas.MoveTo(position=(0.5, 0.0, 0.3))),
    "robot/state": schemas.RobotState(q=[0.0] * 7, command=schemas.CommandStatus(id="c1", state="running")),
    "robot/teleop": schemas.RobotTeleop(seq=1, ee_target=(0.5, 0.0, 0.3), yaw=0.2),
    "robot/stop": schemas.StopRequest(station="viewer", reason="stop button"),
    "sim/state": schemas.SimState(step=10, bodies=[schemas.BodyState(
        name="can", kind="soup_can", pose=schemas.Pose(), size=(0.07, 0.07, 0.1))], joints={"drawer": 0.1}),
    "sim/geometry": schemas.SimGeometry(bodies=[
        schemas.BodyGeometry(name="link1", frame="link", geoms=[schemas.Geom(shape="capsule", size=(0.06, 0.1, 0.0))]),
        schemas.BodyGeometry(name="table", frame="fixed", pose=schemas.Pose(position=(0.4, 0.0, -0.025)),
                             geoms=[schemas.Geom(shape="box", size=(0.75, 0.8, 0.025), rgba=(0.5, 0.4, 0.3, 1.0))])]),
    "sim/links": schemas.SimLinks(step=10, poses={"link1": schemas.Pose(position=(0.0, 0.0, 0.333))}),
    "calibration/prompt": schemas.CalibrationPrompt(
        calibrating="swipes", phase="show", text="[3/11] swipe LEFT (1 of 2), within 3 s", label="swipe_left",
        say="swipe LEFT", take=3, takes=11, label_take=1, label_takes=2, seconds=3.0),
    "input_log": schemas.InputLog(service="intent_fuser", instance="a1", batch=0, start=schemas.NodeStart(
        node="services.intent_fuser.node:IntentFuser", config_type="services.intent_fuser.node:FuserConfig",
        config="{}", clock="sim", source=False, code_version="v1", data={"scenes/default.yaml": "ab12"}),
        steps=[schemas.Step(topic="hand/frame", digest="0123456789abcdef",
                            outputs=[schemas.Published(topic="deixis", digest="fedcba9876543210")])]),
}
