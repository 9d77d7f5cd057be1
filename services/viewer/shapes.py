"""The simulator's geoms (schemas.scene.Geom, in their body's frame) as Rerun archetype draws:
one archetype per shape kind under ``<path>/<kind>``, to be placed by a Transform3D at ``path``."""
from __future__ import annotations

import numpy as np

from runtime.geometry import quat_to_matrix
from schemas.scene import Geom

from .draw import Draw

ARCHETYPE = {"box": "Boxes3D", "sphere": "Ellipsoids3D", "cylinder": "Cylinders3D", "capsule": "Capsules3D"}


def rgba8(rgba) -> tuple:
    return tuple(int(round(max(0.0, min(1.0, float(c))) * 255)) for c in rgba)


def _shape_data(shape: str, geoms: list[Geom]) -> dict:
    centres = [g.pose.position for g in geoms]
    quats = [g.pose.orientation for g in geoms]
    if shape == "box":
        return {"centers": centres, "half_sizes": [g.size for g in geoms], "quaternions": quats}
    if shape == "sphere":
        return {"centers": centres, "half_sizes": [(g.size[0],) * 3 for g in geoms], "quaternions": quats}
    if shape == "cylinder":  # centred on its pose, along the local z axis, like MuJoCo's
        return {"centers": centres, "lengths": [2 * g.size[1] for g in geoms], "radii": [g.size[0] for g in geoms],
                "quaternions": quats}
    # Rerun's capsule runs from its translation along +z for ``length``; MuJoCo's is centred on its pose
    starts = [tuple(np.asarray(g.pose.position) - quat_to_matrix(g.pose.orientation)[:, 2] * g.size[1]) for g in geoms]
    return {"translations": starts, "lengths": [2 * g.size[1] for g in geoms], "radii": [g.size[0] for g in geoms],
            "quaternions": quats}


def geom_draws(path: str, geoms: list[Geom], colour=None) -> list[Draw]:
    """Draws of ``geoms`` under ``path`` (their own colours, or every one ``colour``)."""
    out = []
    for shape, kind in ARCHETYPE.items():
        group = [g for g in geoms if g.shape == shape]
        if group:
            data = _shape_data(shape, group)
            data["colors"] = [colour if colour is not None else rgba8(g.rgba) for g in group]
            data["fill_mode"] = "solid"
            out.append(Draw(f"{path}/{shape}", kind, data))
    return out


def transform(path: str, position, orientation) -> Draw:
    """Place the entity ``path`` (and the geoms under it) at a pose (position, quaternion x y z w)."""
    return Draw(path, "Transform3D", {"translation": position, "quaternion": orientation})
