"""Filling an action's slots from what the episode gathered: pointed objects, table points and
metric parameters, with the gripper's content standing in for an object slot that allows it."""
from __future__ import annotations

from typing import Optional

import msgspec

from schemas import Slot
from schemas.actions import ActionSpec, distribute



class Pointing(msgspec.Struct, kw_only=True):
    """One committed pointing: the object it selected (if any) and where it met the table."""

    object: Optional[str] = None
    point: Optional[tuple[float, float, float]] = None
    runner_up: Optional[str] = None  # the next likeliest object, and its likelihood relative to the choice
    runner_up_ratio: float = 0.0
    rays: list = []  # the raw (origin, direction) samples it was made from (for calibration)


class Gathered(msgspec.Struct, kw_only=True):
    """What an episode collected so far, in order."""

    pointings: list[Pointing] = []
    params: dict[str, float] = {}  # by source: roll, aperture, hands_distance

    @property
    def objects(self) -> list[str]:
        return [p.object for p in self.pointings if p.object is not None]


class Filled(msgspec.Struct, kw_only=True):
    slots: list[Slot]
    missing: list[str]
    problems: list[str]
    objects: list[str]
    location: Optional[tuple[float, float, float]]
    params: dict[str, float]
    complexity: int


def fill(spec: ActionSpec, gathered: Gathered, kinds: dict[str, str], held: Optional[str],
         contents: Optional[dict[str, list[str]]] = None) -> Filled:
    """Objects fill object slots in pointing order (surplus early pointings count as corrected);
    an action without object slots reads its location from the last pointing, even one near an
    object (place it *there*). ``contents`` (container -> ids inside) serves ``contents_first``
    slots: the pointing's runner-up if it is inside the pointed container, else the first inside."""
    object_slots = spec.object_slots
    pointed = gathered.objects if object_slots else []
    assigned = iter(distribute(spec, pointed, held))
    slots, missing, problems, objects = [], [], [], []
    params: dict[str, float] = {}
    location = None
    # the pointings used (corrected ones left out): each counts toward the sentence's complexity
    complexity = len(pointed) if any(s.repeat for s in object_slots) else min(len(pointed), len(object_slots))
    points = [p.point for p in gathered.pointings if p.point is not None]
    for spec_slot in spec.slots:
        slot = Slot(name=spec_slot.name, kind=spec_slot.kind, unit=spec_slot.unit, optional=spec_slot.optional)
        if spec_slot.kind == "object":
            values = next(assigned)
            if spec_slot.contents_first and contents:
                values = [_content_meant(obj, gathered, contents) for obj in values]
            for obj in values:
                kind = kinds.get(obj)  # None: not in the scene (the gripper's content may be hidden)
                if kind is not None and not spec_slot.fits(kind):
                    problems.append(f"{obj} ({kind}) cannot be the {spec_slot.name}")
            objects += values
            need = max(1, spec_slot.repeat)
            slot.filled = len(values) >= need
            slot.objects, slot.value = list(values), (values[0] if values else None)
            if not slot.filled and not spec_slot.optional:
                more = need - len(values)
                missing.append(spec_slot.name if more == 1 else f"{spec_slot.name} (x{more})")
        elif spec_slot.kind == "location":
            if points:
                location = points[-1]
                slot.filled, slot.point = True, location
                complexity += 1
            elif not spec_slot.optional:
                missing.append(spec_slot.name)
        else:
            value = gathered.params.get(spec_slot.source or "")
            if value is not None:
                slot.filled, slot.value = True, value
                complexity += 1
            elif spec_slot.default is not None:
                value = spec_slot.default
                slot.value = value
            elif not spec_slot.optional:
                missing.append(spec_slot.name)
            if value is not None:
                params[spec_slot.name] = value
        slots.append(slot)
    return Filled(slots=slots, missing=missing, problems=problems, objects=objects, location=location,
                  params=params, complexity=min(complexity, 3))


def _content_meant(obj: str, gathered: Gathered, contents: dict[str, list[str]]) -> str:
    inside = contents.get(obj) or []
    if not inside:
        return obj
    runner_up = next((p.runner_up for p in reversed(gathered.pointings) if p.object == obj), None)
    return runner_up if runner_up in inside else inside[0]
