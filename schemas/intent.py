"""From gestures to meaning: deixis, the growing sentence, the intent, and operator feedback."""
from __future__ import annotations

from typing import Literal, Optional, Union

from .actions import ActionName
from .base import Finite, Message, Record, Vec3
from .domain import GestureName, SentenceState


class DeixisCandidate(Record):
    """An object the pointing ray may mean: normalised likelihood and angle off the ray (deg)."""

    object_id: str
    likelihood: Finite
    angle_deg: Finite


class Deixis(Message, kw_only=True):
    """The current pointing ray in the world frame and what it selects. ``candidates`` are sorted
    by likelihood; ``table_point`` is where the ray meets the table plane, if it does;
    ``dwelt``: ``target_object`` has been pointed at long enough to count (the user may move on)."""

    episode_id: int
    side: Literal["left", "right"]
    ray_origin: Vec3
    ray_direction: Vec3
    candidates: list[DeixisCandidate] = []
    target_object: Optional[str] = None
    table_point: Optional[Vec3] = None
    dwelt: bool = False


class Slot(Record):
    """One slot of a sentence. ``kind`` is object, location or parameter. An object slot lists the
    ids it holds in ``objects`` (``value`` is the first); a location slot holds a world ``point``
    (m); a parameter slot holds a number ``value`` in ``unit``."""

    name: str
    kind: Literal["object", "location", "parameter"]
    filled: bool = False
    value: Union[str, Finite, None] = None
    objects: list[str] = []
    point: Optional[Vec3] = None
    unit: str = ""
    optional: bool = False


class Sentence(Message, kw_only=True):
    """The gesture sentence of the current episode as it grows. ``complexity`` = number of
    objects plus parameters (0..3), as in the research system. ``missing`` names the slots still
    to fill; ``refusal`` says why a ``rejected`` or ``timeout`` sentence gave no intent (v2)."""

    v: int = 2
    episode_id: int
    state: SentenceState
    action: Optional[ActionName] = None
    gesture: Optional[GestureName] = None
    slots: list[Slot] = []
    missing: list[str] = []
    complexity: int = 0
    refusal: str = ""


class IntentAlternative(Record):
    """A lower-ranked reading of the same sentence."""

    action: ActionName
    target_object: Optional[str] = None
    confidence: Finite = 0.0


class Intent(Message, kw_only=True):
    """A complete command for the executor. ``id`` is unique per run and makes execution
    idempotent. ``objects`` lists every object in sentence order (``target_object`` is the first);
    ``target_location`` is a world point (m); ``params`` are numbers in SI units (m, rad).
    ``active`` (teleop): True takes the arm, False hands it back, None toggles; ``side_grasp``
    (pick): take the object from the side, leaving its opening free to pour later (both v2)."""

    v: int = 2
    id: str
    action: ActionName
    episode_id: int = 0
    target_object: Optional[str] = None
    objects: list[str] = []
    target_location: Optional[Vec3] = None
    params: dict[str, Finite] = {}
    confidence: Finite = 1.0
    alternatives: list[IntentAlternative] = []
    gestures: list[GestureName] = []
    active: Optional[bool] = None
    side_grasp: bool = False


class Feedback(Message, kw_only=True):
    """What the operator is told: a line of text, what is selected, what is still missing, and
    ``request`` when the system asks something of the user (e.g. ``take_over``)."""

    text: str
    level: Literal["info", "warning", "error"] = "info"
    episode_id: int = 0
    selected_object: Optional[str] = None
    missing: list[str] = []
    request: Optional[str] = None
