"""``gesturebot bench stop_ack [--stops N] [--loads idle,flood,hostile,teleop] [--no-guard] [--json]``:
how long a stop waits for its acknowledgement while the bus is busy.

sim_robot runs as its own process (``python -m services.sim_robot``, wall clock, loopback) and a
second process loads it without pause for the whole run:

- ``idle``: no load (the reference);
- ``flood``: valid MoveTo on robot/cmd back to back, each with a new id (every one preempts the
  last, the queue is full, the rest are refused at once);
- ``hostile``: the hostile payloads of pipelines/hostile.py on robot/cmd back to back (deep
  nesting, huge declared lengths, ext types, bad versions, boundary numbers);
- ``teleop``: a RobotTeleop stream at 1 kHz toward targets across the box.

This process sends a stop every 50-250 ms, in turn on the two ways there are, and measures, in wall
time, the stop's put to its ``succeeded`` robot/state received here (ack):

- ``robot/stop``: a StopRequest on the safety channel (the stop key, any authorised station), acked
  under its id ``stop:<station>@<stamp>``; with the robot's stop guard (services/sim_robot/
  stop_guard.py, on by default) the guard's process answers it; ``--no-guard`` runs the robot
  without one (``stop_guard=false``), so the robot's process answers it among the load;
- ``robot/cmd``: a RobotCommand ``Stop`` inside the command stream (the executor's), which the
  robot's process answers (its urgent path); the robot's stats (the ``urgent_path`` entry of
  ``gesturebot ps``) split those stops into the time inside the robot's process (callback -> its
  state published) and the rest (the bus, both ways).
"""
from __future__ import annotations

import argparse
import contextlib
import os
import random
import subprocess
import sys
import threading
import time
from typing import Iterator, Optional

import msgspec
import numpy as np

from pipelines.bench._report import emit, percentiles, table
from runtime.codec import encode
from schemas.robot import CommandStatus, MoveTo, RobotCommand, RobotTeleop, Stop, StopRequest

LOADS = ("idle", "flood", "hostile", "teleop")
CHANNELS = ("robot/stop", "robot/cmd")


class _StatePeek(msgspec.Struct):
    dq: list[float] = []
    command: Optional[CommandStatus] = None


state_peek = msgspec.msgpack.Decoder(_StatePeek)  # a client that must keep up with thousands of states


def bus_config(port: int):
    from runtime.config import load_bus_config

    return load_bus_config(namespace=f"gbstop{random.randrange(1 << 30)}", port=port)


def _env(bus_cfg) -> dict:
    return dict(os.environ, GB_NAMESPACE=bus_cfg.namespace, GB_PORT=str(bus_cfg.port))


@contextlib.contextmanager
def robot_process(bus_cfg, bus, guard: bool = True) -> Iterator[subprocess.Popen]:
    """sim_robot (scene ``stack``, no snapshot; with its stop guard unless ``guard`` is False) in its
    own process on ``bus_cfg``, up and subscribed once this yields."""
    service = subprocess.Popen([sys.executable, "-m", "services.sim_robot", "--set", "scene=stack",
                                "--set", "snapshot=''", "--set", f"stop_guard={str(guard).lower()}"],
                               env=_env(bus_cfg), stderr=subprocess.DEVNULL)
    try:
        deadline = time.perf_counter() + 60
        while "sim_robot" not in bus.alive(timeout=0.5):
            if time.perf_counter() > deadline or service.poll() is not None:
                raise RuntimeError("sim_robot did not come up")
        bus.wait_matched(["robot/cmd"], 5.0)
        yield service
    finally:
        service.terminate()
        service.wait(30)


def generate(kind: str) -> None:
    """Load the robot until killed (the load process's body: ``--generate KIND``)."""
    from pipelines.hostile import hostile
    from runtime.bus import Bus
    from runtime.config import load_bus_config
    from schemas.examples import SAMPLES

    rng = np.random.default_rng(0)
    with Bus(load_bus_config()) as bus:
        if kind == "flood":
            points = rng.uniform((0.35, -0.3, 0.1), (0.65, 0.3, 0.4), (1000, 3)).tolist()
            for i in range(1 << 62):
                bus.put("robot/cmd", encode(RobotCommand(id=f"load{i}", op=MoveTo(position=tuple(points[i % 1000])))))
        elif kind == "hostile":
            payloads = [p for _, p, _ in hostile("robot/cmd", SAMPLES["robot/cmd"], random.Random(0), 2000)]
            for i in range(1 << 62):
                bus.put("robot/cmd", payloads[i % len(payloads)])
        elif kind == "teleop":
            for i in range(1 << 62):
                target = (0.5 + 0.15 * np.sin(i / 300), 0.3 * np.cos(i / 200), 0.25)
                bus.put("robot/teleop", encode(RobotTeleop(seq=i, ee_target=target, yaw=0.0)))
                time.sleep(0.001)


@contextlib.contextmanager
def load_process(kind: str, bus_cfg) -> Iterator[None]:
    if kind == "idle":
        yield
        return
    gen = subprocess.Popen([sys.executable, "-m", "pipelines.bench.stop_ack", "--generate", kind],
                           env=_env(bus_cfg), stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)  # the load under way
        yield
    finally:
        gen.kill()
        gen.wait(30)


STATION = "stop_ack bench"


def stop_message(channel: str, k: int) -> tuple[str, str, bytes]:
    """(topic, the id its ack carries, payload) of the ``k``-th stop sent on ``channel``."""
    if channel == "robot/stop":
        req = StopRequest(stamp=float(k), station=STATION)
        return channel, req.command_id, encode(req)
    return channel, f"ack{k}", encode(RobotCommand(id=f"ack{k}", op=Stop()))


def measure(kind: str, stops: int, port: int, seed: int = 0, guard: bool = True) -> list[dict]:
    """``stops`` stops on each channel (in turn) under load ``kind``: ack latency (wall ms) per
    channel, and the robot's own share for the robot/cmd stops."""
    from runtime.bus import Bus

    bus_cfg = bus_config(port)
    rng = random.Random(seed)
    acked: dict[str, float] = {}
    awaited = {"id": "", "event": threading.Event()}  # the stop waited for now
    states = [0]
    lock = threading.Lock()

    def on_state(_, payload: bytes) -> None:
        states[0] += 1
        cmd = state_peek.decode(payload).command
        if cmd is not None and cmd.state == "succeeded" and cmd.id not in acked:
            with lock:
                acked.setdefault(cmd.id, time.perf_counter())
            if cmd.id == awaited["id"]:
                awaited["event"].set()

    latencies: dict[str, list[float]] = {c: [] for c in CHANNELS}
    lost = dict.fromkeys(CHANNELS, 0)
    with Bus(bus_cfg) as bus:
        bus.subscribe_topic("robot/state", on_state)
        for topic in ("sim/state", "sim/links", "sim/geometry"):  # as the recorder does: the robot's
            bus.subscribe_topic(topic, lambda *_: None)         # first puts need not wait for a reader
        with robot_process(bus_cfg, bus, guard), load_process(kind, bus_cfg):
            bus.wait_matched(["robot/stop"], 5.0)
            states0, w0 = states[0], time.perf_counter()
            for k in range(2 * stops):
                channel = CHANNELS[k % 2]
                time.sleep(rng.uniform(0.05, 0.25))
                topic, ack_id, payload = stop_message(channel, k)
                awaited["event"].clear()
                awaited["id"] = ack_id
                t0 = time.perf_counter()
                bus.put(topic, payload)
                awaited["event"].wait(5.0)
                if ack_id in acked:
                    latencies[channel].append((acked[ack_id] - t0) * 1000)
                else:
                    lost[channel] += 1
            rate = (states[0] - states0) / (time.perf_counter() - w0)
            stats = bus.query_stats("sim_robot", timeout=2.0) or {}
    guard_stats = stats.get("status", {}).get("stop_guard", {})
    common = {"load": kind, "stops": stops, "guard": guard, "robot_states_per_s": round(rate),
              "inbox": stats.get("inbox", {}), "rejected": stats.get("rejected", {})}
    return [dict(common, channel=c, acked=len(latencies[c]), lost=lost[c], ack_ms=percentiles(latencies[c]),
                 inside_robot=stats.get("urgent_path", {}) if c == "robot/cmd" else {},
                 inside_guard=guard_stats if c == "robot/stop" else {}) for c in CHANNELS]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="gesturebot bench stop_ack")
    ap.add_argument("--stops", type=int, default=100, help="stops per load")
    ap.add_argument("--loads", default=",".join(LOADS), help=f"comma-separated, of {', '.join(LOADS)}")
    ap.add_argument("--port", type=int, default=17490)
    ap.add_argument("--no-guard", action="store_true", help="the robot without its stop guard (stop_guard=false)")
    ap.add_argument("--generate", choices=LOADS[1:], help=argparse.SUPPRESS)  # the load process
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.generate:
        generate(args.generate)
        return 0
    loads = [x for x in args.loads.split(",") if x]
    unknown = sorted(set(loads) - set(LOADS))
    if unknown:
        ap.error(f"unknown load(s) {unknown}: choose from {', '.join(LOADS)}")
    runs = [r for i, kind in enumerate(loads) for r in measure(kind, args.stops, args.port + i, guard=not args.no_guard)]
    rows = [[r["load"], r["channel"], r["stops"], r["acked"], r["ack_ms"]["p50"], r["ack_ms"]["p99"], r["ack_ms"]["max"],
             *[r["inside_robot"].get(k, {}).get(q) for k in ("total", "wait") for q in ("p50", "max")],
             r["inside_guard"].get("p50"), r["inside_guard"].get("max"),
             r["robot_states_per_s"],
             r["inbox"].get("overflow", 0), sum(r["rejected"].values())] for r in runs]
    text = table(["load", "stop on", "stops", "acked", "ack p50 ms", "p99", "max", "in robot p50 ms", "max", "waited p50",
                  "max", "in guard p50 ms", "max", "robot/state /s", "queue full", "undecodable"], rows,
                 f"stop put -> its succeeded robot/state received (wall clock, loopback; robot/stop answered by "
                 f"{'the robot itself: no stop guard' if args.no_guard else 'the stop guard'}); in robot (robot/cmd "
                 f"stops): callback -> its state published; waited: callback -> the node free (its control cycle); "
                 f"in guard (robot/stop): the guard's callback -> its answer published")
    result = {"runs": runs}
    emit(result, args.json, text)
    return 0 if all(r["lost"] == 0 for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
