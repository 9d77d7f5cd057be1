"""pose_source: semantics from geometry and configurable perception faults, fed by sim_robot's sim/state."""
from __future__ import annotations

import numpy as np
import pytest

from schemas.base import Pose
from schemas.scene import BodyState, SimState
from services.pose_source.node import PoseSourceConfig, PoseSourceNode, annotate
from services.sim_robot.harness import Client
from services.sim_robot.node import SimRobotConfig, SimRobotNode


def objects(scene_or_node, **cfg):
    node = SimRobotNode(SimRobotConfig(scene=scene_or_node)) if isinstance(scene_or_node, str) else scene_or_node
    msg = PoseSourceNode(PoseSourceConfig(**cfg)).perceive(node.sim_state())
    return {o.id: o for o in msg.objects}


def test_bowl_occupied_and_contents():
    objs = objects("occupied_bowl")
    assert objs["bowl"].state.occupied and objs["bowl"].state.contains == ["cube"]
    assert objs["cube"].state.inside == "bowl" and not objs["bowl"].state.full
    assert objs["can"].state.inside is None and not objs["can"].state.occupied


def test_beads_hidden_but_fill_the_mug():
    objs = objects("pour")
    assert set(objs) == {"mug", "bowl"}  # robot links and beads are not objects
    assert objs["mug"].state.occupied and objs["mug"].state.full
    assert not objs["bowl"].state.occupied


def test_grid9_positions_exact_without_faults():
    objs = objects("grid9")
    assert len(objs) == 9
    xy = sorted((round(o.pose.position[0], 3), round(o.pose.position[1], 3)) for o in objs.values())
    assert xy == sorted((x, y) for x in (0.35, 0.55, 0.75) for y in (-0.2, 0.0, 0.2))
    assert all(o.confidence == 1.0 and o.size[2] > 0 for o in objs.values())


def test_stack_drawer_and_held_semantics():
    node = SimRobotNode(SimRobotConfig(scene="stack"))
    c = Client(node)
    c.stack_on("cube_green", "cube_red")
    objs = objects(node)
    assert objs["cube_green"].state.on_top_of == "cube_red" and objs["cube_red"].state.below == ["cube_green"]
    c.pick("cube_blue")
    objs = objects(node)
    assert objs["cube_blue"].state.held and objs["cube_blue"].state.on_top_of is None

    node = SimRobotNode(SimRobotConfig(scene="drawer"))
    assert objects(node)["drawer"].state.open_fraction == pytest.approx(0.0, abs=1e-3)
    Client(node).open_drawer("drawer")
    assert objects(node)["drawer"].state.open_fraction > 0.9


def test_drawer_contents_by_footprint():
    tray = BodyState(name="drawer", kind="drawer", pose=Pose(position=(0.6, 0.2, 0.062)), size=(0.2, 0.26, 0.1),
                     open_fraction=0.0)
    box_in = BodyState(name="box", kind="potted_meat", pose=Pose(position=(0.62, 0.22, 0.06)), size=(0.097, 0.05, 0.082))
    box_out = BodyState(name="box2", kind="potted_meat", pose=Pose(position=(0.45, 0.2, 0.041)), size=(0.097, 0.05, 0.082))
    objs = {o.id: o for o in PoseSourceNode().perceive(SimState(step=1, bodies=[tray, box_in, box_out])).objects}
    assert objs["box"].state.inside == "drawer" and objs["drawer"].state.contains == ["box"]
    assert objs["box2"].state.inside is None and objs["drawer"].state.open_fraction == 0.0


def test_faults_jitter_miss_ghost_are_seeded():
    node = SimRobotNode(SimRobotConfig(scene="grid9"))
    cfg = PoseSourceConfig(seed=3, jitter_m=0.005, jitter_deg=2.0, miss_rate=0.2, ghost_rate=0.3, ghost_frames=3)

    def run():
        ps = PoseSourceNode(cfg)
        return [ps.perceive(node.sim_state()) for _ in range(200)]

    a, b = run(), run()
    assert [[(o.id, o.pose.position) for o in m.objects] for m in a] == \
           [[(o.id, o.pose.position) for o in m.objects] for m in b]  # deterministic for a seed
    real = [o for m in a for o in m.objects if not o.id.startswith("ghost")]
    ghosts = [o for m in a for o in m.objects if o.id.startswith("ghost")]
    assert 0.75 < len(real) / (200 * 9) < 0.85  # ~20 % missed
    assert ghosts and all(o.confidence < 0.7 for o in ghosts)
    g = objects(node)["g11"]
    errs = [np.linalg.norm(np.subtract(o.pose.position, g.pose.position)) for m in a for o in m.objects if o.id == "g11"]
    assert 0.003 < np.mean(errs) < 0.015


def test_rate_follows_sim_time():
    node = SimRobotNode(SimRobotConfig(scene="swap"))
    ps = PoseSourceNode(PoseSourceConfig(rate_hz=30.0))
    out = []
    for _ in range(100):  # 1 s of sim/state at 100 Hz
        for topic, msg in node.advance(0.01):
            if topic == "sim/state":
                out += ps.handle("sim/state", msg)
    assert 28 <= len(out) <= 31
    assert all(m.stamp == pytest.approx(m.stamp) for _, m in out)


def test_annotate_is_the_external_adapter_point():
    from schemas.scene import SceneObject

    dets = [SceneObject(id="b", kind="bowl", pose=Pose(position=(0.5, 0, 0.0275)), size=(0.16, 0.16, 0.055)),
            SceneObject(id="c1", kind="cube", pose=Pose(position=(0.5, 0.01, 0.033)), size=(0.05, 0.05, 0.05)),
            SceneObject(id="c2", kind="cube", pose=Pose(position=(0.45, -0.01, 0.033)), size=(0.05, 0.05, 0.05)),
            SceneObject(id="c3", kind="cube", pose=Pose(position=(0.51, 0.0, 0.083)), size=(0.05, 0.05, 0.05))]
    out = {o.id: o for o in annotate(dets)}
    assert out["c1"].state.inside == "b" and out["b"].state.contains == ["c1", "c2"]
    assert out["b"].state.full  # capacity 2
    assert out["c3"].state.inside is None and out["c3"].state.on_top_of == "c1"
