"""``gesturebot bench stop_ack [--stops N] [--loads idle,flood,hostile,teleop] [--json]``: how long a
stop waits for its acknowledgement while the bus is busy.

sim_robot runs as its own process (``python -m services.sim_robot``, wall clock, loopback) and a
second process loads it without pause for the whole run:

- ``idle``: no load (the reference);
- ``flood``: valid MoveTo on robot/cmd back to back, each with a new id (every one preempts the
  last, the queue is full, the rest are refused at once);
- ``hostile``: the hostile payloads of pipelines/hostile.py on robot/cmd back to back (deep
  nesting, huge declared lengths, ext types, bad versions, boundary numbers);
- ``teleop``: a RobotTeleop stream at 1 kHz toward targets across the box.

This process publishes a Stop every 50-250 ms and measures, in wall time, the stop's put to its
``succeeded`` robot/state received here (ack); the robot's own stats (the ``urgent_path`` entry of
``gesturebot ps``) split that into the time inside the robot's process (stop callback -> its state
published) and the rest (the bus, both ways).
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
from schemas.robot import CommandStatus, MoveTo, RobotCommand, RobotTeleop, Stop

LOADS = ("idle", "flood", "hostile", "teleop")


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
def robot_process(bus_cfg, bus) -> Iterator[subprocess.Popen]:
    """sim_robot (scene ``stack``, no snapshot) in its own process on ``bus_cfg``, up and
    subscribed once this yields."""
    service = subprocess.Popen([sys.executable, "-m", "services.sim_robot", "--set", "scene=stack",
                                "--set", "snapshot=''"], env=_env(bus_cfg), stderr=subprocess.DEVNULL)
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


def measure(kind: str, stops: int, port: int, seed: int = 0) -> dict:
    """``stops`` stops under load ``kind``: ack latency (wall ms) and the robot's own share of it."""
    from runtime.bus import Bus

    bus_cfg = bus_config(port)
    rng = random.Random(seed)
    acked: dict[str, float] = {}
    states = [0]
    lock = threading.Lock()

    def on_state(_, payload: bytes) -> None:
        states[0] += 1
        cmd = state_peek.decode(payload).command
        if cmd is not None and cmd.id.startswith("ack") and cmd.state == "succeeded":
            with lock:
                acked.setdefault(cmd.id, time.perf_counter())

    latencies: list[float] = []
    lost = 0
    with Bus(bus_cfg) as bus:
        bus.subscribe_topic("robot/state", on_state)
        for topic in ("sim/state", "sim/links", "sim/geometry"):  # as the recorder does: the robot's
            bus.subscribe_topic(topic, lambda *_: None)         # first puts need not wait for a reader
        with robot_process(bus_cfg, bus), load_process(kind, bus_cfg):
            states0, w0 = states[0], time.perf_counter()
            for k in range(stops):
                time.sleep(rng.uniform(0.05, 0.25))
                cid = f"ack{k}"
                t0 = time.perf_counter()
                bus.put("robot/cmd", encode(RobotCommand(id=cid, op=Stop())))
                deadline = t0 + 5.0
                while cid not in acked and time.perf_counter() < deadline:
                    time.sleep(0.0002)
                if cid in acked:
                    latencies.append((acked[cid] - t0) * 1000)
                else:
                    lost += 1
            rate = (states[0] - states0) / (time.perf_counter() - w0)
            stats = bus.query_stats("sim_robot", timeout=2.0) or {}
    inside = stats.get("urgent_path", {})
    return {"load": kind, "stops": stops, "acked": len(latencies), "lost": lost,
            "ack_ms": percentiles(latencies), "robot_states_per_s": round(rate), "inside_robot": inside,
            "inbox": stats.get("inbox", {}), "rejected": stats.get("rejected", {})}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="gesturebot bench stop_ack")
    ap.add_argument("--stops", type=int, default=100, help="stops per load")
    ap.add_argument("--loads", default=",".join(LOADS), help=f"comma-separated, of {', '.join(LOADS)}")
    ap.add_argument("--port", type=int, default=17490)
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
    runs = [measure(kind, args.stops, args.port + i) for i, kind in enumerate(loads)]
    rows = [[r["load"], r["stops"], r["acked"], r["ack_ms"]["p50"], r["ack_ms"]["p99"], r["ack_ms"]["max"],
             *[r["inside_robot"].get(k, {}).get(q) for k in ("total", "wait") for q in ("p50", "max")],
             r["robot_states_per_s"],
             r["inbox"].get("overflow", 0), sum(r["rejected"].values())] for r in runs]
    text = table(["load", "stops", "acked", "ack p50 ms", "p99", "max", "in robot p50 ms", "max", "waited p50", "max",
                  "robot/state /s", "queue full", "undecodable"], rows,
                 "stop put -> its succeeded robot/state received (wall clock, loopback); in robot: stop "
                 "callback -> its state published; waited: callback -> the node free (the robot's control cycle)")
    result = {"runs": runs}
    emit(result, args.json, text)
    return 0 if all(r["lost"] == 0 for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
