"""State a service keeps across its own restarts within one run (not across runs).

The runner (``gesturebot up``) gives every service it starts the same ``GB_RUN_ID`` (one per
runner invocation, kept across restarts). A service that must not forget what it did when it is
killed and restarted (the executor's journal of intents, the simulator's world snapshot) keeps it
in ``run_state_path(...)``: ``$GB_STATE_DIR`` (default ``<tmp>/gesturebot-state``) ``/<run id>/
<namespace>-<name>``. A service started without a run id (by hand, in-process, in replay) keeps
nothing, so a new run always starts from its own scene and with no remembered intents.
"""
from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path
from typing import Mapping, Optional

RUN_ID_ENV = "GB_RUN_ID"
STATE_DIR_ENV = "GB_STATE_DIR"


def state_root(env: Optional[Mapping[str, str]] = None) -> Path:
    env = os.environ if env is None else env
    return Path(env.get(STATE_DIR_ENV) or Path(tempfile.gettempdir()) / "gesturebot-state")


def run_state_path(name: str, setting: str = "auto") -> Optional[Path]:
    """Where ``name`` keeps its restart state: ``setting`` is a path, ``""`` (none) or ``auto``
    (under this run's directory when started by the runner, else none)."""
    if setting != "auto":
        return Path(setting) if setting else None
    run = os.environ.get(RUN_ID_ENV, "")
    if not re.fullmatch(r"[A-Za-z0-9_.-]{1,80}", run) or run.startswith("."):
        return None
    path = state_root() / run / f"{os.environ.get('GB_NAMESPACE', 'gb')}-{name}"
    path.parent.mkdir(parents=True, exist_ok=True)
    return path
