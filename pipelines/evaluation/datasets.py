"""Real-hand evaluation sets built from ../shared/data (never copied into the project).

Static (toolbox leap57 layout, labels 0..7 = grab, pinch, point, two, three, four, five, thumbsup)
from SFINGE3D's segmented Dictionary, held-pose frames only:

  SFINGE3D class   -> ours      frames used (fraction of the instance)   why
  1 one            -> thumbsup  25..75 %   "one" is thumb-only (thumb out, rest curled)
  2 two            -> two       25..75 %   index + middle
  3 three          -> three     25..75 %   thumb + index + middle
  4 four           -> four      25..75 %   index..pinky, thumb folded
  5 OK             -> pinch     40..75 %   thumb-index ring, other three extended = our pinch
  7 grab           -> grab      45..75 %   performed open -> fist -> open; the fist is mid-way
  8 expand         -> five      55..80 %   fist -> open hand; the open hand is at the end
  9 tap            -> point     25..75 %   an index tap: index extended, the rest curled
  12 swipe_V, 13 swipe_O -> point 25..75 %  drawn in the air with a pointing hand
  not used: 6 pinch (thumb and index meet with the other fingers curled: no class of ours),
  10, 11 swipe left/right (an open, moving hand, not a held shape).
Within each window only *held* frames count: no fingertip moves faster than 0.15 m/s relative to
the hand's own frame (``held_frames``), so the tap itself and the transitions are left out.

SHREC'17 training subjects (depth camera, 20 people; shrec17_train/), a second sensor for one
class: open hands. Every motion performed with the whole hand except grab, pinch, expand and the
rotations (tap, the swipes, drawn X / V / +, shake) is made with an open hand -> five, its held
frames only (same rule, 0.15 m/s). The one-finger variants are not used: their thumb reads as
extended (an L, none of our shapes) and the curled fingers as half open, so no label fits them.
Groups = subject ids (``shrec_static``).

Dynamic (trajectories .npz: palm (concatenated positions, m, Leap axes), offsets, labels, fps, and
``tip``, the index fingertip, where the sensor gives one; in memory a trajectory is (T, 3) palm or
(T, 2, 3) palm and index tip, pipelines/evaluation/dynamic.py ``points``):
  GestureMidAir: left-swipe / right-swipe -> swipe_left / swipe_right, the other 24 classes are
  non-swipe motions; the index fingertip stands in for the palm; mm -> m; resampled to 60 Hz from
  its timestamps.
  SFINGE3D: 10 swipe_left / 11 swipe_right; negatives 6 pinch, 7 grab, 8 expand, 9 tap,
  12 swipe_V, 13 swipe_O (the palm joint, i.e. the wrist, as palm; the index tip), 20 fps.

  SHREC'17 (training subjects only, depth camera): SwipeLeft/Right/Up/Down -> swipe_*; the
  other ten classes are non-swipe motions, the drawn X, V and + named drawn_x, drawn_v, drawn_plus
  (DRAWN_SHAPES); the palm joint and the index tip, 30 fps.

Protocol (docs/gestures.md): leave-subjects-out cross-validation over everything learned from
(SHREC'17's 20 training subjects, GestureMidAir's 14 users, SFINGE3D Dictionary instances 1-18;
plus generated hands); SFINGE3D instances 19-36 and its Sequences are evaluated once, at the end.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from schemas.gesture import STATIC_GESTURES
from services.hand_source import dataset_reader as sfinge3d
from people.skeleton import complete
from services.static_classifier import features as F

SFINGE_STATIC = {  # sfinge class -> (our label, start fraction, end fraction)
    1: ("thumbsup", 0.25, 0.75), 2: ("two", 0.25, 0.75), 3: ("three", 0.25, 0.75), 4: ("four", 0.25, 0.75),
    5: ("pinch", 0.40, 0.75), 7: ("grab", 0.45, 0.75), 8: ("five", 0.55, 0.80), 9: ("point", 0.25, 0.75),
    12: ("point", 0.25, 0.75), 13: ("point", 0.25, 0.75),
}
HELD_SPEED = 0.15  # m/s: fastest fingertip relative to the hand frame, for a frame to count as held


def held_frames(J: np.ndarray, wrist: np.ndarray, sign: np.ndarray, fps: float, max_speed: float = HELD_SPEED):
    """Frames whose hand shape is still: every fingertip, in the hand's own frame, moves slower
    than ``max_speed`` into and out of the frame (the hand itself may move)."""
    origin, t, d, n, _ = F.hand_frame(J, wrist, sign)
    loc = np.einsum("nij,nfj->nfi", np.stack([t, d, n], 1), J[:, :, 4] - origin[:, None])
    v = np.zeros(len(J))
    v[1:] = np.linalg.norm(np.diff(loc, axis=0), axis=-1).max(axis=1) * fps
    v[0] = v[1] if len(v) > 1 else 0.0
    return np.maximum(v, np.r_[v[1:], v[-1]]) < max_speed


def sfinge_static(data: str | Path, layout: str = "leap57", mapping=SFINGE_STATIC, held_only: bool = True):
    """(X, y, groups): held-pose frames of SFINGE3D in ``layout``; groups = instance number
    (1..36, the closest thing to a subject id the dataset gives)."""
    root = sfinge3d.find_root(data)
    Xs, ys, gs = [], [], []
    for cls, (label, a, b) in mapping.items():
        for path in sfinge3d.instances(root, cls):
            J, palm, wrist, d, n, sign = sfinge3d.read(path)
            T = len(J)
            sl = np.zeros(T, bool)
            sl[int(round(a * T)):max(int(round(b * T)), int(round(a * T)) + 1)] = True
            if held_only:
                sl &= held_frames(J, wrist, sign, sfinge3d.FPS)
            Xs.append(F.compute(layout, J[sl], palm[sl], wrist[sl], d[sl], n[sl], sign[sl]))
            ys.append(np.full(len(Xs[-1]), STATIC_GESTURES.index(label)))
            gs.append(np.full(len(Xs[-1]), int(path.stem)))
    return np.concatenate(Xs), np.concatenate(ys), np.concatenate(gs)


def write_leap57(path: str | Path, X: np.ndarray, y: np.ndarray, **extra) -> Path:
    path = Path(path)
    np.savez_compressed(path, X=X.astype(np.float32), y=y.astype(np.int64), **extra)
    return path


SHREC_OPEN_HAND = {2: "tap", 7: "swipe right", 8: "swipe left", 9: "swipe up", 10: "swipe down",
                   11: "swipe X", 12: "swipe V", 13: "swipe +", 14: "shake"}   # class id -> motion
SHREC_WHOLE_HAND = 2


def shrec_skeleton(frames: np.ndarray):
    """Skeleton arrays of SHREC'17 frames (T, 22, 3): 0 wrist, 1 palm, 2-5 thumb base..tip, then
    index, middle, ring, pinky base..tip (metres; x right, y up, z toward the user, as a Leap)."""
    p = np.asarray(frames, dtype=float)
    T = len(p)
    sign = np.ones(T)                      # right hands
    fingers = p[:, 6:].reshape(T, 4, 4, 3)
    J, palm, wrist, d, n = complete(p[:, 0], fingers[:, :, 0], fingers[:, :, 1], fingers[:, :, 2],
                                    fingers[:, :, 3], p[:, 3:6], sign, thumb_cmc=p[:, 2])
    return J, palm, wrist, d, n, sign


def shrec17_file(data: str | Path) -> Path:
    """SHREC'17's training split under ``data`` (../shared/data, or its shrec17_train folder)."""
    root = Path(data)
    return root / "shrec17_train" / "shrec17_train.npz" if (root / "shrec17_train").is_dir() else root / "shrec17_train.npz"


def shrec_static(data: str | Path, layout: str = "leap57", by_recording: bool = False):
    """(X, y, groups): held open-hand frames (five) of SHREC'17's whole-hand motions in ``layout``;
    groups = subject id, or with ``by_recording`` subject * 10000 + trial * 100 + gesture (one
    recording, trials in the order they were made)."""
    path = shrec17_file(data)
    with np.load(path, allow_pickle=False) as z:
        frames, off, gesture, finger, subject, trial = (z[k] for k in ("frames", "offsets", "gesture", "finger",
                                                                         "subject", "essai"))
        fps = float(z["fps"])
    Xs, gs = [], []
    for i in np.flatnonzero(np.isin(gesture, list(SHREC_OPEN_HAND)) & (finger == SHREC_WHOLE_HAND)):
        J, palm, wrist, d, n, sign = shrec_skeleton(frames[off[i]:off[i + 1]])
        held = held_frames(J, wrist, sign, fps)
        Xs.append(F.compute(layout, J[held], palm[held], wrist[held], d[held], n[held], sign[held]))
        group = int(subject[i]) * 10000 + int(trial[i]) * 100 + int(gesture[i]) if by_recording else int(subject[i])
        gs.append(np.full(int(held.sum()), group))
    X = np.concatenate(Xs)
    return X, np.full(len(X), STATIC_GESTURES.index("five")), np.concatenate(gs)


# ----------------------------------------------------------------------------- dynamic

def _gma_read(path: Path, fps: float = 60.0) -> np.ndarray:
    a = np.loadtxt(path, ndmin=2)
    t = (a[:, 3] - a[0, 3]) / 1000.0
    keep = np.concatenate([[True], np.diff(t) > 0])
    a, t = a[keep], t[keep]
    tq = np.arange(0.0, t[-1] + 1e-9, 1.0 / fps)
    return np.stack([np.interp(tq, t, a[:, k]) for k in range(3)], axis=1) / 1000.0


def gesturemidair_trajectories(data: str | Path, users: list[str] | None = None, fps: float = 60.0):
    """(trajectories, labels, users) of GestureMidAir (all users unless ``users``)."""
    root = Path(data)
    root = root / "gesturemidair" if (root / "gesturemidair").is_dir() else root
    names = {"left-swipe": "swipe_left", "right-swipe": "swipe_right"}
    trajs, labels, who = [], [], []
    for user_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        if users is not None and user_dir.name not in users:
            continue
        for f in sorted(user_dir.glob("*.csv")):
            if f.name.startswith("."):
                continue
            trajs.append(_gma_read(f, fps))
            labels.append(names.get(f.stem, f.stem))
            who.append(user_dir.name)
    return trajs, labels, who


SFINGE_POINTS = [0, 7]      # the palm joint (at the wrist) and the index tip
SFINGE_DYNAMIC = {10: "swipe_left", 11: "swipe_right", 6: "pinch", 7: "grab", 8: "expand", 9: "tap",
                  12: "swipe_V", 13: "swipe_O"}


def sfinge_trajectories(data: str | Path):
    """(trajectories, labels, instance ids) of SFINGE3D motions: (T, 2, 3) palm (wrist) joint and
    index tip, m, 20 fps."""
    root = sfinge3d.find_root(data)
    trajs, labels, who = [], [], []
    for cls, label in SFINGE_DYNAMIC.items():
        for path in sfinge3d.instances(root, cls):
            raw = sfinge3d.read_raw(path)
            trajs.append(raw[:, SFINGE_POINTS, :3] * np.array([1.0, 1.0, -1.0]))
            labels.append(label)
            who.append(path.stem)
    return trajs, labels, who


SHREC_NAMES = {"SwipeRight": "swipe_right", "SwipeLeft": "swipe_left", "SwipeUp": "swipe_up", "SwipeDown": "swipe_down",
               "SwipeX": "drawn_x", "SwipeV": "drawn_v", "SwipePlus": "drawn_plus", "RotCW": "rotation_cw",
               "RotCCW": "rotation_ccw"}
SHREC_POINTS = [1, 9]       # palm, index tip
# Shapes drawn with swipe-like strokes (SHREC'17 X, V, +; GestureMidAir x, v; SFINGE3D V): their
# false activations are reported apart from those on the other motions.
DRAWN_SHAPES = ("drawn_x", "drawn_v", "drawn_plus", "x", "v", "swipe_V")


def shrec17_trajectories(data: str | Path):
    """(trajectories, labels, subjects, trials) of the SHREC'17 training subjects: (T, 2, 3) the
    palm joint and the index tip (m; the depth camera's axes match the Leap's: x the user's right,
    y up, z toward the user),
    30 fps; subjects as "s<n>", trials ordered (trial number, then one finger before whole hand)."""
    path = shrec17_file(data)
    with np.load(path, allow_pickle=False) as z:
        frames, off = z["frames"], z["offsets"]
        names = [str(c) for c in z["class_names"]]
        gesture, subject, trial, finger = z["gesture"], z["subject"], z["essai"], z["finger"]
    labels = [SHREC_NAMES.get(names[g - 1], names[g - 1].lower()) for g in gesture]
    trajs = [frames[off[i]:off[i + 1], SHREC_POINTS].astype(np.float64) for i in range(len(labels))]
    return trajs, labels, [f"s{int(v)}" for v in subject], [int(e) * 2 + int(f) - 1 for e, f in zip(trial, finger)]


GMA_DEV_USERS = ("andrea", "chiara", "claudio", "elena", "elenaf")
SFINGE_DEV_INSTANCES = range(1, 19)
PARTS = ("dev", "heldout")
REAL_SETS = ("SHREC17", "GestureMidAir", "SFINGE3D")


def part_of(dataset: str, who: str) -> str:
    """'dev' or 'heldout' for a recording of ``dataset`` by ``who``. The leave-subjects-out
    protocol (docs/gestures.md) learns from every SHREC'17 training subject and every
    GestureMidAir user ('dev'); SFINGE3D's Dictionary instances 19-36 are held out."""
    if dataset.lower() in ("gesturemidair", "shrec17"):
        return "dev"
    if dataset.lower() == "sfinge3d":
        return "dev" if int(who) in SFINGE_DEV_INSTANCES else "heldout"
    raise ValueError(f"unknown dataset {dataset!r}")


def select_part(dataset: str, trajs: list, labels: list, who: list, part: str | None):
    """The recordings of one part ('dev', 'heldout'; None or 'all': every recording)."""
    if part in (None, "all"):
        return trajs, labels, who
    keep = [i for i, w in enumerate(who) if part_of(dataset, w) == part]
    return [trajs[i] for i in keep], [labels[i] for i in keep], [who[i] for i in keep]


def real_trajectories(data: str | Path, dataset: str, part: str | None = None):
    """(trajectories, labels, who, fps) of one real set (REAL_SETS), one part; ``who`` is the
    subject (SHREC'17 "s<n>", GestureMidAir user, SFINGE3D instance number)."""
    name = dataset.lower()
    if name == "gesturemidair":
        tr, lab, who = gesturemidair_trajectories(data)
        fps = 60.0
    elif name == "shrec17":
        tr, lab, who, _ = shrec17_trajectories(data)
        fps = 30.0
    elif name == "sfinge3d":
        tr, lab, who = sfinge_trajectories(data)
        fps = 20.0
    else:
        raise ValueError(f"unknown dataset {dataset!r} (one of {', '.join(REAL_SETS)})")
    return (*select_part(dataset, tr, lab, who, part), fps)


def write_trajectories(path: str | Path, trajs: list[np.ndarray], labels: list[str], fps: float, **extra) -> Path:
    """A trajectories file; ``tip`` is written when every trajectory has one."""
    from .dynamic import points

    offsets = np.concatenate([[0], np.cumsum([len(t) for t in trajs])]).astype(np.int64)
    both = [points(t) for t in trajs]
    if all(np.ndim(t) == 3 for t in trajs):
        extra["tip"] = np.concatenate([q for _, q in both]).astype(np.float64)
    np.savez_compressed(path, palm=np.concatenate([p for p, _ in both]).astype(np.float64), offsets=offsets,
                        labels=np.array(labels), fps=np.float64(fps), **extra)
    return Path(path)


def read_trajectories(path: str | Path):
    """(trajectories, labels, fps); a trajectory is (T, 2, 3) where the file has ``tip``."""
    with np.load(path, allow_pickle=False) as z:
        palm, off = z["palm"], z["offsets"]
        labels = [str(s) for s in z["labels"]]
        fps = float(z["fps"])
        if "tip" in z.files:
            if z["tip"].shape != palm.shape:
                raise ValueError(f"trajectories {path}: tip {z['tip'].shape} does not match palm {palm.shape}")
            palm = np.stack([palm, z["tip"]], 1)
    return [palm[off[i]:off[i + 1]] for i in range(len(labels))], labels, fps


# ----------------------------------------------------------------------------- unsegmented sequences
# SFINGE3D Sequences/<n>.txt: continuous recordings (20 fps, ','- or ';'-separated, the Dictionary's
# 140 floats a row) with 3-5 gestures each; Sequences/sequencesGT.csv: per line the sequence index,
# the number of gestures, then (class 1-13, start frame, end frame) per gesture. The UNTOUCHED test
# of online detection (docs/gestures.md): nothing was tuned or learned on it.

def sfinge_sequences(data: str | Path):
    """[(sequence index, palm and index tip (T, 2, 3) m in Leap axes, [(label, start s, end s), ...])] of all 72
    SFINGE3D sequences; labels as in SFINGE_DYNAMIC / dataset_reader.CLASSES, times = frame / 20."""
    import re

    root = sfinge3d.find_root(data) / "Sequences"
    gt = {}
    for line in (root / "sequencesGT.csv").read_text().splitlines():
        v = [int(x) for x in line.replace(";", ",").split(",") if x.strip()]
        if v:
            gt[v[0]] = [(sfinge3d.CLASSES[v[2 + 3 * i]], v[3 + 3 * i] / sfinge3d.FPS, v[4 + 3 * i] / sfinge3d.FPS)
                        for i in range(v[1])]
    out = []
    for idx in sorted(gt):
        rows = [[float(x) for x in re.split(r"[,;]", line.strip().strip(",;"))[:140]]
                for line in (root / f"{idx}.txt").read_text().splitlines() if line.strip()]
        raw = np.asarray(rows, float).reshape(-1, 20, 7)
        out.append((idx, raw[:, SFINGE_POINTS, :3] * np.array([1.0, 1.0, -1.0]), gt[idx]))
    return out
