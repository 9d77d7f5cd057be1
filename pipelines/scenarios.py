"""Task scenarios as data (data/scenarios/*.yaml): a scene, what the simulated operator performs,
intents run beforehand to set the stage, and success checks on the simulator's ground truth.

    name: put_held_into_bowl
    complexity: 1                      # S_c: objects + parameters in the operator's sentence
    study: true                        # one of the user-study tasks (teleop vs gestures)
    scene: bowl_can
    setup: [{action: pick, objects: [can]}]
    operator: "pinch; point bowl"      # services/hand_source script
    success: [{inside: [can, bowl]}, {not_held: can}]
    timeout_s: 90                      # of simulated time
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import msgspec

from runtime.config import ConfigError, load_struct, read_yaml
from runtime.geometry import angle_between, quat_to_matrix
from runtime.service import data_dir
from schemas import BodyState, RobotState, SimState


class SetupIntent(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    action: str
    objects: list[str] = []
    params: dict[str, float] = {}
    side_grasp: bool = False


class Check(msgspec.Struct, kw_only=True, forbid_unknown_fields=True, omit_defaults=True):
    """One success condition; exactly one field set."""

    inside: Optional[tuple[str, str]] = None        # object, container
    on_top: Optional[tuple[str, str]] = None        # upper, lower
    held: Optional[str] = None
    not_held: Optional[str] = None
    open_at_least: Optional[tuple[str, float]] = None   # drawer, fraction
    closed: Optional[str] = None
    moved: Optional[tuple[str, float, float]] = None    # object, min, max distance (m)
    turned: Optional[tuple[str, float, float]] = None   # object, degrees, tolerance
    at_start_of: Optional[tuple[str, str]] = None       # object ends where the other began
    contents_in: Optional[tuple[str, str, float]] = None  # holder, container, min fraction
    ee_moved: Optional[tuple[float, float, float]] = None  # expected end-effector displacement (m)
    ee_toward: Optional[tuple[float, float, float, float]] = None  # direction x y z, at least this far (m)
    mode: Optional[str] = None  # the robot's mode at the end (idle, teleop ...)
    in_row: Optional[list[str]] = None                  # objects side by side on the table
    handed_over: Optional[tuple[str, float]] = None     # object, let go of over the user's palm and
    #   resting within this distance (m) of the palm's xy (a simulated hand is no body: it falls)


class Scenario(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    name: str
    scene: str
    operator: str
    success: list[Check]
    description: str = ""
    complexity: int = 0
    study: bool = False
    setup: list[SetupIntent] = []
    timeout_s: float = 90.0
    live: bool = False  # also run over live Zenoh with a process per service

    def __post_init__(self) -> None:
        for i, check in enumerate(self.success):
            if len(msgspec.structs.asdict(check)) - list(msgspec.structs.asdict(check).values()).count(None) != 1:
                raise ValueError(f"success[{i}]: set exactly one condition")


def scenarios_dir() -> Path:
    return data_dir() / "scenarios"


def scenario_names() -> list[str]:
    return sorted(p.stem for p in scenarios_dir().glob("*.yaml"))


def load_scenario(name_or_path: str) -> Scenario:
    path = Path(name_or_path)
    if not path.suffix:
        path = scenarios_dir() / f"{name_or_path}.yaml"
        if not path.exists():
            raise ConfigError(f"no scenario {name_or_path!r}; known: {', '.join(scenario_names())}")
    return load_struct(Scenario, read_yaml(path), f"scenario {path}")


# ---- success on the ground truth -------------------------------------------------------------
def _bodies(state: SimState) -> dict[str, BodyState]:
    return {b.name: b for b in state.bodies}


def inside_box(obj: BodyState, box: BodyState) -> bool:
    """The object's centre within the container's extents (a tall object stands out of a bowl)."""
    (x, y, z), (cx, cy, cz) = obj.pose.position, box.pose.position
    half = [s / 2 for s in box.size]
    return (abs(x - cx) <= half[0] and abs(y - cy) <= half[1]
            and cz - half[2] - 0.01 <= z <= cz + half[2] + 0.01)


def _on_top(upper: BodyState, lower: BodyState) -> bool:
    (x, y, z), (lx, ly, lz) = upper.pose.position, lower.pose.position
    resting = lz + lower.size[2] / 2 + upper.size[2] / 2
    return math.dist((x, y), (lx, ly)) <= 0.5 * max(lower.size[:2]) and abs(z - resting) <= 0.02


def _turn_deg(a: BodyState, b: BodyState) -> float:
    """Rotation (deg) of the body's x axis about the vertical between two states."""
    xa, xb = quat_to_matrix(a.pose.orientation)[:, 0], quat_to_matrix(b.pose.orientation)[:, 0]
    return math.degrees(angle_between(xa[:2].tolist() + [0.0], xb[:2].tolist() + [0.0]))


def evaluate(check: Check, start: SimState, end: SimState, robot_start: RobotState,
             robot_end: RobotState, palm_at_release: Optional[dict] = None) -> tuple[bool, str]:
    """(passed, what was measured) for one check between the first and last ground truth;
    ``palm_at_release``: object -> where the user's palm was (world, m) when the robot let go of it."""
    ee_start, ee_end = robot_start.ee_pose.position, robot_end.ee_pose.position
    s, e = _bodies(start), _bodies(end)

    def body(name: str) -> BodyState:
        if name not in e:
            raise KeyError(f"no body {name!r} in the simulation")
        return e[name]

    if check.inside:
        o, c = check.inside
        return inside_box(body(o), body(c)) and end.grasped != o, f"{o} at {fmt(body(o).pose.position)}"
    if check.on_top:
        u, lo = check.on_top
        return _on_top(body(u), body(lo)) and end.grasped != u, f"{u} at {fmt(body(u).pose.position)}"
    if check.held:
        return end.grasped == check.held, f"grasped {end.grasped}"
    if check.not_held:
        return end.grasped != check.not_held, f"grasped {end.grasped}"
    if check.open_at_least:
        d, frac = check.open_at_least
        value = body(d).open_fraction or 0.0
        return value >= frac, f"{d} {value:.0%} open"
    if check.closed:
        value = body(check.closed).open_fraction
        return value is not None and value <= 0.05, f"{check.closed} {value or 0:.0%} open"
    if check.moved:
        o, lo, hi = check.moved
        d = math.dist(s[o].pose.position[:2], body(o).pose.position[:2])
        return lo <= d <= hi, f"{o} moved {d:.3f} m"
    if check.turned:
        o, deg, tol = check.turned
        turn = _turn_deg(s[o], body(o))
        return abs(turn - deg) <= tol, f"{o} turned {turn:.0f} deg"
    if check.at_start_of:
        o, other = check.at_start_of
        d = math.dist(body(o).pose.position[:2], s[other].pose.position[:2])
        return d <= 0.05, f"{o} {d:.3f} m from where {other} was"
    if check.contents_in:
        holder, c, frac = check.contents_in
        beads = [b for n, b in e.items() if n.startswith(f"{holder}_")]
        n_in = sum(inside_box(b, body(c)) for b in beads)
        return bool(beads) and n_in >= frac * len(beads), f"{n_in}/{len(beads)} of {holder}'s contents in {c}"
    if check.ee_moved:
        d = [b - a for a, b in zip(ee_start, ee_end)]
        err = math.dist(d, check.ee_moved)
        return err <= 0.03, f"gripper moved {fmt(d)}"
    if check.ee_toward:
        *direction, least = check.ee_toward
        along = sum((b - a) * u for a, b, u in zip(ee_start, ee_end, direction))
        return along >= least, f"gripper moved {along:.3f} m that way"
    if check.mode:
        return robot_end.mode == check.mode, f"robot {robot_end.mode}"
    if check.in_row:
        pts = [body(o).pose.position for o in check.in_row]
        xs, ys = sorted(p[0] for p in pts), sorted(p[1] for p in pts)

        def spaced(v):
            return all(b - a >= 0.06 for a, b in zip(v, v[1:]))
        aligned = (ys[-1] - ys[0] <= 0.05 and spaced(xs)) or (xs[-1] - xs[0] <= 0.05 and spaced(ys))
        on_table = all(body(o).pose.position[2] <= body(o).size[2] / 2 + 0.02 for o in check.in_row)
        return aligned and on_table and end.grasped not in check.in_row, f"at {[fmt(p) for p in pts]}"
    if check.handed_over:
        o, within = check.handed_over
        palm = (palm_at_release or {}).get(o)
        if palm is None:
            return False, f"{o} was not let go of with a hand in view"
        d = math.dist(body(o).pose.position[:2], palm[:2])
        return d <= within and end.grasped != o, f"{o} rests {d:.3f} m from the palm at {fmt(palm)}"
    raise ValueError("empty check")


def fmt(v) -> str:
    return "(" + ", ".join(f"{x:.2f}" for x in v) + ")"
