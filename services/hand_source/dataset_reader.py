"""SFINGE3D DatasetV1 (Caputo, Giachetti et al., "SFINGE 3D", Computers & Graphics 2020) import.

Each row: 20 joints x (position x, y, z; quaternion x, y, z, w): palm, thumb A, B, tip, then
index, middle, ring, pinky A, B, C, tip; 20 fps.

What the files hold, measured (the dataset's README calls the positions millimetres): positions
are in **metres** in a left-handed, y-up Unity world (index phalanges 35/20/15 mm read as
0.035/0.020/0.015, hands at y ~ 2.3 m). We convert to Leap axes by negating z (x right, y up,
z toward the user), after which every instance is a right hand. The "palm" joint sits ~95 mm
from the index knuckle, i.e. at the wrist, so it is taken as the wrist and the palm centre is
placed as in the hand model (60 % of the way to the knuckles). Joint A of a finger is its MCP;
the metacarpals' carpal ends and the thumb CMC are completed by ``skeleton.complete``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from people.skeleton import complete

FPS = 20.0
CLASSES = {1: "one", 2: "two", 3: "three", 4: "four", 5: "OK", 6: "pinch", 7: "grab", 8: "expand",
           9: "tap", 10: "swipe_left", 11: "swipe_right", 12: "swipe_V", 13: "swipe_O"}


def read_raw(path: str | Path) -> np.ndarray:
    """(T, 20, 7) joints of one file."""
    rows = [[float(x) for x in line.strip().strip(";").split(";")[:140]]
            for line in Path(path).read_text().splitlines() if line.strip()]
    return np.asarray(rows, dtype=float).reshape(-1, 20, 7)


def to_skeleton(raw: np.ndarray, origin: np.ndarray | None = None):
    """Skeleton arrays (T frames) in Leap axes, metres. ``origin`` (3,) is subtracted from every
    position after the axis flip (None: keep the dataset's world coordinates)."""
    p = raw[:, :, :3] * np.array([1.0, 1.0, -1.0])
    if origin is not None:
        p = p - origin
    T = len(p)
    sign = np.ones(T)
    fingers = p[:, 4:].reshape(T, 4, 4, 3)   # index..pinky x (A, B, C, tip)
    J, palm, wrist, d, n = complete(p[:, 0], fingers[:, :, 0], fingers[:, :, 1], fingers[:, :, 2],
                                    fingers[:, :, 3], p[:, 1:4], sign)
    return J, palm, wrist, d, n, sign


def read(path: str | Path, center: tuple[float, float, float] | None = (0.0, 0.20, 0.0)):
    """Skeleton arrays of a file; with ``center``, shifted so its median palm sits there (a hand
    held 20 cm above a desk sensor), otherwise in the dataset's own world coordinates."""
    raw = read_raw(path)
    origin = None
    if center is not None:
        origin = np.median(raw[:, 0, :3] * np.array([1.0, 1.0, -1.0]), axis=0) - np.asarray(center)
    return to_skeleton(raw, origin)


def instances(root: str | Path, cls: int) -> list[Path]:
    """The 36 segmented instances of a Dictionary class, in numeric order."""
    folder = Path(root) / "Dictionary" / str(cls)
    return sorted(folder.glob("*.txt"), key=lambda q: int(q.stem))


def find_root(path: str | Path) -> Path:
    """The SFINGE3D folder under ``path`` (the shared data folder or the dataset itself)."""
    path = Path(path)
    for cand in (path, path / "sfinge3d"):
        if (cand / "Dictionary").is_dir():
            return cand
    raise FileNotFoundError(f"no SFINGE3D Dictionary/ under {path}")
