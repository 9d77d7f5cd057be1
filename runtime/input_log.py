"""The input log a dispatch service publishes (schemas/replay.py): a Dispatcher that notes every
input it handles, by digest, with the digests of what the node published in reply, and hands out
the log batch ahead of those outputs. Used by the Zenoh adapter (runtime/service.py) and the
in-process closed loop when it records; ``gesturebot replay --check`` reads it back
(pipelines/replay_check.py)."""
from __future__ import annotations

import hashlib
import sys
import uuid
from typing import Optional

import msgspec

from schemas.keys import INPUT_LOG, input_log_topic
from schemas.replay import InputLog, NodeStart, Published, Step

from .codec import encode
from .node import Dispatcher, Node
from .provenance import code_version, data_hashes
from .run_state import restart_state

Wire = tuple[str, bytes]


def digest(payload: bytes) -> str:
    """What a step names a message by: BLAKE2b-64 of its wire bytes (hex)."""
    return hashlib.blake2b(payload, digest_size=8).hexdigest()


def type_path(cls: type) -> str:
    """``module:Class``, importable elsewhere (a class of ``python -m MODULE`` is MODULE's)."""
    module = cls.__module__
    if module == "__main__":
        spec = getattr(sys.modules["__main__"], "__spec__", None)
        module = spec.name if spec is not None else module
    return f"{module}:{cls.__qualname__}"


def node_start(node: Node, config: msgspec.Struct, clock: str, source: bool) -> NodeStart:
    data = msgspec.to_builtins(config)
    strings = [v for v in _leaves(data) if isinstance(v, str)]
    return NodeStart(node=type_path(type(node)), config_type=type_path(type(config)),
                     config=msgspec.json.encode(data).decode(), clock=clock, source=source,
                     code_version=code_version(), data=data_hashes(strings),
                     run_state=None if source else restart_state(node.name))


def _leaves(data):
    if isinstance(data, dict):
        for v in data.values():
            yield from _leaves(v)
    elif isinstance(data, list):
        for v in data:
            yield from _leaves(v)
    else:
        yield data


class LoggedDispatcher(Dispatcher):
    """A Dispatcher whose outputs are preceded by the input log batch that lists them.

    Steps without outputs wait in the batch until one has outputs, ``MAX_STEPS`` have gathered,
    or the adapter calls ``flush`` (on an idle timer, and with ``end=True`` at shutdown). A source
    (wall clock, or driven by the closed loop) logs only its start: its outputs are the run's
    inputs, never regenerated."""

    MAX_STEPS = 256

    def __init__(self, node: Node, config: msgspec.Struct, service: Optional[str] = None,
                 clock: str = "sim", source: bool = False, instance: Optional[str] = None, **kwargs) -> None:
        super().__init__(node, clock=clock, **kwargs)
        self.service = service or node.name
        self.instance = instance or uuid.uuid4().hex[:16]
        self.source = source
        self.start: Optional[NodeStart] = node_start(node, config, clock, source)
        self.batch = 0
        self.steps: list[Step] = []

    def deliver(self, topic: str, payload: bytes) -> list[Wire]:
        refused = self.rejected[topic]
        out = super().deliver(topic, payload)
        if self.source or self.rejected[topic] > refused:
            # a refused input changes nothing (and a flood of garbage must not flood the log)
            return out
        self.steps.append(Step(topic=topic, digest=digest(payload),
                               outputs=[Published(topic=t, digest=digest(w)) for t, w in out]))
        if out or len(self.steps) >= self.MAX_STEPS:
            return self.flush() + out
        return out

    def flush(self, end: bool = False) -> list[Wire]:
        """The pending batch (with the start record, the first time), or nothing when there is none.
        A lifetime that has not handled an input yet publishes nothing (a source: its start)."""
        announce = self.source and self.start is not None
        if not (self.steps or announce or (end and self.batch > 0)):
            return []
        batch = InputLog(service=self.service, instance=self.instance, batch=self.batch, start=self.start,
                         steps=self.steps, end=end)
        self.batch += 1
        self.start, self.steps = None, []
        self.sent[INPUT_LOG] += 1
        return [(input_log_topic(self.service), encode(batch))]
