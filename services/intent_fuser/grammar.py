"""The sentence grammar (data/gestures/grammar.yaml): the actions' slots (schemas/actions.py) and
the context-dependent mapping from gesture to action. Typed and validated when loaded: every object
kind and gesture it names must be in the domain catalogue (schemas/domain.py), or it is refused,
naming the word."""
from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

import msgspec

from runtime.config import load_struct, read_yaml
from schemas.actions import ACTIONS, ActionSpec
from schemas.domain import DYNAMIC_GESTURES, STATIC_GESTURES, domain


class Condition(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    holding: Optional[bool] = None
    robot_busy: Optional[bool] = None
    objects_at_least: Optional[int] = None
    last_kind: Union[str, list[str], None] = None
    last_open: Optional[bool] = None
    palm_toward_robot: Optional[bool] = None
    palm_up: Optional[bool] = None


class Rule(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    action: str
    when: Condition = msgspec.field(default_factory=Condition)


class Grammar(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    actions: dict[str, ActionSpec]
    gestures: dict[str, list[Rule]]

    def __post_init__(self) -> None:
        unknown = [a for a in self.actions if a not in ACTIONS]
        if unknown:
            raise ValueError(f"actions {unknown} are not in the catalogue's actions ({', '.join(ACTIONS)}; "
                             "schemas/actions.py reads them from data/gestures/grammar.yaml)")
        for gesture, rules in self.gestures.items():
            if gesture not in STATIC_GESTURES + DYNAMIC_GESTURES:
                raise ValueError(f"gestures.{gesture}: no such gesture in the domain catalogue; it knows: "
                                 f"{', '.join(STATIC_GESTURES + DYNAMIC_GESTURES)}")
            for rule in rules:
                if rule.action not in self.actions:
                    raise ValueError(f"gestures.{gesture}: action {rule.action!r} is not in actions")
                named = [rule.when.last_kind] if isinstance(rule.when.last_kind, str) else rule.when.last_kind
                _check_kinds(f"gestures.{gesture}.when.last_kind", named or [])


def _check_kinds(where: str, kinds: list[str]) -> None:
    for kind in kinds:
        if kind not in domain().kinds:
            raise ValueError(f"{where}: {kind!r} is no object kind of the domain catalogue; it knows: "
                             f"{', '.join(domain().kinds)}")


class Context(msgspec.Struct, kw_only=True):
    """What the mapping may look at: the gripper, the robot, and the pointed objects."""

    holding: bool = False
    robot_busy: bool = False
    object_kinds: list[str] = []
    last_open: bool = False
    palm_toward_robot: bool = False
    palm_up: bool = False


def matches(cond: Condition, ctx: Context) -> bool:
    last_kind = ctx.object_kinds[-1] if ctx.object_kinds else None
    kinds = [cond.last_kind] if isinstance(cond.last_kind, str) else cond.last_kind
    return ((cond.holding is None or cond.holding == ctx.holding)
            and (cond.robot_busy is None or cond.robot_busy == ctx.robot_busy)
            and (cond.objects_at_least is None or len(ctx.object_kinds) >= cond.objects_at_least)
            and (kinds is None or last_kind in kinds)
            and (cond.last_open is None or cond.last_open == ctx.last_open)
            and (cond.palm_toward_robot is None or cond.palm_toward_robot == ctx.palm_toward_robot)
            and (cond.palm_up is None or cond.palm_up == ctx.palm_up))


def actions_for(grammar: Grammar, gesture: str, ctx: Context) -> list[str]:
    """Every action the gesture may mean, the one the context selects first."""
    rules = grammar.gestures.get(gesture, [])
    chosen = [r.action for r in rules if matches(r.when, ctx)][:1]
    return chosen + [r.action for r in rules if r.action not in chosen]


def load_grammar(path: str | Path) -> Grammar:
    return load_struct(Grammar, read_yaml(path), f"grammar {path}")
