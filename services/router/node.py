"""The Zenoh router as a service: the hub every client of a secure or multi-machine deployment joins.

Not a dispatch node (no handlers): ``Router.serve`` opens a Zenoh session in ``mode: "router"``
(see runtime.service.main, which calls a node's ``serve(bus_cfg)``), with

* ``listen`` endpoints (default ``tcp/127.0.0.1:<bus port>``, ``tls/...`` with TLS material: loopback
  only unless told otherwise),
* ``connect`` endpoints to other routers (from the bus config),
* user/password authentication against a dictionary file (``user:password`` per line),
* TLS (optionally mutual) from the bus config's ``tls`` block, and
* access control generated from a small typed policy (:class:`AclPolicy`): which principal
  (username, or certificate common name with mutual TLS) may put which topics.

It declares the liveliness token ``@<ns>/health/<name>`` like every service, so the runner's
healthcheck and ``depends_on: service_healthy`` work, and closes its session on SIGTERM / SIGINT.

The generated ACL is deny-by-default: a principal may observe (subscribe, query, receive) what
``read`` allows, put / delete only its own ``publish`` topics, declare only its own health token
and stats queryable, and put only its own input log (``<ns>/input_log/<name>``). An authenticated
user that the policy does not list may do nothing; an unauthenticated one cannot open a session.
"""
from __future__ import annotations

import json
import logging
import signal
import threading
import time
from typing import Any, Literal, Optional

import msgspec

from runtime.config import BusConfig, ConfigError, load_struct, read_yaml, resolve_path, zenoh_config
from runtime.node import Node
from schemas.keys import TOPICS, health_key, input_log_topic

log = logging.getLogger("gesturebot.router")

# What a principal needs to observe the bus: declare interest and get the data back.
OBSERVE_IN = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"]
OBSERVE_OUT = ["put", "delete", "reply", "liveliness_token", "declare_subscriber",
               "declare_queryable", "query"]


class Grant(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """What one principal may do beyond observing."""

    publish: list[str] = []                 # topics (relative to the namespace) it may put / delete
    services: Optional[list[str]] = None    # health tokens / stats queryables it may declare
                                            # (default: its own name)


class AclPolicy(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Who may put what. ``principals`` maps a username (``identity: username``) or a TLS
    certificate common name (``identity: cert_common_name``) to its grants."""

    principals: dict[str, Grant]
    read: list[str] = msgspec.field(default_factory=lambda: ["**"])  # what all may observe
    identity: Literal["username", "cert_common_name"] = "username"
    default_permission: Literal["deny", "allow"] = "deny"
    check_topics: bool = True               # refuse publish topics outside schemas.keys.TOPICS

    def __post_init__(self) -> None:
        if not self.principals:
            raise ValueError("principals: at least one principal is needed")
        for who, grant in self.principals.items():
            for topic in grant.publish:
                if self.check_topics and topic not in TOPICS:
                    raise ValueError(f"principals.{who}.publish: unknown topic {topic!r}; "
                                     f"known: {', '.join(TOPICS)}")


class RouterConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Paths are relative to the current folder, else to the project root."""

    name: str = "router"                    # health token @<ns>/health/<name>
    listen: list[str] = []                  # default tcp (tls) /127.0.0.1:<bus port>
    users_file: Optional[str] = None        # usrpwd dictionary: "user:password" per line
    policy_file: Optional[str] = None       # YAML AclPolicy
    policy: Optional[AclPolicy] = None      # ... or inline (policy_file wins when both are set)
    require_auth: bool = True               # refuse to start with a policy but no authentication


def listen_endpoints(config: RouterConfig, bus_cfg: BusConfig) -> list[str]:
    """Where the router listens: as configured, else loopback on the bus port (TLS when the bus
    config has TLS material)."""
    scheme = "tls" if bus_cfg.tls is not None else "tcp"
    return config.listen or bus_cfg.listen or [f"{scheme}/127.0.0.1:{bus_cfg.port}"]


def load_policy(config: RouterConfig) -> Optional[AclPolicy]:
    if config.policy_file:
        path = resolve_path(config.policy_file)
        return load_struct(AclPolicy, read_yaml(path), f"ACL policy {path}")
    return config.policy


def _rel(namespace: str, expr: str) -> str:
    return f"{namespace}/{expr.lstrip('/')}"


def acl_config(policy: AclPolicy, namespace: str) -> dict[str, Any]:
    """The zenoh ``access_control`` block for ``policy`` under ``namespace``."""
    subject_key = "usernames" if policy.identity == "username" else "cert_common_names"
    names = list(policy.principals)
    observed = [_rel(namespace, e) for e in policy.read] + [f"@{namespace}/**"]
    rules: list[dict] = [
        {"id": "observe-in", "permission": "allow", "flows": ["ingress"],
         "messages": OBSERVE_IN, "key_exprs": observed},
        {"id": "observe-out", "permission": "allow", "flows": ["egress"],
         "messages": OBSERVE_OUT, "key_exprs": observed},
    ]
    subjects: list[dict] = [{"id": "everyone", subject_key: names}]
    policies: list[dict] = [{"id": "observe", "rules": ["observe-in", "observe-out"], "subjects": ["everyone"]}]
    for i, (who, grant) in enumerate(policy.principals.items()):
        subject, own = f"p{i}-{who}", []
        subjects.append({"id": subject, subject_key: [who]})
        if grant.publish:
            rules.append({"id": f"publish-{i}", "permission": "allow", "flows": ["ingress"],
                          "messages": ["put", "delete"],
                          "key_exprs": [_rel(namespace, t) for t in grant.publish]})
            own.append(f"publish-{i}")
        services = grant.services if grant.services is not None else [who]
        if services:
            rules.append({"id": f"health-{i}", "permission": "allow", "flows": ["ingress"],
                          "messages": ["liveliness_token"],
                          "key_exprs": [health_key(s, namespace) for s in services]})
            rules.append({"id": f"stats-{i}", "permission": "allow", "flows": ["ingress"],
                          "messages": ["declare_queryable", "reply"],
                          "key_exprs": [f"@{namespace}/stats/{s}" for s in services]})
            rules.append({"id": f"input-log-{i}", "permission": "allow", "flows": ["ingress"],
                          "messages": ["put"],
                          "key_exprs": [f"{namespace}/{input_log_topic(s)}" for s in services]})
            own += [f"health-{i}", f"stats-{i}", f"input-log-{i}"]
        if own:
            policies.append({"id": f"grants-{i}", "rules": own, "subjects": [subject]})
    return {"enabled": True, "default_permission": policy.default_permission,
            "rules": rules, "subjects": subjects, "policies": policies}


def router_zenoh_config(config: RouterConfig, bus_cfg: BusConfig):
    """The zenoh.Config of the router: the bus config in router mode plus auth and ACL."""
    policy = load_policy(config)
    listen = listen_endpoints(config, bus_cfg)
    cfg = msgspec.structs.replace(bus_cfg, mode="router", listen=listen)
    if policy is not None and config.require_auth and config.users_file is None \
            and not (policy.identity == "cert_common_name" and cfg.tls is not None and cfg.tls.mutual):
        raise ConfigError("router: an ACL policy needs authentication: set users_file, or "
                          "identity: cert_common_name with mutual TLS (or require_auth: false)")
    if policy is not None and policy.identity == "cert_common_name" and not (cfg.tls and cfg.tls.mutual):
        raise ConfigError("router: identity cert_common_name needs tls.mutual: true in the bus config")
    zc = zenoh_config(cfg)
    put = lambda key, value: zc.insert_json5(key, json.dumps(value))  # noqa: E731
    if config.users_file:
        path = resolve_path(config.users_file)
        if not path.is_file():
            raise ConfigError(f"router users_file: no such file {path}")
        put("transport/auth/usrpwd/dictionary_file", str(path))
    if policy is not None:
        put("access_control", acl_config(policy, bus_cfg.namespace))
    return zc


class Router(Node):
    """Not a dispatch node: ``serve`` runs the router until SIGTERM / SIGINT (or ``stop``)."""

    name = "router"
    publishes = ()

    def __init__(self, config: RouterConfig) -> None:
        self.config = config

    def serve(self, bus_cfg: BusConfig, stop: Optional[threading.Event] = None,
              ready: Optional[threading.Event] = None) -> int:
        import zenoh

        stop = stop or threading.Event()
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                signal.signal(sig, lambda *_: stop.set())
        zc = router_zenoh_config(self.config, bus_cfg)
        session = zenoh.open(zc)
        try:
            token = session.liveliness().declare_token(health_key(self.config.name, bus_cfg.namespace))
            log.info("router up: listen %s, auth %s, acl %s, namespace %s",
                     listen_endpoints(self.config, bus_cfg),
                     "usrpwd" if self.config.users_file else ("tls" if bus_cfg.tls else "none"),
                     "on" if (self.config.policy_file or self.config.policy) else "off",
                     bus_cfg.namespace)
            if ready is not None:
                ready.set()
            started = time.monotonic()
            while not stop.wait(0.1):
                pass
            token.undeclare()
            log.info("router down after %.1fs", time.monotonic() - started)
        finally:
            session.close()
        return 0


NODE = Router
CONFIG = RouterConfig
