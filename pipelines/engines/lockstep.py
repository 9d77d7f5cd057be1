"""In-process lock-step replay: recorded inputs through the pipeline's nodes, deterministically.

Each input goes to every node subscribing its topic (in node order) through the same
``runtime.node.Dispatcher`` the Zenoh adapter uses; what they return is routed, first in first
out, to the nodes subscribing those topics, until nothing is left; then the next input. Sources
on the sim clock tick on the recorded ``sim/state`` messages, so the run is a pure function of
the recording. The closed loop routes with it; ``nodes_from_compose`` builds a compose file's
nodes in-process (the scenarios, ``gesturebot replay --check -f``).
"""
from __future__ import annotations

import importlib
from collections import defaultdict, deque
from dataclasses import dataclass, field
from typing import Callable, Iterable, Optional, Sequence

from runtime.node import Dispatcher, Node

from .compose import Compose, service_invocation


@dataclass(frozen=True)
class Emitted:
    """One message a node produced: which input caused it (index, log time), topic, wire bytes."""

    input_index: int
    log_time: int
    topic: str
    payload: bytes
    node: str


@dataclass
class PipelineNode:
    """A node built from a compose service, with the clock its command line asks for."""

    service: str
    node: Node
    clock: str = "sim"
    config: object = None


class Router:
    """Routes wire messages, first in first out, through every dispatcher subscribing their topic,
    and what those return onward, until nothing is left (lock-step replay and the closed loop)."""

    def __init__(self, dispatchers: Iterable[Dispatcher] = ()) -> None:
        self.subscribers: dict[str, list[Dispatcher]] = defaultdict(list)
        for d in dispatchers:
            self.add(d)

    def add(self, d: Dispatcher) -> None:
        for topic in d.inputs:
            self.subscribers[topic].append(d)

    def route(self, wire: Iterable[tuple[str, bytes]],
              seen: Optional[Callable[[str, bytes, Optional[Dispatcher]], None]] = None) -> None:
        """``seen(topic, payload, producer)`` sees each message as it is delivered (producer None
        for the ones given)."""
        pending = deque((t, p, None) for t, p in wire)
        while pending:
            topic, payload, producer = pending.popleft()
            if seen is not None:
                seen(topic, payload, producer)
            for d in self.subscribers.get(topic, ()):
                pending.extend((t, p, d) for t, p in d.deliver(topic, payload))


def run_lockstep(nodes: Sequence[Node | PipelineNode], inputs: Iterable[tuple[int, str, bytes]],
                 namespace: str = "gb") -> tuple[list[Emitted], list[Dispatcher]]:
    """Feed ``(log_time, topic, payload)`` inputs through ``nodes``; every output, in order."""
    dispatchers = []
    for n in nodes:
        node, clock = (n.node, n.clock) if isinstance(n, PipelineNode) else (n, "sim")
        dispatchers.append(Dispatcher(node, clock=clock, namespace=namespace))
    router = Router(dispatchers)
    out: list[Emitted] = []
    for index, (log_time, topic, payload) in enumerate(inputs):
        def seen(t: str, p: bytes, producer: Optional[Dispatcher], index=index, log_time=log_time) -> None:
            if producer is not None:
                out.append(Emitted(index, log_time, t, p, producer.node.name))
        router.route([(topic, payload)], seen)
    return out, dispatchers


# ----------------------------------------------------------------------------- nodes from compose


def resolve_command(argv: list[str]):
    """``(node name, NodeClass, ConfigClass, options)`` for a command that runs a node, or None.

    Understood: ``gesturebot service NAME OPTS`` / ``python -m services.NAME OPTS`` (the catalog),
    ``python -m MODULE OPTS`` where MODULE defines NODE and CONFIG, and ``python -m MODULE NAME
    OPTS`` where MODULE defines ``NODES = {name: (NodeClass, ConfigClass)}``."""
    inv = service_invocation(argv)
    if inv is not None:
        from .catalog import load_service

        name, opts = inv
        node_cls, config_cls = load_service(name)
        return name, node_cls, config_cls, opts
    if len(argv) >= 3 and argv[0].rsplit("/", 1)[-1].startswith("python") and argv[1] == "-m":
        try:
            module = importlib.import_module(argv[2])
        except ImportError as exc:
            raise KeyError(f"cannot import {argv[2]}: {exc}") from None
        nodes = getattr(module, "NODES", None)
        if nodes and len(argv) >= 4 and argv[3] in nodes:
            node_cls, config_cls = nodes[argv[3]]
            return argv[3], node_cls, config_cls, argv[4:]
        if hasattr(module, "NODE") and hasattr(module, "CONFIG"):
            return module.NODE.name, module.NODE, module.CONFIG, argv[3:]
    return None


@dataclass
class Plan:
    """The nodes a check runs, and what was left out and why."""

    nodes: list[PipelineNode] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)



def nodes_from_compose(compose: Compose, sources: Sequence[str] = (), only: Optional[Sequence[str]] = None) -> Plan:
    """Build the compose file's nodes in-process with their ``--config``/``--set`` settings.

    Left out (their recorded outputs become inputs): services named in ``sources``, services
    whose command is not a node (or whose node does not exist in this checkout), adapters with
    their own ``serve`` (the recorder), and wall-clock services (``--clock wall``: their ticks
    are not in the recording)."""
    from runtime.service import load_service_config, service_parser

    plan = Plan()
    for name in compose.order:
        if only is not None and name not in only:
            continue
        if name in sources:
            plan.skipped[name] = "stands in from the recording (--source)"
            continue
        spec = compose.services[name]
        try:
            resolved = resolve_command(spec.command)
        except KeyError as exc:
            plan.skipped[name] = str(exc.args[0])
            continue
        if resolved is None:
            plan.skipped[name] = "its command is not a gesturebot node"
            continue
        node_name, node_cls, config_cls, opts = resolved
        args, _unknown = service_parser(node_name).parse_known_args(opts)
        clock = args.clock or getattr(node_cls, "default_clock", "sim")
        if clock == "wall":
            plan.skipped[name] = "wall-clock source: its outputs are replayed from the recording"
            continue
        config = load_service_config(config_cls, args.config, args.set, node_name)
        node = node_cls(config)
        if callable(getattr(node, "serve", None)):
            plan.skipped[name] = "not a dispatch node"
            continue
        plan.nodes.append(PipelineNode(name, node, clock, config))
    return plan
