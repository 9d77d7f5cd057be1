"""``gesturebot bench replay [--seconds S] [--file F.mcap] [--json]``: how long ``replay --check``
takes on a live recording.

Runs the default dataflow live (compose.yaml, default profile plus the recorder, the simulated
operator's default sentences, real time) for ``--seconds`` (60), recording to a temporary file,
then times ``gesturebot replay FILE --check`` as a user runs it (its own process, imports
included): wall time, CPU time, and the recorded span per wall second. ``--file`` times an
existing recording instead.
"""
from __future__ import annotations

import argparse
import dataclasses
import io
import os
import re
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from pipelines.bench._report import emit, table


def record_live(seconds: float, out: Path) -> None:
    from pipelines.engines.compose import default_path, load
    from pipelines.engines.runner import Runner
    from runtime.config import load_bus_config

    compose = load(default_path())
    spec = compose.services["recorder"]
    compose.services["recorder"] = dataclasses.replace(
        spec, command=[*spec.command, "--set", f"path={out}"])
    bus_cfg = load_bus_config(namespace=f"bench{os.getpid()}", port=27000 + os.getpid() % 2000)
    env = dict(os.environ, GB_NAMESPACE=bus_cfg.namespace, GB_PORT=str(bus_cfg.port), GB_PROFILES="record",
               MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    runner = Runner(compose, compose.select(profiles=["record"]), out=io.StringIO(), color=False,
                    bus_cfg=bus_cfg, env=env)
    thread = threading.Thread(target=runner.run, kwargs={"install_signals": False}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 120
    while not out.exists() and time.monotonic() < deadline:  # the recorder starts first
        time.sleep(0.1)
    time.sleep(seconds)
    runner.stop_requested.set()
    thread.join(timeout=120)


def time_check(path: Path) -> dict:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "pipelines.cli", "replay", str(path), "--check"],
                       capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    span = re.search(r"(\d+) messages over ([\d.]+) s", r.stdout)
    compared = re.search(r"OK: (\d+) outputs", r.stdout)
    return {"ok": r.returncode == 0, "recorded_s": float(span.group(2)) if span else 0.0,
            "messages": int(span.group(1)) if span else 0, "outputs": int(compared.group(1)) if compared else 0,
            "check_wall_s": wall, "check_cpu_s": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
            "output": r.stdout[-2000:] if r.returncode else ""}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gesturebot bench replay")
    p.add_argument("--seconds", type=float, default=60.0, help="length of the live recording")
    p.add_argument("--file", help="time this recording instead of making one")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="gesturebot-bench-replay-") as tmp:
        path = Path(args.file) if args.file else Path(tmp) / "live.mcap"
        if not args.file:
            record_live(args.seconds, path)
        result = time_check(path)
    result["speed_x"] = result["recorded_s"] / result["check_wall_s"] if result["check_wall_s"] else 0.0
    text = table(("recorded s", "messages", "outputs identical", "check wall s", "check CPU s", "x real time", "ok"),
                 [(result["recorded_s"], result["messages"], result["outputs"], result["check_wall_s"],
                   result["check_cpu_s"], result["speed_x"], result["ok"])],
                 title=f"replay --check of a live recording of the default dataflow ({os.cpu_count()} cores)")
    emit(result, args.json, text + ("\n" + result["output"] if result["output"] else ""))
    return 0 if result["ok"] else 1
