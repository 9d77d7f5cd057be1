"""The input log: what each node consumed, in its own order, so that a live run replays exactly.

On a live bus every subscriber sees the messages of different keys in its own interleaving, so
the order a recorder saw is not the order a node saw. Every dispatch service therefore publishes
``<ns>/input_log``: the sequence of inputs it handled, each named by the digest of its wire bytes,
with the digests of what it published in reply. A batch goes out before the outputs it lists, so
a recording never holds an output whose cause it lacks. The first batch of a node's lifetime
(``instance``) carries ``start``: what a replay needs to rebuild that node exactly.
"""
from __future__ import annotations

from typing import Literal, Optional


from .base import Message, Record


class Published(Record):
    """One output of a step: its topic and the digest of its wire bytes."""

    topic: str
    digest: str


class Step(Record):
    """One input a node handled (a ``sim/state`` includes the tick it drives) and what it published."""

    topic: str
    digest: str                      # BLAKE2b-64 of the wire bytes, hex (runtime.input_log.digest)
    outputs: list[Published] = []


class NodeStart(Record):
    """How a node's lifetime began: enough to build the same node again."""

    node: str                        # "module:Class" of the node
    config_type: str                 # "module:Class" of its config struct
    config: str                      # the resolved config, JSON
    clock: Literal["sim", "wall", "none"]
    source: bool                     # driven by the outside world or a wall clock: not replayable
    code_version: str                # git describe, else the package version
    data: dict[str, str] = {}        # data file -> SHA-256 (hex, 16 digits) of the files it may read
    run_state: Optional[dict[str, str]] = None  # restart-state file -> the text it started from; None: outside a run


class InputLog(Message, kw_only=True):
    """A batch of a node's input log. ``stamp`` is unused (0): each step's place in time is its
    input's. Batches of one instance are numbered from 0; ``end`` marks a lifetime closed cleanly."""

    service: str                     # compose service name (GB_SERVICE), else the node's name
    instance: str                    # one per node lifetime (process start, or closed-loop run)
    batch: int
    start: Optional[NodeStart] = None
    steps: list[Step] = []
    end: bool = False
