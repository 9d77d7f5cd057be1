"""MJCF generated in Python from a scene file (data/scenes/<name>.yaml): table, arm, objects, cameras.

A scene file lists objects by kind and placement; every kind is an entry of the domain catalogue
(data/domain.yaml: size, mass, colour, shape, container walls, drawer travel), built here from
primitive geoms by its shape (no downloaded model files).

Scene file (YAML)::

    name: bowl_can
    description: what the scene is for
    jitter: {xy: 0.01, yaw_deg: 8}       # per-seed placement noise (optional)
    objects:
      - {id: can, kind: soup_can, xy: [0.50, -0.15]}
      - {id: bowl, kind: bowl, xy: [0.55, 0.20]}
      - {id: cube1, kind: cube, in: bowl}            # placed inside a container
      - {id: cube2, kind: cube, on: cube1}           # stacked on another object
      - {id: mug, kind: mug, xy: [0.5, 0], contents: {kind: bead, count: 6}}
      - {id: drawer, kind: drawer, xy: [0.68, 0.25], open: 0.0}
      - {id: c, kind: cube, xy: [0.4, 0], yaw_deg: 30, color: [1, 0, 0, 1], jitter: false}

Every object body's frame is at the centre of its axis-aligned extents ``size`` (handles excluded).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import yaml

from schemas.domain import DomainError, Kind, domain

from . import panda




@dataclass
class Placed:
    id: str
    kind: str
    pos: np.ndarray
    yaw: float
    size: tuple[float, float, float]
    rgba: tuple
    extra: dict = field(default_factory=dict)


@dataclass
class Scene:
    """The built scene: MJCF text plus what the node needs to know about its objects."""

    name: str
    xml: str
    objects: list[Placed]
    drawers: list[str]
    description: str = ""
    robot_q: Optional[list[float]] = None

    def object(self, oid: str) -> Placed:
        return next(o for o in self.objects if o.id == oid)


def scenes_dir() -> Path:
    from runtime.service import data_dir

    return data_dir() / "scenes"


def scene_names() -> list[str]:
    return sorted(p.stem for p in scenes_dir().glob("*.yaml"))


def load_scene_file(name_or_path: str) -> dict:
    p = Path(name_or_path)
    if not p.suffix:
        p = scenes_dir() / f"{name_or_path}.yaml"
    if not p.is_file():
        raise ValueError(f"no scene {name_or_path!r}; known: {', '.join(scene_names())}")
    with open(p) as f:
        data = yaml.safe_load(f) or {}
    data.setdefault("name", p.stem)
    return data


def _f(v) -> str:
    return " ".join(f"{x:.6g}" for x in v)


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def _ring(r_out: float, h: float, z0: float, n: int, rgba, name: str, thick: float) -> list[str]:
    """A hollow cylinder wall of n boxes, bottom at z0 (body frame), height h."""
    out = []
    half_w = r_out * math.sin(math.pi / n) + 0.001
    rc = r_out - thick / 2
    for k in range(n):
        a = 2 * math.pi * k / n
        out.append(f'<geom name="{name}_wall{k}" type="box" size="{thick / 2:.4f} {half_w:.4f} {h / 2:.4f}" '
                   f'pos="{rc * math.cos(a):.5f} {rc * math.sin(a):.5f} {z0 + h / 2:.5f}" '
                   f'quat="{_f(_yaw_quat(a))}" rgba="{_f(rgba)}"/>')
    return out


def _object_geoms(p: Placed, kind: Kind) -> list[str]:
    """The geoms of a free object, by its kind's shape (a tray is built by ``_drawer_xml``)."""
    sx, sy, sz = p.size
    rgba = _f(p.rgba)
    friction = f' friction="{_f(kind.friction)}"' if kind.friction else ""
    if kind.shape == "cylinder":
        return [f'<geom name="{p.id}" type="cylinder" size="{sx / 2} {sz / 2}" rgba="{rgba}"{friction}/>']
    if kind.shape == "box":
        return [f'<geom name="{p.id}" type="box" size="{sx / 2} {sy / 2} {sz / 2}" rgba="{rgba}"{friction}/>']
    if kind.shape == "sphere":
        return [f'<geom name="{p.id}" type="sphere" size="{sx / 2}" rgba="{rgba}"{friction}/>']
    if kind.shape == "vessel":
        r, c = sx / 2, kind.container
        g = [f'<geom name="{p.id}_bottom" type="cylinder" size="{r} {c.floor / 2}" pos="0 0 {-sz / 2 + c.floor / 2}" '
             f'rgba="{rgba}"/>']
        g += _ring(r, sz - c.floor, -sz / 2 + c.floor, c.segments, p.rgba, p.id, c.wall)
        if kind.handle:
            g.append(f'<geom name="{p.id}_handle" type="box" size="0.006 0.015 0.025" pos="0 {r + 0.013} 0" '
                     f'rgba="{rgba}" contype="1" conaffinity="1"/>')
        return g
    raise ValueError(f"object {p.id!r}: a {kind.shape} is not a free body")


def _drawer_xml(p: Placed, kind: Kind, travel: float) -> tuple[str, str]:
    """(housing geoms in worldbody, tray body with its slide joint)."""
    sx, sy, sz = p.size
    x, y = p.pos[0], p.pos[1]
    lift, wall, standoff = kind.drawer.lift, kind.container.wall, kind.drawer.handle_standoff
    zc = lift + sz / 2
    gap, t = 0.005, 0.01
    hx0, hx1 = x - sx / 2 - 0.005, x + sx / 2 + gap + t  # housing front edge .. back wall
    hy = sy / 2 + gap + t
    top_z = lift + sz + 0.008
    wood = "0.45 0.33 0.22 1"
    housing = [
        f'<body name="{p.id}_housing" pos="0 0 0">',
        f'<geom name="{p.id}_h_floor" type="box" size="{(hx1 - hx0) / 2:.4f} {hy:.4f} {(lift - 0.002) / 2:.4f}" '
        f'pos="{(hx0 + hx1) / 2:.4f} {y:.4f} {(lift - 0.002) / 2:.4f}" rgba="{wood}"/>',
        f'<geom name="{p.id}_h_top" type="box" size="{(hx1 - hx0) / 2:.4f} {hy:.4f} {t / 2}" '
        f'pos="{(hx0 + hx1) / 2:.4f} {y:.4f} {top_z + t / 2:.4f}" rgba="{wood}"/>',
        f'<geom name="{p.id}_h_back" type="box" size="{t / 2} {hy:.4f} {(top_z + t) / 2:.4f}" '
        f'pos="{hx1 - t / 2:.4f} {y:.4f} {(top_z + t) / 2:.4f}" rgba="{wood}"/>',
    ]
    for side in (1, -1):
        housing.append(f'<geom name="{p.id}_h_side{"l" if side > 0 else "r"}" type="box" '
                       f'size="{(hx1 - hx0) / 2:.4f} {t / 2} {(top_z + t) / 2:.4f}" '
                       f'pos="{(hx0 + hx1) / 2:.4f} {y + side * (hy - t / 2):.4f} {(top_z + t) / 2:.4f}" rgba="{wood}"/>')
    housing.append("</body>")
    c = _f(p.rgba)
    tray = [f'<body name="{p.id}" pos="{x:.4f} {y:.4f} {zc:.4f}">',
            f'<joint name="{p.id}" type="slide" axis="-1 0 0" range="0 {travel}" damping="8" frictionloss="0.5" '
            f'ref="0"/>',
            f'<inertial pos="0 0 -0.02" mass="{kind.mass}" diaginertia="0.004 0.003 0.005"/>',
            f'<geom name="{p.id}_floor" type="box" size="{sx / 2} {sy / 2} {wall / 2}" pos="0 0 {-sz / 2 + wall / 2}" rgba="{c}"/>']
    wall_h = sz - wall
    wz = -sz / 2 + wall + wall_h / 2
    for name, size, pos in [
        ("front", (wall / 2, sy / 2, wall_h / 2), (-sx / 2 + wall / 2, 0, wz)),
        ("back", (wall / 2, sy / 2, wall_h / 2), (sx / 2 - wall / 2, 0, wz)),
        ("left", (sx / 2, wall / 2, wall_h / 2), (0, sy / 2 - wall / 2, wz)),
        ("right", (sx / 2, wall / 2, wall_h / 2), (0, -sy / 2 + wall / 2, wz)),
    ]:
        tray.append(f'<geom name="{p.id}_{name}" type="box" size="{_f(size)}" pos="{_f(pos)}" rgba="{c}"/>')
    hz = sz / 2 + kind.drawer.handle_drop
    hxc = -sx / 2 - standoff
    metal = "0.7 0.7 0.75 1"
    tray.append(f'<geom name="{p.id}_handle" type="box" size="0.006 0.05 0.006" pos="{hxc:.4f} 0 {hz:.4f}" '
                f'rgba="{metal}" friction="1.2 0.02 0.001"/>')
    for side in (1, -1):
        tray.append(f'<geom name="{p.id}_post{side}" type="box" size="{standoff / 2:.4f} 0.005 0.006" '
                    f'pos="{-sx / 2 - standoff / 2:.4f} {side * 0.045} {hz:.4f}" rgba="{metal}"/>')
    tray.append("</body>")
    return "\n".join(housing), "\n".join(tray)


def _camera(name: str, eye, target, fovy: float = 45) -> str:
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    x = np.cross(fwd, [0, 0, 1.0])
    if np.linalg.norm(x) < 1e-6:  # looking straight down: image up = +x
        x = np.cross(fwd, [1.0, 0, 0])
    x /= np.linalg.norm(x)
    y = np.cross(x, fwd)
    return f'<camera name="{name}" pos="{_f(eye)}" xyaxes="{_f(x)} {_f(y)}" fovy="{fovy}"/>'


CAMERAS = {
    "front": ((1.35, -1.0, 1.0), (0.35, 0.0, 0.2)),  # three-quarter view of arm and table
    "top": ((0.45, 0.0, 1.7), (0.45, 0.0, 0.0)),  # straight down, image up = +x (operator side)
    "operator": ((1.55, 0.0, 0.75), (0.3, 0.0, 0.2)),  # the operator's eyes, facing the robot
}


def place(data: dict, rng: np.random.Generator) -> list[Placed]:
    """Resolve kinds, sizes, positions (with per-seed jitter), containers and stacks."""
    jit = data.get("jitter") or {}
    jxy, jyaw = float(jit.get("xy", 0.0)), math.radians(float(jit.get("yaw_deg", 0.0)))
    placed: dict[str, Placed] = {}
    painted: dict[str, int] = {}  # objects of each kind given a palette colour so far
    for spec in data.get("objects", []):
        oid, kind = spec["id"], spec["kind"]
        try:
            k = domain().kind(kind)
        except DomainError as exc:
            raise ValueError(f"object {oid!r}: {exc}") from None
        size = tuple(float(s) for s in spec.get("size", k.size))
        if k.palette and "color" not in spec:
            rgba = k.palette[painted.get(kind, 0) % len(k.palette)]
            painted[kind] = painted.get(kind, 0) + 1
        else:
            rgba = tuple(spec.get("color", k.color))
        yaw = math.radians(float(spec.get("yaw_deg", 0.0)))
        noisy = spec.get("jitter", True) and not k.fixed
        dxy = rng.uniform(-jxy, jxy, 2) if noisy and jxy > 0 else np.zeros(2)
        dyaw = rng.uniform(-jyaw, jyaw) if noisy and jyaw > 0 else 0.0
        if "in" in spec or "on" in spec:
            base = placed[spec.get("in") or spec.get("on")]
            xy = np.array(spec.get("xy", base.pos[:2]), float)
            if "in" in spec:
                holder = domain().kind(base.kind).container
                floor = base.pos[2] - base.size[2] / 2 + (holder.floor if holder else 0.008)
                z = floor + size[2] / 2 + 0.002
            else:
                z = base.pos[2] + base.size[2] / 2 + size[2] / 2 + 0.001
            dxy *= 0.3
        else:
            xy = np.array(spec["xy"], float)
            z = float(spec.get("z", size[2] / 2 + (k.drawer.lift if k.drawer else 0.0)))
        p = Placed(oid, kind, np.array([xy[0] + dxy[0], xy[1] + dxy[1], z]), yaw + dyaw, size, rgba, dict(spec))
        placed[oid] = p
        contents = spec.get("contents")
        if contents:
            placed.update({b.id: b for b in _beads(p, contents, rng)})
    return list(placed.values())


def _beads(holder: Placed, spec: dict, rng: np.random.Generator) -> list[Placed]:
    """Small spheres stacked inside a mug/cup/bowl (the pour's contents)."""
    kind = spec.get("kind", "bead")
    size, color = domain().kind(kind).size, domain().kind(kind).color
    walls = domain().kind(holder.kind).container
    r = size[0] / 2
    n = int(spec.get("count", 6))
    inner = holder.size[0] / 2 - walls.wall - r - 0.002
    floor = holder.pos[2] - holder.size[2] / 2 + walls.floor
    out, per_layer = [], 4
    for i in range(n):
        layer, k = divmod(i, per_layer)
        a = 2 * math.pi * k / per_layer + layer * 0.7 + rng.uniform(-0.1, 0.1)
        rr = min(inner, 0.6 * inner)
        pos = holder.pos + np.array([rr * math.cos(a), rr * math.sin(a), 0.0])
        pos[2] = floor + r + 0.001 + layer * (2 * r + 0.002)
        out.append(Placed(f"{holder.id}_{kind}{i}", kind, pos, 0.0, size, color, {"in": holder.id}))
    return out


def build(scene: str | dict, seed: int = 0) -> Scene:
    """Build the MJCF of a scene (name, path, or already-loaded mapping) for ``seed``."""
    data = load_scene_file(scene) if isinstance(scene, str) else dict(scene)
    rng = np.random.default_rng(seed)
    objects = place(data, rng)
    bodies, housings, welds, drawers = [], [], [], []
    for p in objects:
        k = domain().kind(p.kind)
        if k.drawer is not None:
            h, tray = _drawer_xml(p, k, drawer_travel(p))
            housings.append(h)
            bodies.append(tray)
            drawers.append(p.id)
        else:
            bodies.append(f'<body name="{p.id}" pos="{_f(p.pos)}" quat="{_f(_yaw_quat(p.yaw))}">'
                          f'<freejoint name="{p.id}"/>'
                          f'<inertial pos="0 0 0" mass="{k.mass}" diaginertia="{_box_inertia(k.mass, p.size)}"/>'
                          + "".join(_object_geoms(p, k)) + "</body>")
        if k.graspable:
            welds.append(f'<weld name="grip_{p.id}" body1="hand" body2="{p.id}" active="false" '
                         f'solref="0.004 1" solimp="0.95 0.99 0.001"/>')
    cams = "\n".join(_camera(n, e, t) for n, (e, t) in CAMERAS.items())
    xml = f"""<mujoco model="gesturebot_{data['name']}">
<compiler angle="radian" autolimits="true"/>
<option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="1"/>
<size memory="64M"/>
<visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/>
  <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/></visual>
<default>
  <geom contype="1" conaffinity="1" friction="0.9 0.01 0.001" solref="0.004 1" condim="4"/>
  {panda.defaults_xml()}
</default>
<asset>
  <texture name="grid" type="2d" builtin="checker" rgb1="0.62 0.6 0.56" rgb2="0.56 0.54 0.5" width="256" height="256"/>
  <material name="table" texture="grid" texrepeat="8 8"/>
</asset>
<worldbody>
  <light pos="0.4 -0.3 1.8" dir="0 0.2 -1" diffuse="0.6 0.6 0.6"/>
  <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" rgba="0.3 0.3 0.32 1"/>
  <geom name="table" type="box" size="0.75 0.8 0.025" pos="0.4 0 -0.025" material="table"/>
  {cams}
  {panda.arm_xml()}
  {''.join(housings)}
  {''.join(bodies)}
</worldbody>
<equality>
  {''.join(welds)}
</equality>
<actuator>
  {panda.actuators_xml()}
</actuator>
</mujoco>"""
    return Scene(data["name"], xml, objects, drawers, data.get("description", ""), data.get("robot_q"))


def drawer_travel(p: Placed) -> float:
    """How far a drawer's tray slides: the scene's ``travel`` or its kind's."""
    return float(p.extra.get("travel", domain().kind(p.kind).drawer.travel))


def _box_inertia(m: float, size) -> str:
    x, y, z = size
    return _f((m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12))
