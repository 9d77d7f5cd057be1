"""The whole pipeline in one process, in lock-step with the simulator's clock.

The simulator advances a fixed slice of sim time; whatever it publishes is routed, first in first
out, through every node subscribing the topic (as wire bytes, through the same Dispatcher the
Zenoh adapter uses), and their outputs onward, robot commands back to the simulator included,
until nothing is left; then the next slice. Deterministic for a seed, faster than real time, and
what scenario tests, the demo and the experiments run on.
"""
from __future__ import annotations

from typing import Callable, Iterable, Optional

from pipelines.engines.lockstep import Router
from runtime.codec import encode
from runtime.input_log import LoggedDispatcher
from runtime.node import Dispatcher, Node

Wire = tuple[str, bytes]


class ClosedLoop:
    """``configs`` (node -> the config it was built with) makes every node publish its input log
    (runtime/input_log.py) for the tap to record, as the services do live, so that a recording of
    the loop replays with ``gesturebot replay --check``; nodes added later may be given theirs
    the same way (``loop.configs[node] = config``)."""

    def __init__(self, sim: Node, nodes: Iterable[Node], slice_s: float = 0.01,
                 tap: Optional[Callable[[float, str, bytes], None]] = None,
                 configs: Optional[dict[Node, object]] = None) -> None:
        self.sim = sim
        self.slice_s = slice_s
        self.tap = tap  # sees every message (sim time, topic, payload): recorder, trace
        self.configs = configs
        self.dispatchers: list[Dispatcher] = []
        self.router = Router()
        self.add(sim, clock="none")
        for node in nodes:
            self.add(node)

    @property
    def now(self) -> float:
        return self.sim.time

    def add(self, node: Node, clock: str = "sim") -> Dispatcher:
        if self.configs is None:
            d = Dispatcher(node, clock=clock)
        else:
            # the simulator is the loop's clock, advanced by the loop itself: a source;
            # instance names count lifetimes, so two runs of a seed record the same bytes
            d = LoggedDispatcher(node, self.configs[node], clock=clock, source=clock == "none",
                                 instance=f"{node.name}-{len(self.dispatchers)}")
        self.dispatchers.append(d)
        self.router.add(d)
        return d

    def publish(self, topic: str, msg) -> None:
        """Inject a message as if some service had published it."""
        self.route([(topic, encode(msg))])

    def route(self, wire: Iterable[Wire]) -> None:
        tap = self.tap
        self.router.route(wire, None if tap is None else (lambda topic, payload, _: tap(self.now, topic, payload)))

    def step(self) -> None:
        self.route((t, encode(m)) for t, m in self.sim.advance(self.slice_s))

    def run_until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Step until ``done()`` or ``timeout_s`` of sim time; whether it came true."""
        end = self.now + timeout_s
        while not done():
            if self.now >= end:
                return False
            self.step()
        return True

    def close(self) -> None:
        for d in self.dispatchers:
            if isinstance(d, LoggedDispatcher):
                self.route(d.flush(end=True))
            d.node.close()
