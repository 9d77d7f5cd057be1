"""What code and data a process runs: recorded with every node lifetime and every recording, so a
replay can say when it runs other code or reads other data than the run it checks."""
from __future__ import annotations

import hashlib
import subprocess
from functools import lru_cache
from pathlib import Path
from typing import Iterable

ROOT = Path(__file__).resolve().parent.parent


@lru_cache(maxsize=None)
def code_version() -> str:
    """``git describe --always --dirty`` of the checkout, else ``gesturebot <package version>``."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--tags"], cwd=ROOT,
                             capture_output=True, text=True, timeout=5)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return f"gesturebot {package_version()}"


def package_version() -> str:
    try:
        from importlib.metadata import version

        return version("gesturebot")
    except Exception:  # not installed as a distribution
        return "unknown"


@lru_cache(maxsize=4096)
def _file_hash(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def file_hash(path: Path) -> str:
    st = path.stat()
    return _file_hash(str(path), st.st_size, st.st_mtime_ns)


def data_hashes(extra: Iterable[str] = ()) -> dict[str, str]:
    """SHA-256 (16 hex digits) of every file of the data folder (models, templates, scenes, scripts;
    keyed relative to it; not ``secure/``: credentials are no input of any node) and of ``extra``
    paths that name existing files (keyed as given)."""
    from .service import data_dir

    root = data_dir()
    out = {}
    if root.is_dir():
        for p in sorted(root.rglob("*")):
            rel = p.relative_to(root)
            if p.is_file() and rel.parts[0] != "secure":
                out[rel.as_posix()] = file_hash(p)
    for value in extra:
        p = Path(value)
        try:
            if p.is_file():
                out[value] = file_hash(p)
        except (OSError, ValueError):  # not a path at all
            continue
    return out


def provenance() -> dict[str, str]:
    """Metadata fields every recording carries: code version and the data files' hashes."""
    import json

    return {"version": package_version(), "code_version": code_version(),
            "data": json.dumps(data_hashes(), sort_keys=True)}
