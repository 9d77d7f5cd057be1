"""The actions, defined once: their slots and which object kinds each slot accepts, read from the
``actions:`` section of data/gestures/grammar.yaml and validated when this module is imported.

The intent fuser fills the slots from a gesture sentence (services/intent_fuser/sentence.py); the
executor checks an intent against the same slots and builds its tree with one module per action
(services/bt_executor/actions/), and refuses to start when the two lists differ. ``ActionName``
carries the word on the wire, so an intent naming an unknown action is refused by the decoder.
``GB_DATA`` (another data folder) changes where the grammar is read from, as for every data file.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Literal, Optional, Union

import msgspec
import yaml

from .domain import domain, kinds_where
from .yamlio import safe_load


class SlotSpec(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """One slot of an action. kind: object (filled by pointing), location (a table point from
    pointing), parameter (a metric gesture). The object kinds that fit: those with the catalogue
    properties in ``where`` (schemas/domain.py, e.g. ``{fixed: false, graspable: true}``,
    ``{shape: vessel}``), further narrowed by ``accepts`` and ``rejects`` (kind names; empty
    accepts: any); ``from_held`` fills it with what the gripper holds;
    ``repeat`` > 0 lets it take every further pointed object, at least ``repeat`` of them;
    ``contents_first``: a pointed container that holds something means what it holds; a parameter
    reads ``source`` in ``unit``, ``default`` (SI) filling it when not shown."""

    name: str
    kind: Literal["object", "location", "parameter"]
    optional: bool = False
    where: dict[str, Union[bool, str]] = {}
    accepts: list[str] = []
    rejects: list[str] = []
    from_held: bool = False
    repeat: int = 0
    contents_first: bool = False
    source: Optional[Literal["roll", "aperture", "hands_distance"]] = None
    unit: str = ""
    default: Optional[float] = None

    def __post_init__(self) -> None:
        kinds_where(**self.where)  # a property the catalogue's kinds lack is refused here, by name
        unknown = [k for k in self.accepts + self.rejects if k not in domain().kinds]
        if unknown:
            raise ValueError(f"slot {self.name}: {', '.join(unknown)} no object kind of the domain catalogue; "
                             f"it knows: {', '.join(domain().kinds)}")

    def fits(self, kind: str) -> bool:
        return ((not self.where or kind in kinds_where(**self.where))
                and (not self.accepts or kind in self.accepts) and kind not in self.rejects)

    @property
    def needs(self) -> int:
        """How many objects fill it (0 for an optional slot)."""
        return 0 if self.optional else max(1, self.repeat)


class ActionSpec(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """An action's slots in sentence order. ``immediate``: it acts as soon as its gesture has been
    held deliberately, without waiting for the hand to leave (stop, teleop, handing something over
    to the hand that is held out)."""

    slots: list[SlotSpec] = []
    immediate: bool = False

    @property
    def object_slots(self) -> list[SlotSpec]:
        return [s for s in self.slots if s.kind == "object"]


def distribute(spec: ActionSpec, objects: list[str], held: Optional[str]) -> list[list[str]]:
    """The objects of each object slot, in order: ``objects`` fill the slots in sentence order
    (surplus early ones count as corrected, unless a slot repeats), a repeating slot leaving one
    for each later required slot; the gripper's content ``held`` fills the first ``from_held`` slot
    when the objects are one short."""
    slots = spec.object_slots
    pointed = list(objects)
    if not any(s.repeat for s in slots) and len(pointed) > len(slots):
        pointed = pointed[len(pointed) - len(slots):]
    use_held = held is not None and any(s.from_held for s in slots) and len(pointed) < sum(s.needs for s in slots)
    out = []
    for i, slot in enumerate(slots):
        if slot.from_held and use_held:
            values, use_held = [held], False
        elif slot.repeat:
            keep = max(len(pointed) - sum(s.needs > 0 for s in slots[i + 1:]), 0)
            values, pointed = pointed[:keep], pointed[keep:]
        else:
            values, pointed = pointed[:1], pointed[1:]
        out.append(values)
    return out


def grammar_path() -> Path:
    data = os.environ.get("GB_DATA", Path(__file__).resolve().parent.parent / "data")
    return Path(data) / "gestures" / "grammar.yaml"


def load_actions(path: str | Path) -> dict[str, ActionSpec]:
    """The ``actions:`` of a grammar file; ValueError naming the file and the field if malformed."""
    try:
        raw = safe_load(Path(path).read_text()) or {}
        return msgspec.convert(raw.get("actions") if isinstance(raw, dict) else None, dict[str, ActionSpec])
    except (OSError, yaml.YAMLError, msgspec.ValidationError) as exc:
        raise ValueError(f"actions of grammar {path}: {exc}") from None


ACTIONS: tuple[str, ...] = tuple(load_actions(grammar_path()))
ActionName = Literal[ACTIONS]  # type: ignore[valid-type]  # built from the catalogue
