"""``gesturebot replay --check``: every node of a recording run again on exactly what it consumed.

Each dispatch service publishes its input log (schemas/replay.py): per lifetime, how the node was
built (node and config types, resolved config, clock, code version, data hashes, the restart state
it started from) and every input it handled, in its own order, named by digest, with the digests of
what it published in reply. A check rebuilds each lifetime's node in-process, feeds it those inputs
(their bytes found in the recording by digest) through the same Dispatcher the adapter uses, and
compares every output, byte for byte, with the recorded one it logged. The order in which the
recorder happened to receive messages plays no part, so live runs check as exactly as in-process
ones. Sources (wall-clock services, the closed loop's simulator) log only their start: their
recorded outputs are the run's inputs.

An output the log names but the recording lacks (the last moments of a killed service or
recorder) is checked by digest instead. An input the recording lacks ends that lifetime's check:
at the very end of a killed lifetime or a truncated recording that is expected; anywhere else it
fails the check.
"""
from __future__ import annotations

import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from typing import Callable, Iterable, Optional

import msgspec

from runtime.codec import decode
from runtime.input_log import digest
from runtime.node import Dispatcher, Node
from schemas.keys import INPUT_LOG
from schemas.replay import InputLog, NodeStart

from .recording import Recorded, describe, problem, to_builtins

NodeFactory = Callable[[str, NodeStart], Node]
ALLOWED_PACKAGES = ("services", "tests")  # a recording may name node types from these only


class CheckError(Exception):
    """A recording that cannot be checked at all (one line)."""


@dataclass
class Lifetime:
    """One lifetime (process run, or closed-loop run) of one service, from its input log."""

    service: str
    instance: str
    first_time: int
    start: Optional[NodeStart] = None
    batches: dict[int, tuple[int, InputLog]] = field(default_factory=dict)  # batch -> (log time, log)
    ended: bool = False

    @property
    def steps(self) -> int:
        return sum(len(log.steps) for _, log in self.batches.values())


@dataclass
class Index:
    """A recording, read once: payloads by (topic, digest), input logs by lifetime."""

    payloads: dict[tuple[str, str], bytes] = field(default_factory=dict)
    first_seen: dict[tuple[str, str], int] = field(default_factory=dict)
    lifetimes: dict[tuple[str, str], Lifetime] = field(default_factory=dict)
    bad_logs: list[str] = field(default_factory=list)
    bad_messages: list[str] = field(default_factory=list)   # undecodable inputs, one line each
    messages: int = 0
    first_time: int = 0
    last_time: int = 0
    truncated: bool = False

    def add(self, m: Recorded) -> None:
        self.messages += 1
        if self.messages == 1:
            self.first_time = m.log_time
        self.last_time = max(self.last_time, m.log_time)
        if m.topic is None:
            return
        if m.topic == INPUT_LOG:
            self._add_log(m)
            return
        k = (m.topic, digest(m.payload))
        if k not in self.payloads:
            self.payloads[k] = m.payload
            self.first_seen[k] = m.log_time
            why = problem(m.topic, m.payload)
            if why is not None:  # live, its subscribers refused it; in replay they must do the same
                self.bad_messages.append(f"{m.key} at {self.seconds(m.log_time):.3f} s: {why}")

    def _add_log(self, m: Recorded) -> None:
        try:
            log = decode(m.payload, InputLog)
        except Exception as exc:  # a damaged log batch: reported, its lifetime cannot be checked past it
            self.bad_logs.append(f"input log message at {self.seconds(m.log_time):.3f} s: "
                                 f"{type(exc).__name__}: {exc}")
            return
        lt = self.lifetimes.setdefault((log.service, log.instance), Lifetime(log.service, log.instance, m.log_time))
        if log.start is not None:
            lt.start = log.start
        lt.batches[log.batch] = (m.log_time, log)
        lt.ended = lt.ended or log.end

    def seconds(self, log_time: int) -> float:
        return (log_time - self.first_time) / 1e9


@dataclass
class Divergence:
    service: str
    lifetime: int                 # 1-based, of this service's lifetimes
    step: int                     # 1-based, of the lifetime's inputs
    input: str                    # what the input was (topic, summary, time)
    output: str                   # which output differs ("deixis #88")
    field: str = ""               # first differing field
    recorded_value: str = ""
    regenerated_value: str = ""
    recorded: str = ""            # both messages as JSON
    regenerated: str = ""


@dataclass
class NodeResult:
    service: str
    lifetimes: int = 0
    inputs: int = 0
    compared: Counter = field(default_factory=Counter)   # topic -> outputs identical byte for byte
    outputs: Counter = field(default_factory=Counter)    # topic -> outputs replayed so far (numbering)
    by_digest: int = 0            # outputs the recording lacks, matched by digest
    rejected: int = 0             # inputs the node refused (also live: same count)
    notes: list[str] = field(default_factory=list)
    failure: str = ""             # why the check of this node failed (other than a divergence)
    divergence: Optional[Divergence] = None
    skipped: str = ""             # why it was not checked at all

    @property
    def ok(self) -> bool:
        return not self.failure and self.divergence is None and not self.skipped


@dataclass
class Report:
    nodes: list[NodeResult]
    sources: dict[str, str]       # service -> why its outputs are inputs
    index: Index
    data_changes: list[str] = field(default_factory=list)  # data files that differ from the recorded run's

    @property
    def compared(self) -> int:
        """Outputs compared byte for byte (those matched by digest only are not counted)."""
        return sum(sum(n.compared.values()) for n in self.nodes)

    @property
    def ok(self) -> bool:
        checked = [n for n in self.nodes if not n.skipped]
        return bool(checked) and all(n.ok for n in checked) and self.compared > 0 and not self.index.bad_logs


# ----------------------------------------------------------------------------- reading


def index_recording(messages: Iterable[Recorded]) -> Index:
    index = Index()
    for m in messages:
        index.add(m)
    return index


# ----------------------------------------------------------------------------- building nodes


def _import_type(path: str) -> type:
    import importlib

    module, _, name = path.partition(":")
    if module.split(".", 1)[0] not in ALLOWED_PACKAGES:
        raise CheckError(f"the recording names {path!r}: node and config types come from "
                         f"{', '.join(ALLOWED_PACKAGES)} only")
    try:
        obj = importlib.import_module(module)
        for part in name.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise CheckError(f"{path} is not in this checkout: {exc}") from None
    return obj


def node_from_start(service: str, start: NodeStart) -> Node:
    """The node a lifetime ran, built as it was: its type and its recorded, resolved config."""
    node_cls, config_cls = _import_type(start.node), _import_type(start.config_type)
    if not (isinstance(node_cls, type) and issubclass(node_cls, Node)):
        raise CheckError(f"{start.node} is not a node")
    try:
        config = msgspec.json.decode(start.config.encode(), type=config_cls)
    except (msgspec.DecodeError, msgspec.ValidationError, ValueError) as exc:
        raise CheckError(f"{service}: its recorded config does not fit {start.config_type} here: {exc}") from None
    return node_cls(config)


def node_from_compose(compose) -> NodeFactory:
    """Nodes built from a compose file's command lines instead (``-f``: check a changed pipeline
    against the recording)."""
    from .engines.lockstep import nodes_from_compose

    def build(service: str, start: NodeStart) -> Node:
        plan = nodes_from_compose(compose, only=[service])
        if not plan.nodes:
            raise CheckError(f"{service}: {plan.skipped.get(service, 'not in the compose file')}")
        return plan.nodes[0].node

    return build


# ----------------------------------------------------------------------------- comparing


def first_difference(a, b, path: str = "") -> Optional[tuple[str, object, object]]:
    """The first field (JSON-ish path) where two decoded messages differ, with both values."""
    if type(a) is not type(b) and not (isinstance(a, (int, float)) and isinstance(b, (int, float))):
        return path or "(message)", a, b
    if isinstance(a, dict):
        for k in list(a) + [k for k in b if k not in a]:
            sub = f"{path}.{k}" if path else str(k)
            if k not in a or k not in b:
                return sub, a.get(k, "<absent>"), b.get(k, "<absent>")
            found = first_difference(a[k], b[k], sub)
            if found:
                return found
        return None
    if isinstance(a, list):
        for i, (x, y) in enumerate(zip(a, b)):
            found = first_difference(x, y, f"{path}[{i}]")
            if found:
                return found
        if len(a) != len(b):
            i = min(len(a), len(b))
            return f"{path}[{i}]", a[i] if i < len(a) else "<absent>", b[i] if i < len(b) else "<absent>"
        return None
    return None if a == b else (path or "(message)", a, b)


def summary(topic: str, payload: bytes) -> str:
    """A message in a few words: its topic, seq and stamp when it has them."""
    data = to_builtins(topic, payload)
    if not isinstance(data, dict):
        return topic
    parts = [topic] + [f"{k} {data[k]!r}" for k in ("seq", "id", "stamp") if k in data]
    return " ".join(parts)


def _clip(text: str, limit: int = 2000) -> str:
    return text if len(text) <= limit else text[:limit] + f"... ({len(text)} characters)"


def divergence(service: str, lifetime: int, step: int, input_text: str, topic: str, index: int,
               recorded: Optional[bytes], regenerated: Optional[bytes]) -> Divergence:
    d = Divergence(service, lifetime, step, input_text, f"{topic} #{index}")
    a = to_builtins(topic, recorded) if recorded is not None else "<not published live>"
    b = to_builtins(topic, regenerated) if regenerated is not None else "<not regenerated>"
    found = first_difference(a, b)
    if found is None:  # same values, other bytes (encoding): show where the bytes part
        at = next(i for i, (x, y) in enumerate(zip(recorded + b"\0", regenerated + b"\1")) if x != y)
        found = (f"(wire byte {at})", recorded[at:at + 16].hex(), regenerated[at:at + 16].hex())
    d.field, d.recorded_value, d.regenerated_value = found[0], repr(found[1]), repr(found[2])
    d.recorded = _clip(describe(topic, recorded)) if recorded is not None else str(a)
    d.regenerated = _clip(describe(topic, regenerated)) if regenerated is not None else str(b)
    return d


# ----------------------------------------------------------------------------- replaying


class Progress:
    """``report(done, total)`` at most every ``period_s`` of wall time (a long check shows it runs)."""

    def __init__(self, total: int, report: Optional[Callable[[int, int, str], None]], period_s: float = 2.0):
        self.total, self.report, self.period_s = total, report, period_s
        self.done = 0
        self.next = time.monotonic() + period_s

    def step(self, service: str) -> None:
        self.done += 1
        if self.report is not None and self.done % 256 == 0 and time.monotonic() >= self.next:
            self.next = time.monotonic() + self.period_s
            self.report(self.done, self.total, service)


def check_lifetime(lt: Lifetime, number: int, index: Index, build: NodeFactory, namespace: str,
                   result: NodeResult, progress: Progress) -> None:
    from runtime.run_state import restored_state

    start = lt.start
    node_name = _import_type(start.node).name
    with restored_state(node_name, start.run_state, namespace):
        node = build(lt.service, start)
        dispatcher = Dispatcher(node, clock=start.clock, namespace=namespace)
        try:
            _replay_steps(lt, number, index, dispatcher, result, progress)
        finally:
            node.close()
    result.rejected += sum(dispatcher.rejected.values())


def _replay_steps(lt: Lifetime, number: int, index: Index, dispatcher: Dispatcher, result: NodeResult,
                  progress: Progress) -> None:
    last_batch = max(lt.batches)
    step_no = 0
    for b in range(last_batch + 1):
        if b not in lt.batches:
            result.failure = (f"lifetime {number}: batch {b} of its input log is not in the recording "
                              f"(the recorder lost it): the check stops there")
            return
        log_time, log = lt.batches[b]
        tail = (not lt.ended and b == last_batch) or (index.truncated and log_time >= index.last_time - 10**9)
        for step in log.steps:
            step_no += 1
            progress.step(lt.service)
            payload = index.payloads.get((step.topic, step.digest))
            if payload is None:
                where = f"lifetime {number}: input #{step_no} ({step.topic}, digest {step.digest})"
                if tail:
                    result.notes.append(f"{where} is not in the recording (its end was cut short): checked up to it")
                else:
                    result.failure = f"{where} is not in the recording: the check stops there"
                return
            result.inputs += 1
            when = f"recorded at {index.seconds(index.first_seen[(step.topic, step.digest)]):.3f} s"
            try:
                out = dispatcher.deliver(step.topic, payload)
            except Exception as exc:  # live, the same would have killed the service before logging
                result.failure = (f"lifetime {number}: input #{step_no} ({summary(step.topic, payload)}, {when}) "
                                  f"raised {type(exc).__name__}: {exc}")
                return
            for i in range(max(len(out), len(step.outputs))):
                gen_topic, gen = out[i] if i < len(out) else (None, None)
                pub = step.outputs[i] if i < len(step.outputs) else None
                topic = pub.topic if pub is not None else gen_topic
                result.outputs[topic] += 1
                recorded = index.payloads.get((topic, pub.digest)) if pub is not None else None
                if gen is not None and pub is not None and gen_topic == pub.topic:
                    if recorded is None and digest(gen) == pub.digest:
                        result.by_digest += 1   # lost on the way to the recorder; the digest matches
                        continue
                    if recorded == gen:
                        result.compared[topic] += 1
                        continue
                result.divergence = divergence(
                    lt.service, number, step_no, f"{summary(step.topic, payload)}, {when}", topic,
                    result.outputs[topic], recorded if pub is not None else None,
                    gen if gen_topic == topic else None)
                if pub is not None and recorded is None:
                    result.divergence.recorded = f"<not in the recording; published with digest {pub.digest}>"
                return


def run_check(messages: Iterable[Recorded], namespace: str, truncated: bool = False,
              build: NodeFactory = node_from_start, services: Optional[set[str]] = None,
              exclude: Iterable[str] = (), progress: Optional[Callable[[int, int, str], None]] = None) -> Report:
    """Check every replayable lifetime of a recording (``messages`` in any order)."""
    index = index_recording(messages)
    index.truncated = truncated
    if not index.lifetimes and not index.bad_logs:
        raise CheckError("the recording holds no input log (recorded by an older gesturebot, or by a tool "
                         "that is not one): nothing to replay exactly")
    by_service: dict[str, list[Lifetime]] = defaultdict(list)
    for lt in sorted(index.lifetimes.values(), key=lambda lt: lt.first_time):
        by_service[lt.service].append(lt)
    sources: dict[str, str] = {}
    results: list[NodeResult] = []
    todo: list[tuple[NodeResult, int, Lifetime]] = []
    for service, lifetimes in by_service.items():
        if any(lt.start is not None and lt.start.source for lt in lifetimes):
            sources[service] = "source (" + lifetimes[0].start.clock.replace("none", "the loop's clock") + ")"
            continue
        result = NodeResult(service, lifetimes=len(lifetimes))
        results.append(result)
        if service in exclude:
            result.skipped = "--source: its outputs stand in from the recording"
        elif services is not None and service not in services:
            result.skipped = "not in --services"
        for number, lt in enumerate(lifetimes, 1):
            if result.skipped:
                break
            if lt.start is None or 0 not in lt.batches:
                result.notes.append(f"lifetime {number}: began before the recording (its start is not "
                                    f"recorded): not checked")
                continue
            todo.append((result, number, lt))
    meter = Progress(sum(lt.steps for _, _, lt in todo), progress)
    for result, number, lt in todo:
        if result.failure or result.divergence:
            continue
        try:
            check_lifetime(lt, number, index, build, namespace, result, meter)
        except CheckError as exc:
            result.failure = str(exc)
        except Exception as exc:  # the node cannot even be built here (missing data file, ...)
            result.failure = f"lifetime {number}: cannot build the node: {type(exc).__name__}: {exc}"
    for result in results:
        if not result.skipped and not result.failure and not result.divergence and not result.inputs:
            result.skipped = "; ".join(result.notes) or "none of its recorded lifetimes handled an input"
    return Report(results, sources, index, data_changes([lt.start for _, _, lt in todo]))


def data_changes(starts: Iterable[NodeStart]) -> list[str]:
    """The data files whose hash here differs from the one a recorded lifetime started with."""
    from runtime.provenance import data_hashes

    starts = list(starts)
    here = data_hashes({name for start in starts for name in start.data})
    return sorted({f"{name}: {'missing here' if name not in here else 'changed'}"
                   for start in starts for name, h in start.data.items() if here.get(name) != h})
