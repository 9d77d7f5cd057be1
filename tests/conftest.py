"""Shared fixtures: the real-hand datasets beside the project, and an isolated bus per test
(its own namespace, and a port the operating system gave)."""
from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = ROOT.parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    """../shared/data, or a skip saying why the test cannot run."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real hand recordings not present at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture
def bus_config(request):
    """A loopback bus config with its own namespace and port, so tests never hear each other."""
    from runtime.config import load_bus_config
    from tests.waits import free_port

    name = "t" + "".join(c if c.isalnum() else "_" for c in request.node.name)[:40]
    return load_bus_config(namespace=name, port=free_port())
