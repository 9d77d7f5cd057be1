"""The services this distribution ships, found by folder: ``services/<name>/node.py`` defines
``NODE`` (a runtime.node.Node subclass) and ``CONFIG`` (its msgspec config struct)."""
from __future__ import annotations

import importlib
from pathlib import Path

import services

SERVICES_DIR = Path(services.__file__).resolve().parent


def service_names() -> list[str]:
    return sorted(p.parent.name for p in SERVICES_DIR.glob("*/node.py"))


def load_service(name: str):
    """(NodeClass, ConfigClass) of a service, or KeyError naming the known ones."""
    if name not in service_names():
        raise KeyError(f"no service {name!r}; known: {', '.join(service_names())}")
    module = importlib.import_module(f"services.{name}.node")
    return module.NODE, module.CONFIG


def load_attachment(name: str):
    """What the service's adapter runs beside its node (``attach(node, bus_cfg)``, a context
    manager in services/<name>/adapter.py: sim_robot's stop guard), or None."""
    if not (SERVICES_DIR / name / "adapter.py").exists():
        return None
    return importlib.import_module(f"services.{name}.adapter").attach


def make_config(name: str, config: dict | None = None):
    """A service's typed config from plain data (validated)."""
    from runtime.config import load_struct

    return load_struct(load_service(name)[1], config or {}, f"{name} config")


def make_node(name: str, config: dict | None = None):
    """Build a service's node in-process from plain config data (validated)."""
    return load_service(name)[0](make_config(name, config))
