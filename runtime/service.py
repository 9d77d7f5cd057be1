"""The thin Zenoh adapter around a pure node, and the command line every service shares.

One thread runs the node: Zenoh callbacks only enqueue wire bytes (runtime/inbox.py: arrival order),
so node state needs no locks; except an urgent message (the robot's Stop), which the callback's
thread hands to the node itself and answers at once, under the one lock the node's thread holds
while it works (released between control cycles): a stop waits neither for the node's thread to be
scheduled nor behind the inbox. With its config the
node also publishes its input log (runtime/input_log.py) for replay. SIGTERM and SIGINT stop the
loop; the session is closed before exit.
"""
from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Callable, ContextManager, Optional, Sequence

import yaml

from schemas.keys import INPUT_LOG

from .bus import Bus
from .config import BusConfig, ConfigError, load_bus_config, load_struct, read_yaml
from .inbox import Inbox, Item
from .input_log import LoggedDispatcher
from .node import Dispatcher, Node

log = logging.getLogger("gesturebot")
URGENT_SWITCH_S = 0.0005  # thread switch interval of a service with urgent messages
LOG_FLUSH_S = 0.25  # an input log batch without outputs waits at most this long (wall time)
AWAIT_HEALTHY_ENV = "GB_AWAIT_HEALTHY"  # set by the runner: tokens to see before publishing
AWAIT_HEALTHY_S = 10.0


def setup_logging(level: str | None = None) -> None:
    logging.basicConfig(
        level=(level or os.environ.get("GB_LOG", "INFO")).upper(),
        format="%(asctime)s %(levelname)-7s %(name)s: %(message)s",
        stream=sys.stderr,
    )


def run(node: Node, bus_cfg: BusConfig, clock: str = "sim", tick_hz: float = 100.0,
        stop: Optional[threading.Event] = None, ready: Optional[threading.Event] = None,
        config=None) -> Dispatcher:
    """Run ``node`` on the bus until ``stop`` is set (or SIGTERM / SIGINT in the main thread).
    With its ``config`` the node also publishes its input log (runtime/input_log.py), which makes
    the run replayable; a wall-clock node is a source and logs only its start."""
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: stop.set())
    inbox = Inbox(node)
    if hasattr(node, "urgent_waiting"):
        node.urgent_waiting = inbox.urgent_waiting
    switch_s = sys.getswitchinterval()
    if hasattr(node, "urgent"):
        # urgent messages are sorted on the bus's callback thread: it must not wait Python's default
        # 5 ms for the node's thread at every message of a flood before it reaches the stop
        sys.setswitchinterval(URGENT_SWITCH_S)
    common = dict(clock=clock, max_payload_bytes=bus_cfg.max_payload_bytes, namespace=bus_cfg.namespace)
    dispatcher = Dispatcher(node, **common) if config is None else LoggedDispatcher(
        node, config, service=os.environ.get("GB_SERVICE") or node.name, source=clock == "wall", **common)
    try:
        return _serve(node, bus_cfg, inbox, dispatcher, tick_hz, stop, ready)
    finally:
        sys.setswitchinterval(switch_s)


def _serve(node: Node, bus_cfg: BusConfig, inbox: Inbox, dispatcher: Dispatcher, tick_hz: float,
           stop: threading.Event, ready: Optional[threading.Event]) -> Dispatcher:
    clock = dispatcher.clock
    flush = getattr(dispatcher, "flush", None)
    next_flush = time.monotonic() + LOG_FLUSH_S
    node_lock = threading.Lock()
    closed = False

    def serve_urgent(item: Item) -> float:
        with node_lock:
            taken = time.monotonic()
            if not closed:
                publish(bus, deliver(dispatcher, item), urgent=True)  # before the node's thread goes on
            return taken

    with Bus(bus_cfg) as bus:
        for topic in node.publishes:
            bus.publisher(topic)
        if hasattr(node, "urgent"):
            for topic in node.publishes:
                bus.publisher(topic, urgent=True)  # a stop's answers: declared before the first stop
            inbox.serve_urgent = serve_urgent
            # a first put waits up to match_timeout for a reader (sim/links may have none): a stop's
            # answer must never wait behind that, so a service with stops waits once, here
            bus.wait_matched(node.publishes, bus.match_timeout)
        for topic in dispatcher.inputs:
            bus.subscribe_topic(topic, inbox.put)
        awaited = [t for t in os.environ.get(AWAIT_HEALTHY_ENV, "").split(",") if t]
        missing = bus.await_health(awaited, AWAIT_HEALTHY_S)
        if missing:
            log.warning("%s: no health token of %s after %.0f s: starting anyway", node.name,
                        ", ".join(missing), AWAIT_HEALTHY_S)
        bus.serve_stats(node.name, lambda: {**dispatcher.stats(), **inbox.stats()})
        bus.declare_health(node.name)
        log.info("%s up: in %s, out %s, clock %s, namespace %s", node.name,
                 list(dispatcher.inputs), list(node.publishes), clock, bus_cfg.namespace)
        if ready is not None:
            ready.set()
        period = 1.0 / tick_hz
        next_tick = time.monotonic()
        wall_ticks = clock == "wall" and node.ticks
        inbox.on_coalesce = dispatcher.coalesce
        while not stop.is_set() and node.exit_code is None:
            timeout = max(0.0, next_tick - time.monotonic()) if wall_ticks else 0.1
            item = inbox.get(timeout=min(timeout, 0.1))
            inbox.wait_urgent_served()  # a stop being answered on the bus's thread goes first
            with node_lock:
                outputs = [] if item is None else deliver(dispatcher, item)
                if wall_ticks and time.monotonic() >= next_tick:
                    next_tick += period
                    outputs += dispatcher.tick(time.time())
                if flush is not None and time.monotonic() >= next_flush:
                    next_flush = time.monotonic() + LOG_FLUSH_S
                    outputs += flush()
            publish(bus, outputs)
        with node_lock:
            closed = True
            outputs = flush(end=True) if flush is not None else []
            node.close()
        publish(bus, outputs)
        log.info("%s down: %s", node.name, dispatcher.stats())
    return dispatcher


def deliver(dispatcher: Dispatcher, item: Item) -> list[tuple[str, bytes]]:
    """Hand one inbox item to the node: a message to its handler, a refused one to its ``refuse``;
    a node with ``refuse`` also answers a message the dispatcher could not decode (the robot
    reports the command id of a command with NaN in it as rejected)."""
    topic, payload, refusal = item
    if refusal is None:
        before = dispatcher.rejected[topic]
        outputs = dispatcher.deliver(topic, payload)
        if dispatcher.rejected[topic] == before:
            return outputs
        refusal = dispatcher.last_rejection or "undecodable"
    return dispatcher.refuse(topic, payload, refusal)


def publish(bus: Bus, outputs, urgent: bool = False) -> None:
    for topic, wire in outputs:
        if topic.startswith(INPUT_LOG + "/"):
            # no wait for a subscriber: without a recorder nobody reads the log, and the recorder
            # is listening before any service starts (compose.yaml)
            bus.publisher(topic).put(wire)
        else:
            bus.put(topic, wire, urgent)


def parse_sets(pairs: Sequence[str]) -> dict:
    """``key=value`` pairs (values parsed as YAML; dotted keys nest) into a mapping."""
    out: dict = {}
    for pair in pairs:
        if "=" not in pair:
            raise ConfigError(f"--set {pair!r}: expected key=value")
        dotted, raw = pair.split("=", 1)
        node = out
        *parents, leaf = dotted.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = yaml.safe_load(raw)
    return out


def deep_merge(base: dict, extra: dict) -> dict:
    merged = dict(base)
    for k, v in extra.items():
        merged[k] = deep_merge(merged[k], v) if isinstance(v, dict) and isinstance(merged.get(k), dict) else v
    return merged


def load_service_config(config_cls: type, path: str | None, sets: Sequence[str], name: str):
    """A service's typed config from an optional YAML file plus ``--set`` overrides."""
    data = read_yaml(path) if path else {}
    data = deep_merge(data, parse_sets(sets))
    return load_struct(config_cls, data, f"{name} config {path or ''}".strip())


def service_parser(name: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"gesturebot service {name}")
    p.add_argument("--config", help="YAML file with this service's settings")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one setting")
    p.add_argument("--bus", help="bus config YAML (default: $GB_BUS_CONFIG or loopback peer)")
    p.add_argument("--namespace", help="key namespace (default gb)")
    p.add_argument("--clock", choices=["sim", "wall"], default=None,
                   help="time base for sources: sim/state stamps or the wall clock (default: the "
                        "node's default_clock, else sim; the simulator itself is a wall-clock source)")
    p.add_argument("--tick-hz", type=float, default=100.0, help="tick rate with --clock wall")
    return p


def main(node_cls: type[Node], config_cls: type, argv: Sequence[str] | None = None,
         attach: Optional[Callable[[Node, BusConfig], ContextManager]] = None) -> int:
    """Run a service from its command line. ``attach(node, bus_cfg)``: what the service's adapter
    runs beside the node (sim_robot: its stop guard); a RuntimeError from it refuses the start."""
    name = node_cls.name
    args = service_parser(name).parse_args(argv)
    setup_logging()
    try:
        config = load_service_config(config_cls, args.config, args.set, name)
        bus_cfg = load_bus_config(args.bus, namespace=args.namespace)
        node = node_cls(config)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"{name}: refusing to start: {exc}", file=sys.stderr)
        return 2
    serve = getattr(node, "serve", None)
    if callable(serve):  # a service that is not plain dispatch (recorder, viewer) brings its own adapter
        return int(serve(bus_cfg) or 0)
    clock = args.clock or getattr(node_cls, "default_clock", "sim")
    with contextlib.ExitStack() as beside:
        if attach is not None:
            try:
                beside.enter_context(attach(node, bus_cfg))
            except RuntimeError as exc:
                print(f"{name}: refusing to start: {exc}", file=sys.stderr)
                node.close()
                return 1
        run(node, bus_cfg, clock=clock, tick_hz=args.tick_hz, config=config)
    return node.exit_code or 0


def data_dir() -> Path:
    """The project's data/ folder (shipped templates, weights, scenes)."""
    return Path(os.environ.get("GB_DATA", Path(__file__).resolve().parent.parent / "data"))
