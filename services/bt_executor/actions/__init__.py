"""One module per action, named as the action: ``build(intent, run, plan) -> Behaviour`` makes its
tree from the planner's shared subtrees; an optional ``check(intent, world)`` raises Infeasible
for what the action's slots (schemas/actions.py) cannot say. Every module here is imported at
start-up (one that fails to import stops the executor, never silently drops its action), and
``check_against`` refuses a grammar whose actions differ from what the executor can build.

Adding an action: a module here, its line under ``actions:`` (and a gesture rule) in
data/gestures/grammar.yaml, and its test (docs/conventions.md, "Adding an action").
"""
from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Iterable
from types import ModuleType

from runtime.config import ConfigError


def _load() -> dict[str, ModuleType]:
    modules = {}
    for info in pkgutil.iter_modules(__path__):
        module = importlib.import_module(f"{__name__}.{info.name}")
        if not callable(getattr(module, "build", None)):
            raise ConfigError(f"services/bt_executor/actions/{info.name}.py has no build(intent, run, plan)")
        modules[info.name] = module
    return modules


BUILDERS: dict[str, ModuleType] = _load()


def check_against(grammar_actions: Iterable[str], control: Iterable[str], grammar: str) -> None:
    """The grammar's actions are exactly those the executor can carry out (a tree module here, or
    one of the executor's own ``control`` actions); ConfigError naming both sides otherwise."""
    wanted, built = set(grammar_actions), set(BUILDERS) | set(control)
    problems = []
    if wanted - built:
        problems.append(f"grammar action(s) without a builder: {', '.join(sorted(wanted - built))} "
                        "(add services/bt_executor/actions/<action>.py)")
    if built - wanted:
        problems.append(f"builder(s) without a grammar entry: {', '.join(sorted(built - wanted))} "
                        f"(add them under actions: in {grammar})")
    if problems:
        raise ConfigError("the grammar and the executor disagree: " + "; ".join(problems))
