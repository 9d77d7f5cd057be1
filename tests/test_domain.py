"""The domain catalogue (data/domain.yaml): loaded once, validated, every bad entry named."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import msgspec
import pytest
import yaml

from runtime.codec import Rejected, decode, encode
from schemas.domain import DEFAULT_PATH, DomainError, domain, kinds_where, load_domain
from schemas.examples import SAMPLES
from schemas.keys import TOPICS

PROJECT = Path(__file__).resolve().parent.parent


def write_catalogue(tmp_path, edit) -> str:
    data = yaml.safe_load(DEFAULT_PATH.read_text())
    edit(data)
    path = tmp_path / "domain.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def test_the_shipped_catalogue_loads_once_with_its_properties():
    d = domain()
    assert d is domain()
    assert d.kind("bowl").container.capacity == 2 and d.kind("drawer").fixed
    assert d.kind("drawer").drawer.travel == pytest.approx(0.16)
    assert set(kinds_where(container=True)) == {"bowl", "mug", "cup", "drawer"}
    assert kinds_where(graspable=False) == ("bead",)
    assert d.static_gestures[:3] == ("grab", "pinch", "point") and "swipe_left" in d.dynamic_gestures
    assert d.swipe_directions["swipe_left"] == (-1.0, 0.0, 0.0)
    assert d.gesture_color("none") == (150, 150, 150) and d.gesture_color("stop") is None


def test_an_unknown_kind_or_property_is_named():
    with pytest.raises(DomainError, match="unknown object kind 'spoon'.*bowl"):
        domain().kind("spoon")
    with pytest.raises(DomainError, match="no property 'shiny'"):
        kinds_where(shiny=True)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["kinds"]["mug"]["container"].update(capacity=0), r"kinds\.mug: .*capacity"),
    (lambda d: d["kinds"]["cube"].update(mass="heavy"), r"kinds\.cube: .*mass"),
    (lambda d: d["kinds"]["bowl"].update(shape="tray"), r"kinds\.bowl: shape tray needs `drawer`"),
    (lambda d: d["kinds"]["cup"].pop("container"), r"kinds\.cup: shape vessel is hollow"),
    (lambda d: d["kinds"]["cube"].update(sparkle=True), r"kinds\.cube: .*unknown field `sparkle`"),
    (lambda d: d["gestures"]["dynamic"]["swipe_up"].pop("direction"), r"gestures\.dynamic\.swipe_up: .*direction"),
    (lambda d: d["gestures"]["static"].update(swipe_up={"color": [1, 2, 3]}), "swipe_up is both static and dynamic"),
    (lambda d: d["gestures"]["static"].update({"Bad Name": {"color": [1, 2, 3]}}), "Bad Name"),
])
def test_a_bad_entry_is_refused_naming_it(tmp_path, edit, message):
    with pytest.raises(DomainError, match=message):
        load_domain(write_catalogue(tmp_path, edit))


def test_a_bad_catalogue_stops_the_cli_before_anything_starts(tmp_path):
    run = run_with_catalogue(tmp_path, lambda d: d["kinds"]["mug"]["container"].update(capacity=0),
                             "import sys; from pipelines.cli import main; sys.exit(main(['ps']))")
    assert run.returncode == 2 and "gesturebot: domain catalogue" in run.stderr and "kinds.mug" in run.stderr
    assert "Traceback" not in run.stderr


def test_words_on_the_wire_come_from_the_catalogue():
    """A scene object of a kind the catalogue lacks, or a gesture it does not define, is refused."""
    scene = msgspec.to_builtins(SAMPLES["scene/objects"])
    scene["objects"][0]["kind"] = "spoon"
    with pytest.raises(Rejected, match="spoon"):
        decode(msgspec.msgpack.encode(scene), TOPICS["scene/objects"])
    static = msgspec.to_builtins(SAMPLES["gesture/static"])
    static["hands"][0]["label"] = "wave"
    with pytest.raises(Rejected, match="wave"):
        decode(msgspec.msgpack.encode(static), TOPICS["gesture/static"])
    dynamic = msgspec.to_builtins(SAMPLES["gesture/dynamic"])
    dynamic["label"] = "grab"  # a static gesture is no swipe
    with pytest.raises(Rejected, match="grab"):
        decode(msgspec.msgpack.encode(dynamic), TOPICS["gesture/dynamic"])
    assert decode(encode(SAMPLES["scene/objects"]), TOPICS["scene/objects"]) == SAMPLES["scene/objects"]


def run_with_catalogue(tmp_path, edit, code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter whose catalogue is the shipped one plus ``edit``."""
    env = dict(os.environ, GB_DOMAIN=write_catalogue(tmp_path, edit), MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-c", code], cwd=PROJECT, env=env, capture_output=True, text=True,
                          timeout=120)


JAR = {"size": [0.075, 0.075, 0.09], "mass": 0.2, "color": [0.5, 0.7, 0.9, 1], "shape": "vessel",
       "container": {"capacity": 1, "wall": 0.005, "floor": 0.008}, "grasp": {"yaw": "any"}}
NEW_KIND = """
import json, sys
from runtime.codec import decode, encode
from schemas import SceneObjects
from services.bt_executor.motions import MotionConfig, grasp_point
from services.bt_executor.world import World, WorldConfig
from services.pose_source.node import PoseSourceNode
from services.sim_robot.node import SimRobotConfig, SimRobotNode

out = {}
for backend in ("mujoco", "kinematic"):
    sim = SimRobotNode(SimRobotConfig(scene=sys.argv[1] if len(sys.argv) > 1 else %r, backend=backend))
    sim.advance(0.3)
    scene = decode(encode(PoseSourceNode().perceive(sim.sim_state())), SceneObjects)  # the codec takes a jar
    world = World(WorldConfig())
    for stamp in (0.0, 0.2):
        world.update_scene(SceneObjects(stamp=stamp, objects=scene.objects))
    jar = world.get("jar")
    out[backend] = {"kind": jar.kind, "full": jar.state.full, "contents": world.contents("jar"),
                    "spot": [round(v, 3) for v in world.spot_in("jar", 0.02)],
                    "grasp_yaw": grasp_point(jar, MotionConfig())[1]}
print(json.dumps(out))
"""


def test_a_new_object_kind_needs_only_its_catalogue_entry(tmp_path):
    """One entry more in the catalogue, nothing else edited: the simulator builds it (both backends),
    perception reasons about it as a container, the codec carries it and the executor's world
    knows its contents, where to put things in it and how to grasp it."""
    scene = tmp_path / "jar.yaml"
    scene.write_text(yaml.safe_dump({"name": "jar", "objects": [
        {"id": "jar", "kind": "jar", "xy": [0.5, 0.1], "jitter": False},
        {"id": "cube", "kind": "cube", "in": "jar"}]}))
    run = run_with_catalogue(tmp_path, lambda d: d["kinds"].update(jar=JAR), NEW_KIND % str(scene))
    assert run.returncode == 0, run.stderr[-3000:]
    seen = {"kind": "jar", "full": True, "contents": ["cube"], "spot": [0.5, 0.1], "grasp_yaw": 0.0}
    assert json.loads(run.stdout) == {"mujoco": seen, "kinematic": seen}
    # without the entry, the same scene is refused, naming the kind
    refused = subprocess.run([sys.executable, "-c", NEW_KIND % str(scene)], cwd=PROJECT, capture_output=True,
                             text=True, timeout=120)
    assert refused.returncode != 0 and "unknown object kind 'jar'" in refused.stderr


def test_a_new_gesture_needs_its_entry_and_a_way_to_perform_it(tmp_path):
    """A swipe is one entry (its direction): the simulated operator performs it and the codec carries
    it. A static gesture also needs a hand shape to be simulated: without one the hand model
    refuses to load, naming the gesture."""
    swipe = run_with_catalogue(tmp_path, lambda d: d["gestures"]["dynamic"].update(
        swipe_forward={"color": [9, 9, 9], "direction": [0, 0, -1]}), """
import numpy as np
from people.motion import Style, demo_trajectory
from people.script import parse_step
from runtime.codec import decode, encode
from schemas import DynamicGesture
step = parse_step("swipe forward")
_, pos, start, end = demo_trajectory(step.arg, np.random.default_rng(0), Style(), fps=60.0)
moved = pos[-1] - pos[0]
msg = DynamicGesture(side="right", label=step.arg, confidence=0.9, scores={step.arg: 0.9}, window_start=0.0)
print(step.arg, int(np.argmax(np.abs(moved))), moved[2] < 0, decode(encode(msg), DynamicGesture).label)
""")
    assert swipe.returncode == 0, swipe.stderr[-3000:]
    assert swipe.stdout.split() == ["swipe_forward", "2", "True", "swipe_forward"]
    static = run_with_catalogue(tmp_path, lambda d: d["gestures"]["static"].update(wave={"color": [9, 9, 9]}),
                                "import people.hand_model")
    assert static.returncode != 0 and "no hand shape for the catalogue's static gesture 'wave'" in static.stderr


@pytest.mark.parametrize("edit, message", [
    (lambda g: g["actions"]["put"]["slots"][1]["accepts"].append("spoon"),
     r"container: '?spoon'? (is )?no object kind of the domain catalogue"),
    (lambda g: g["gestures"]["pinch"][0]["when"].update(last_kind="spoon"), r"gestures\.pinch\.when\.last_kind: 'spoon'"),
    (lambda g: g["gestures"].update(wave=[{"action": "move"}]), r"gestures\.wave: no such gesture in the domain catalogue"),
])
def test_the_grammar_is_refused_when_it_names_a_kind_or_gesture_the_catalogue_lacks(tmp_path, edit, message):
    from runtime.config import ConfigError
    from services.intent_fuser.grammar import load_grammar

    grammar = yaml.safe_load((PROJECT / "data" / "gestures" / "grammar.yaml").read_text())
    edit(grammar)
    path = tmp_path / "grammar.yaml"
    path.write_text(yaml.safe_dump(grammar))
    with pytest.raises(ConfigError, match=message):
        load_grammar(path)
