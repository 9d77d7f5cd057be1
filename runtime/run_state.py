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
from contextlib import contextmanager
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


def restart_state(name: str, limit_bytes: int = 1 << 20) -> Optional[dict[str, str]]:
    """The restart state ``name`` (a node's name) starts from in this run: file name -> text, for
    every file of this run's directory that belongs to it (``<namespace>-<name>...``). Recorded with
    each lifetime of a node, so that a replay starts its restarted node from the same state.
    Files over ``limit_bytes`` are left out. None outside a run (nothing is kept then)."""
    run = os.environ.get(RUN_ID_ENV, "")
    if not re.fullmatch(r"[A-Za-z0-9_.-]{1,80}", run) or run.startswith("."):
        return None
    folder = state_root() / run
    prefix = f"{os.environ.get('GB_NAMESPACE', 'gb')}-{name}"
    out = {}
    for path in sorted(folder.glob(prefix + "*")) if folder.is_dir() else ():
        if path.is_file() and path.stat().st_size <= limit_bytes:
            out[path.name[len(prefix):]] = path.read_text(errors="replace")
    return out


@contextmanager
def restored_state(name: str, files: Optional[Mapping[str, str]], namespace: str = "gb"):
    """Inside: the restart state ``name`` started from (restart_state's answer) in a run of its
    own, in a temporary folder, so run_state_path finds what the node found live; ``files`` None:
    no run at all, as the node had none. Gone on exit."""
    saved = {k: os.environ.get(k) for k in (RUN_ID_ENV, STATE_DIR_ENV, "GB_NAMESPACE")}
    with tempfile.TemporaryDirectory(prefix="gesturebot-replay-") as tmp:
        os.environ.pop(RUN_ID_ENV, None)
        if files is not None:
            run = "replay"
            (Path(tmp) / run).mkdir()
            for suffix, text in files.items():
                (Path(tmp) / run / f"{namespace}-{name}{suffix}").write_text(text)
            os.environ.update({RUN_ID_ENV: run, STATE_DIR_ENV: tmp})
        os.environ["GB_NAMESPACE"] = namespace
        try:
            yield
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
