"""``gesturebot bench bus [--json]``: the bus and the recorder, measured.

* per-hop latency: a two-hand HandFrame (~4.5 kB msgpack) put by this process, received and
  decoded by a second process (the hop every service does); one-way, from the shared
  CLOCK_MONOTONIC carried in the frame; paced at ``--rate`` Hz; median and p99;
* bus throughput: the same frames put back to back (reliable, blocking), messages/s at the receiver;
* recorder throughput: (a) the MCAP sink alone (zstd chunks closed every 0.25 s), messages/s from
  the first put to the file closed; (b) the recorder service in its own process taking a burst
  over Zenoh, messages/s until all are written.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from pipelines.bench._report import emit, table
from pipelines.bench.frames import hand_frame

ROOT = Path(__file__).resolve().parent.parent.parent


def percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))] if s else float("nan")


def receiver(paced: int, burst: int, timeout: float) -> int:
    """Child process: receive, decode, time; print one JSON line."""
    from runtime.bus import Bus
    from runtime.codec import decode
    from runtime.config import load_bus_config
    from schemas import HandFrame

    latencies: list[float] = []
    burst_times: list[int] = []
    done = threading.Event()
    lock = threading.Lock()

    def on_frame(_topic: str, payload: bytes) -> None:
        now = time.monotonic_ns()
        frame = decode(payload, HandFrame)
        with lock:
            if frame.seq < paced:
                latencies.append(now / 1e9 - frame.device_stamp)
            else:
                burst_times.append(time.monotonic_ns())
            if len(latencies) + len(burst_times) >= paced + burst:
                done.set()

    with Bus(load_bus_config()) as bus:
        bus.subscribe_topic("hand/frame", on_frame)
        bus.declare_health("bench_receiver")
        done.wait(timeout)
    span = (burst_times[-1] - burst_times[0]) / 1e9 if len(burst_times) > 1 else float("nan")
    print(json.dumps({"latencies": latencies, "burst_received": len(burst_times),
                      "burst_rate": (len(burst_times) - 1) / span if span == span and span > 0 else 0.0}))
    return 0


def child_env(namespace: str, port: int) -> dict:
    return dict(os.environ, GB_NAMESPACE=namespace, GB_PORT=str(port), GB_LOG="WARNING",
                PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def wait_alive(bus, name: str, timeout: float = 30) -> None:
    deadline = time.monotonic() + timeout
    while name not in bus.alive(timeout=0.3):
        if time.monotonic() > deadline:
            raise RuntimeError(f"{name} did not come up")


def bench_hop(bus, env: dict, paced: int, burst: int, rate: float) -> dict:
    from runtime.codec import encode

    proc = subprocess.Popen([sys.executable, "-m", "pipelines.bench.bus", "--receiver", str(paced), str(burst)],
                            env=env, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        wait_alive(bus, "bench_receiver")
        bus.wait_matched(["hand/frame"], 10)
        t0 = time.monotonic()
        for seq in range(paced):
            frame = hand_frame(seq, 0.0)
            due = t0 + seq / rate
            if due - time.monotonic() > 3e-4:
                time.sleep(due - time.monotonic() - 2e-4)  # sleep most of the gap (2 shared cores)
            while time.monotonic() < due:
                pass
            frame.device_stamp = time.monotonic()
            bus.put("hand/frame", encode(frame))
        wires = [encode(hand_frame(paced + i, 0.0)) for i in range(burst)]
        for w in wires:
            bus.put("hand/frame", w)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    data = json.loads(out.strip().splitlines()[-1])
    lat_us = [x * 1e6 for x in data["latencies"]]
    return {"hop_p50_us": statistics.median(lat_us), "hop_p99_us": percentile(lat_us, 0.99),
            "hop_samples": len(lat_us), "bus_msgs_per_s": data["burst_rate"], "burst_received": data["burst_received"],
            "burst_sent": burst, "frame_bytes": len(wires[0])}


def bench_sink(n: int, tmp: Path) -> dict:
    from runtime.codec import encode
    from services.recorder.node import McapSink

    wires = [encode(hand_frame(i, i * 0.01)) for i in range(n)]
    sink = McapSink(tmp / "sink.mcap", "gb", {"bench": "sink"})
    t0 = time.perf_counter()
    for w in wires:
        sink.put("gb/hand/frame", w)
    sink.close()
    dt = time.perf_counter() - t0
    size = (tmp / "sink.mcap").stat().st_size
    return {"sink_msgs_per_s": n / dt, "sink_mb_per_s": n * len(wires[0]) / dt / 1e6,
            "compression_ratio": n * len(wires[0]) / size}


def bench_recorder_service(bus, env: dict, n: int, tmp: Path) -> dict:
    from runtime.codec import encode

    path = tmp / "service.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "pipelines.cli", "service", "recorder", "--set", f"path={path}"],
                            env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_alive(bus, "recorder")
        bus.wait_matched(["hand/frame"], 10)
        wires = [encode(hand_frame(i, i * 0.01)) for i in range(n)]
        t0 = time.perf_counter()
        for w in wires:
            bus.put("hand/frame", w)
        put_s = time.perf_counter() - t0
        written = 0
        while time.perf_counter() - t0 < 120:
            written = (bus.query_stats("recorder", timeout=1) or {}).get("written", 0)
            if written >= n:
                break
            time.sleep(0.02)
        dt = time.perf_counter() - t0
    finally:
        proc.terminate()
        proc.wait(30)
    from pipelines.recording import read

    stored = len(read(path))
    return {"recorder_msgs_per_s": written / dt, "recorder_put_msgs_per_s": n / put_s,
            "recorder_written": written, "recorder_stored": stored, "recorder_sent": n}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gesturebot bench bus")
    p.add_argument("--json", action="store_true")
    p.add_argument("--paced", type=int, default=2000, help="frames for the latency measurement")
    p.add_argument("--rate", type=float, default=1000.0, help="paced rate (Hz)")
    p.add_argument("--burst", type=int, default=20000, help="frames for the throughput measurements")
    p.add_argument("--receiver", nargs=2, type=int, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.receiver:
        return receiver(*args.receiver, timeout=120)

    from runtime.bus import Bus
    from runtime.config import load_bus_config

    namespace, port = f"bench{os.getpid()}", 30000 + os.getpid() % 20000
    env = child_env(namespace, port)
    cfg = load_bus_config(namespace=namespace, port=port)
    result: dict = {"benchmark": "bus"}
    with tempfile.TemporaryDirectory() as tmp, Bus(cfg) as bus:
        result.update(bench_hop(bus, env, args.paced, args.burst, args.rate))
        result.update(bench_sink(args.burst, Path(tmp)))
        result.update(bench_recorder_service(bus, env, args.burst, Path(tmp)))
    rows = [
        ("hop latency p50 (us)", result["hop_p50_us"]),
        ("hop latency p99 (us)", result["hop_p99_us"]),
        (f"bus throughput ({result['frame_bytes']} B HandFrame, msgs/s)", result["bus_msgs_per_s"]),
        ("recorder sink alone (msgs/s)", result["sink_msgs_per_s"]),
        ("recorder service over Zenoh (msgs/s)", result["recorder_msgs_per_s"]),
        ("recorder stored / sent", f"{result['recorder_stored']}/{result['recorder_sent']}"),
    ]
    emit(result, args.json, table(["measure", "value"], rows, title="gesturebot bench bus"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
