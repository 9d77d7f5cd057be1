"""The viewer's unit of output: one thing to log, named by a Rerun archetype."""
from __future__ import annotations

from dataclasses import dataclass

KINDS = ("Boxes3D", "Ellipsoids3D", "Cylinders3D", "Capsules3D", "Transform3D", "LineStrips3D", "Points3D",
         "Arrows3D", "Scalars", "SeriesLines", "TextDocument", "TextLog", "EncodedImage", "LineStrips2D", "Points2D",
         "Clear")
CALIBRATION_PANEL = "calibration/prompt"   # drawn while a calibration runs; the sink brings it into the layout


@dataclass(frozen=True)
class Draw:
    """One thing to log: ``kind`` names a rerun archetype (or Clear), ``data`` its keyword args."""

    path: str
    kind: str
    data: dict
    static: bool = False
