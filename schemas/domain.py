"""The domain catalogue (data/domain.yaml): object kinds, gestures and state words, defined once.

Loaded and validated once per process (``domain()``); a bad entry is refused, named
(``kinds.mug: Expected `int` >= 1 - at `$.container.capacity```). The wire's words are built from it at import: ``ObjectKind``,
``StaticLabel``, ``DynamicLabel`` and the state Literals, so a message naming a kind or gesture
the catalogue lacks is refused by the codec like any other bad value. ``GB_DOMAIN`` names another
catalogue file (tests use it to show that a new kind needs nothing but its entry).
"""
from __future__ import annotations

import os
import re
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

import msgspec
import yaml

from .yamlio import safe_load

NO_GESTURE = "none"
DEFAULT_PATH = Path(__file__).resolve().parent.parent / "data" / "domain.yaml"

NAME_PATTERN = r"[a-z][a-z0-9_]*"
Name = Annotated[str, msgspec.Meta(pattern=f"^{NAME_PATTERN}$", description="lower_snake_case name")]
Positive = Annotated[float, msgspec.Meta(gt=0.0)]
NonNegative = Annotated[float, msgspec.Meta(ge=0.0)]
Unit = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
Byte = Annotated[int, msgspec.Meta(ge=0, le=255)]
Rgba = tuple[Unit, Unit, Unit, Unit]


class DomainError(ValueError):
    """A catalogue that cannot be used, or a word it does not define; the message names it."""


class _Entry(msgspec.Struct, kw_only=True, forbid_unknown_fields=True, frozen=True):
    """Base of every catalogue entry: keyword fields, unknown fields refused, immutable."""


class Container(_Entry):
    capacity: Annotated[int, msgspec.Meta(ge=1)]  # objects it holds before it counts as full
    wall: Positive  # wall thickness (m)
    floor: Positive  # floor thickness (m)
    segments: Annotated[int, msgspec.Meta(ge=3)] = 12  # boxes a round wall is built from


class Drawer(_Entry):
    travel: Positive  # how far the tray slides out toward the robot (-x), m
    lift: NonNegative  # tray bottom above the table (housing floor + gap), m
    handle_standoff: Positive  # handle bar centre in front of the tray's front face, m
    handle_drop: float = 0.0  # handle bar centre height relative to the tray's top rim, m


class GraspHint(_Entry):
    yaw: Union[Literal["any", "narrow_side"], float] = "narrow_side"
    at: Literal["centre", "rim"] = "centre"
    opening: Optional[Positive] = None  # gripper width on approach (m); None: fully open


class Kind(_Entry):
    size: tuple[Positive, Positive, Positive]
    mass: Positive
    color: Rgba
    shape: Literal["box", "cylinder", "sphere", "vessel", "tray"]
    palette: list[Rgba] = []
    container: Optional[Container] = None
    fixed: bool = False
    graspable: bool = True
    granular: bool = False
    handle: bool = False
    friction: Optional[tuple[NonNegative, NonNegative, NonNegative]] = None
    grasp: GraspHint = GraspHint()
    drawer: Optional[Drawer] = None

    @property
    def round(self) -> bool:
        """A circular footprint (its x extent is the diameter)."""
        return self.shape in ("cylinder", "sphere", "vessel")

    def problems(self) -> list[str]:
        """What makes this entry inconsistent (empty: nothing)."""
        out = []
        if self.shape == "tray" and self.drawer is None:
            out.append("shape tray needs `drawer` (travel, lift, handle_standoff)")
        if self.drawer is not None and self.shape != "tray":
            out.append(f"`drawer` is only for shape tray, not {self.shape}")
        if self.shape in ("vessel", "tray") and self.container is None:
            out.append(f"shape {self.shape} is hollow: it needs `container` (capacity, wall, floor)")
        if self.grasp.at == "rim" and self.container is None:
            out.append("grasp at rim needs a container's wall")
        if self.handle and self.shape != "vessel":
            out.append("only a vessel has a side handle")
        return out


class Gesture(_Entry):
    color: tuple[Byte, Byte, Byte]  # how the viewer shows it (RGB)


class Swipe(Gesture):
    direction: tuple[float, float, float]  # the stroke's direction in sensor (Leap) axes


class Gestures(_Entry):
    none: Gesture
    static: dict[Name, Gesture]
    dynamic: dict[Name, Swipe]


class Life(_Entry):
    live: list[Name]
    ended: list[Name]

    @property
    def words(self) -> tuple[str, ...]:
        return tuple(self.live) + tuple(self.ended)


class States(_Entry):
    command: Life  # a robot command (robot/state's command status)
    intent: Life  # an intent in the executor (bt/status)
    sentence: Life  # the sentence of an episode (sentence)


class Domain(_Entry):
    kinds: dict[Name, Kind]
    gestures: Gestures
    states: States

    def __post_init__(self) -> None:
        problems = [f"kinds.{name}: {p}" for name, k in self.kinds.items() for p in k.problems()]
        shared = set(self.gestures.static) & set(self.gestures.dynamic)
        if shared:
            problems.append(f"gestures: {', '.join(sorted(shared))} is both static and dynamic")
        if NO_GESTURE in set(self.gestures.static) | set(self.gestures.dynamic):
            problems.append(f"gestures: {NO_GESTURE!r} means no gesture; it cannot be one")
        for name in ("command", "intent", "sentence"):
            life = getattr(self.states, name)
            if len(set(life.words)) != len(life.words) or not life.ended:
                problems.append(f"states.{name}: words must be distinct and at least one must end the life")
        if problems:
            raise ValueError("; ".join(problems))

    def kind(self, name: str) -> Kind:
        """The entry of object kind ``name``; DomainError naming it (and the known ones) if none."""
        try:
            return self.kinds[name]
        except KeyError:
            raise DomainError(f"unknown object kind {name!r}; the catalogue knows: {', '.join(self.kinds)}") from None

    def kinds_where(self, **properties) -> tuple[str, ...]:
        """Kinds whose properties match, e.g. ``kinds_where(container=True, fixed=False)``: a bool
        asks whether the property is set (an optional part present, a flag true), anything else
        compares equal (``shape="vessel"``)."""
        def fits(kind: Kind, prop: str, want) -> bool:
            have = getattr(kind, prop)
            return bool(have) == want if isinstance(want, bool) else have == want

        for prop in properties:
            if not hasattr(Kind, prop):
                raise DomainError(f"object kinds have no property {prop!r}")
        return tuple(n for n, k in self.kinds.items() if all(fits(k, p, w) for p, w in properties.items()))

    @property
    def static_gestures(self) -> tuple[str, ...]:
        return tuple(self.gestures.static)

    @property
    def dynamic_gestures(self) -> tuple[str, ...]:
        return tuple(self.gestures.dynamic)

    def gesture_color(self, name: str) -> Optional[tuple[int, int, int]]:
        """The display colour of a gesture (``none`` included); None for a word that is no gesture."""
        entry = self.gestures.static.get(name) or self.gestures.dynamic.get(name)
        if entry is None and name == NO_GESTURE:
            entry = self.gestures.none
        return entry.color if entry is not None else None

    @property
    def swipe_directions(self) -> dict[str, tuple[float, float, float]]:
        """Each dynamic gesture's stroke direction (sensor axes), in catalogue order."""
        return {name: swipe.direction for name, swipe in self.gestures.dynamic.items()}


def load_domain(path: str | Path) -> Domain:
    """Read and validate a catalogue file; DomainError naming the file and the bad entry."""
    path = Path(path)
    try:
        data = safe_load(path.read_text())  # every process reads it
    except (OSError, yaml.YAMLError) as exc:
        raise DomainError(f"domain catalogue {path}: {exc}") from None
    try:
        _check_entries(data)
        return msgspec.convert(data, Domain)
    except (msgspec.ValidationError, ValueError) as exc:
        raise DomainError(f"domain catalogue {path}: {exc}") from None


def _check_entries(data) -> None:
    """Validate each named entry alone first, so that an error names it (msgspec's path through a
    dict does not say which key)."""
    if not isinstance(data, dict):
        return
    gestures = data.get("gestures") if isinstance(data.get("gestures"), dict) else {}
    for where, entries, cls in (("kinds", data.get("kinds"), Kind), ("gestures.static", gestures.get("static"), Gesture),
                                ("gestures.dynamic", gestures.get("dynamic"), Swipe)):
        for name, entry in (entries.items() if isinstance(entries, dict) else ()):
            if not isinstance(name, str) or not re.fullmatch(NAME_PATTERN, name):
                raise DomainError(f"{where}: {name!r} is not a lower_snake_case name")
            try:
                msgspec.convert(entry, cls)
            except msgspec.ValidationError as exc:
                raise DomainError(f"{where}.{name}: {exc}") from None


@lru_cache(maxsize=1)
def domain() -> Domain:
    """The catalogue of this process: ``GB_DOMAIN`` if set, else data/domain.yaml; read once."""
    return load_domain(os.environ.get("GB_DOMAIN") or DEFAULT_PATH)


def kinds_where(**properties) -> tuple[str, ...]:
    return domain().kinds_where(**properties)


OBJECT_KINDS = tuple(domain().kinds)
STATIC_GESTURES = domain().static_gestures
DYNAMIC_GESTURES = domain().dynamic_gestures
COMMAND_ENDED = tuple(domain().states.command.ended)
INTENT_ENDED = tuple(domain().states.intent.ended)
SENTENCE_ENDED = tuple(domain().states.sentence.ended)

# The words on the wire (typing.Literal flattens a tuple into its members).
ObjectKind = Literal[OBJECT_KINDS]
StaticLabel = Literal[STATIC_GESTURES + (NO_GESTURE,)]
DynamicLabel = Literal[DYNAMIC_GESTURES + (NO_GESTURE,)]
GestureName = Literal[STATIC_GESTURES + DYNAMIC_GESTURES]
CommandState = Literal[domain().states.command.words]
IntentState = Literal[domain().states.intent.words]
SentenceState = Literal[domain().states.sentence.words]
