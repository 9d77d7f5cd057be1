"""Typed, validated configuration: the bus (Zenoh session) and per-service settings.

Default: every service is a Zenoh peer on loopback only, multicast scouting off. Peers find each
other through a well-known loopback port (``port``): whoever holds it relays gossip, every peer also
listens on an ephemeral loopback port, so the mesh survives any one service dying. Set ``connect``
to join routers instead (other machines), with user/password or TLS from the same file.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Literal, Optional, TypeVar

import msgspec
import yaml

from schemas.keys import DEFAULT_NAMESPACE, check_namespace
from schemas.yamlio import safe_load

T = TypeVar("T")
PROJECT_ROOT = Path(__file__).resolve().parent.parent


class ConfigError(ValueError):
    """A configuration file or value that cannot be used; the message names the field."""


def resolve_path(path: str) -> Path:
    """``path`` as given when it exists (absolute, or relative to the current folder), else
    relative to the project root (so ``data/secure/...`` works from anywhere)."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    alt = PROJECT_ROOT / p
    return alt if alt.exists() else p


class TlsConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """TLS material (PEM paths, see ``resolve_path``). ``mutual`` makes the other side present a
    certificate too. Every file must exist when the config is loaded, so a service without its
    certificates refuses to start and says which file is missing."""

    root_ca_certificate: str
    certificate: Optional[str] = None
    private_key: Optional[str] = None
    mutual: bool = False

    def __post_init__(self) -> None:
        if (self.certificate is None) != (self.private_key is None):
            raise ValueError("tls: certificate and private_key go together")
        for field in ("root_ca_certificate", "certificate", "private_key"):
            path = getattr(self, field)
            if path is not None and not resolve_path(path).is_file():
                raise ValueError(f"tls.{field}: {path}: no such file (the secure profile's certificates are "
                                 "made by `gesturebot certs`)")


class BusConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """How a service joins the bus."""

    namespace: str = DEFAULT_NAMESPACE
    mode: Literal["peer", "client", "router"] = "peer"
    port: int = 7447
    connect: list[str] = []
    listen: list[str] = []
    multicast_scouting: bool = False
    lease_ms: int = 2000
    user: Optional[str] = None
    password: Optional[str] = None
    tls: Optional[TlsConfig] = None
    max_payload_bytes: int = 1 << 20
    zenoh: dict[str, Any] = {}

    def __post_init__(self) -> None:
        check_namespace(self.namespace)
        if not 0 < self.port < 65536:
            raise ValueError(f"port must be 1..65535, got {self.port}")
        if self.lease_ms < 100:
            raise ValueError(f"lease_ms must be >= 100, got {self.lease_ms}")
        if (self.user is None) != (self.password is None):
            raise ValueError("user and password go together")


def load_struct(cls: type[T], data: dict | None, what: str) -> T:
    """Build a config struct from plain data, turning msgspec's complaint into a ConfigError."""
    try:
        return msgspec.convert(data or {}, cls)
    except (msgspec.ValidationError, ValueError) as exc:
        raise ConfigError(f"{what}: {exc}") from None


def read_yaml(path: str | Path) -> dict:
    """Read a YAML mapping, refusing anything else with the file named."""
    path = Path(path)
    try:
        data = safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def load_bus_config(path: str | None = None, **overrides: Any) -> BusConfig:
    """Bus config from ``path`` (or $GB_BUS_CONFIG), then $GB_NAMESPACE / $GB_PORT, then overrides."""
    path = path or os.environ.get("GB_BUS_CONFIG")
    data = read_yaml(path) if path else {}
    if "GB_NAMESPACE" in os.environ:
        data["namespace"] = os.environ["GB_NAMESPACE"]
    if "GB_PORT" in os.environ:
        data["port"] = int(os.environ["GB_PORT"])
    data.update({k: v for k, v in overrides.items() if v is not None})
    return load_struct(BusConfig, data, f"bus config {path or '(defaults)'}")


def zenoh_config(cfg: BusConfig):
    """The zenoh.Config for a bus config."""
    import zenoh

    zc = zenoh.Config()

    def put(key: str, value: Any) -> None:
        zc.insert_json5(key, json.dumps(value))

    put("mode", cfg.mode)
    put("scouting/multicast/enabled", cfg.multicast_scouting)
    put("transport/link/tx/lease", cfg.lease_ms)
    if cfg.connect or cfg.listen or cfg.mode == "router":
        put("connect/endpoints", cfg.connect)
        put("listen/endpoints", cfg.listen or ([f"tcp/127.0.0.1:{cfg.port}"] if cfg.mode == "router" else []))
    else:
        hub = f"tcp/127.0.0.1:{cfg.port}"
        put("listen/endpoints", [hub, "tcp/127.0.0.1:0"])
        put("listen/exit_on_failure", False)
        put("connect/endpoints", [hub])
        put("connect/exit_on_failure", False)
        put("connect/timeout_ms", 0)
        put("scouting/gossip/enabled", True)
    if cfg.user is not None:
        put("transport/auth/usrpwd/user", cfg.user)
        put("transport/auth/usrpwd/password", cfg.password)
    if cfg.tls is not None:
        tls = cfg.tls
        put("transport/link/tls/root_ca_certificate", str(resolve_path(tls.root_ca_certificate)))
        if tls.certificate:
            side = "listen" if cfg.mode == "router" else "connect"
            put(f"transport/link/tls/{side}_certificate", str(resolve_path(tls.certificate)))
            put(f"transport/link/tls/{side}_private_key", str(resolve_path(tls.private_key)))
        put("transport/link/tls/enable_mtls", tls.mutual)
    for key_path, value in cfg.zenoh.items():
        put(key_path, value)
    return zc
