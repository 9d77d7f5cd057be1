"""The task scenarios, driven only through the robot command protocol (RobotCommand in, status out)
and verified by object poses read from the physics state. Three seeds each in the default suite (each
seed jitters the placements), more in the slow tier."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.sim_robot.harness import Client
from services.sim_robot.node import SimRobotConfig, SimRobotNode

SEEDS = [0, 1, 2]
SLOW_SEEDS = [pytest.param(s, marks=pytest.mark.slow) for s in (3, 4, 5, 6)]
ALL = SEEDS + SLOW_SEEDS


def world(scene: str, seed: int) -> tuple[SimRobotNode, Client]:
    node = SimRobotNode(SimRobotConfig(scene=scene, seed=seed))
    return node, Client(node)


def phys_pos(node: SimRobotNode, name: str) -> np.ndarray:
    """Ground truth straight from MuJoCo's data (not from the node's messages)."""
    return node.data.xpos[node.model.body(name).id].copy()


def phys_yaw(node: SimRobotNode, name: str) -> float:
    R = node.data.xmat[node.model.body(name).id].reshape(3, 3)
    return math.atan2(R[1, 0], R[0, 0])


def inside_bowl(node: SimRobotNode, name: str, bowl: str = "bowl") -> bool:
    p, b = phys_pos(node, name), phys_pos(node, bowl)
    return bool(np.linalg.norm(p[:2] - b[:2]) < 0.07 and p[2] < b[2] + 0.06)


@pytest.mark.parametrize("seed", ALL)
def test_pick_can_into_bowl(seed):
    node, c = world("bowl_can", seed)
    spam0 = phys_pos(node, "spam")
    c.put_in("can", "bowl")
    node.advance(1.0)
    assert inside_bowl(node, "can")
    assert np.linalg.norm(phys_pos(node, "spam") - spam0) < 0.01  # the distractor was not disturbed
    assert node.arm.held is None


@pytest.mark.parametrize("seed", ALL)
def test_drawer_open_put_box_close(seed):
    node, c = world("drawer", seed)
    c.open_drawer("drawer")
    assert c.body("drawer").open_fraction > 0.9
    c.put_in_drawer("spam", "drawer")
    c.close_drawer("drawer")
    node.advance(1.0)
    j = node.model.joint("drawer")
    assert node.data.qpos[j.qposadr[0]] < 0.01  # closed again
    tray, box = phys_pos(node, "drawer"), phys_pos(node, "spam")
    size = c.body("drawer").size
    assert abs(box[0] - tray[0]) < size[0] / 2 - 0.02 and abs(box[1] - tray[1]) < size[1] / 2 - 0.02
    assert tray[2] - size[2] / 2 < box[2] < tray[2] + size[2] / 2  # inside, carried in with the tray


@pytest.mark.parametrize("seed", ALL)
def test_pour_mug_over_bowl(seed):
    node, c = world("pour", seed)
    beads = [b.name for b in c.node.sim_state().bodies if b.kind == "bead"]
    assert len(beads) == 6
    c.pour("mug", "bowl")
    node.advance(1.0)
    landed = sum(inside_bowl(node, b) for b in beads)
    assert landed >= 5, f"only {landed} of {len(beads)} beads ended in the bowl"
    assert node.arm.held == "mug"


@pytest.mark.parametrize("seed", ALL)
def test_stack_three_cubes(seed):
    node, c = world("stack", seed)
    c.stack_on("cube_green", "cube_red")
    c.stack_on("cube_blue", "cube_green")
    node.advance(1.0)
    r, g, b = (phys_pos(node, n) for n in ("cube_red", "cube_green", "cube_blue"))
    assert abs(g[2] - 0.075) < 0.006 and abs(b[2] - 0.125) < 0.006
    assert np.linalg.norm(g[:2] - r[:2]) < 0.015 and np.linalg.norm(b[:2] - g[:2]) < 0.015


@pytest.mark.parametrize("seed", ALL)
def test_push_object_10cm(seed):
    node, c = world("stack", seed)
    p0 = phys_pos(node, "cube_red")
    c.push_by("cube_red", (1.0, 0.0, 0.0), 0.10)
    node.advance(0.5)
    moved = phys_pos(node, "cube_red") - p0
    assert abs(moved[0] - 0.10) < 0.015 and abs(moved[1]) < 0.015 and abs(moved[2]) < 0.005


@pytest.mark.parametrize("seed", ALL)
def test_rotate_held_object_180(seed):
    node, c = world("bowl_can", seed)
    y0, p0 = phys_yaw(node, "spam"), phys_pos(node, "spam")
    c.rotate_held("spam", math.pi)
    node.advance(0.5)
    turned = (phys_yaw(node, "spam") - y0) % (2 * math.pi)
    assert abs(turned - math.pi) < math.radians(8)
    assert np.linalg.norm(phys_pos(node, "spam")[:2] - p0[:2]) < 0.015


@pytest.mark.parametrize("seed", ALL)
def test_swap_two_objects(seed):
    node, c = world("swap", seed)
    can0, bowl0 = phys_pos(node, "can"), phys_pos(node, "bowl")
    c.swap("can", "bowl")
    node.advance(0.5)
    assert np.linalg.norm(phys_pos(node, "can")[:2] - bowl0[:2]) < 0.02
    assert np.linalg.norm(phys_pos(node, "bowl")[:2] - can0[:2]) < 0.02
