"""``gesturebot bench viewer``: how far behind the bus the live viewer draws.

The viewer service runs in its own process (web viewer and data server on free loopback ports);
this process publishes two hands at 120 Hz on hand/frame and their probabilities on
gesture/static, stamped with the wall clock, for ``--seconds``, and asks the viewer's stats every
half second for its lag (wall clock at drawing minus the drawn message's stamp). Run with the
viewer keeping up (the default: of a backlog only the newest frame per topic is drawn) and, for
comparison, drawing everything (``keep_up=false``). Target: lag <= 0.5 s at 2 x 120 Hz.
"""
from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from pipelines.bench._report import emit, table

ROOT = Path(__file__).resolve().parents[2]


def two_hands(t: float):
    from schemas import Bone, Finger, Hand

    hands = []
    for side, dx in (("left", -0.1), ("right", 0.1)):
        fingers = [Finger(bones=[Bone(prev_joint=(dx + 0.02 * i, 0.2 + 0.02 * math.sin(t), -0.025 * k),
                                      next_joint=(dx + 0.02 * i, 0.2 + 0.02 * math.sin(t), -0.025 * (k + 1)))
                                 for k in range(4)]) for i in range(5)]
        hands.append(Hand(side=side, palm_position=(dx, 0.2, 0.0), palm_normal=(0.0, -1.0, 0.0),
                          direction=(0.0, 0.0, -1.0), wrist=(dx, 0.2, 0.06), fingers=fingers))
    return hands


def run(seconds: float, rate: float, keep_up: bool) -> dict:
    from runtime.bus import Bus
    from runtime.codec import encode
    from runtime.config import load_bus_config
    from schemas import HandFrame, HandGesture, StaticGesture
    from services.viewer.web import free_port

    bus_cfg = load_bus_config(namespace=f"benchview{os.getpid()}", port=22000 + os.getpid() % 5000)
    env = dict(os.environ, GB_NAMESPACE=bus_cfg.namespace, GB_PORT=str(bus_cfg.port), PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "pipelines.cli", "service", "viewer", "--set",
                             f"web_port={free_port()}", "--set", f"grpc_port={free_port()}", "--set",
                             f"keep_up={'true' if keep_up else 'false'}"], env=env, cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lags, stats = [], {}
    try:
        with Bus(bus_cfg, match_timeout=30.0) as bus:
            deadline = time.monotonic() + 60
            while "viewer" not in bus.alive(timeout=0.5) and time.monotonic() < deadline:
                time.sleep(0.2)
            t0 = time.monotonic()
            next_t, next_poll, seq = t0, t0 + 0.5, 0
            while time.monotonic() - t0 < seconds:
                now = time.time()
                probs = {"point": 0.6, "grab": 0.3, "none": 0.1}
                bus.put("hand/frame", encode(HandFrame(stamp=now, seq=seq, hands=two_hands(now))))
                bus.put("gesture/static", encode(StaticGesture(stamp=now, frame_seq=seq, hands=[
                    HandGesture(side=s, label="point", confidence=0.6, probabilities=probs) for s in ("left", "right")])))
                seq += 1
                if time.monotonic() >= next_poll:
                    next_poll += 0.5
                    stats = bus.query_stats("viewer", timeout=2.0) or stats
                    if "status" in stats:
                        lags.append(stats["status"]["lag_s"])
                next_t += 1.0 / rate
                time.sleep(max(0.0, next_t - time.monotonic()))
            sent_s = time.monotonic() - t0
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
    lag = np.array(lags) if lags else np.array([np.nan])
    return {"keep_up": keep_up, "frames": seq, "rate_hz": seq / sent_s, "lag_s_median": float(np.median(lag)),
            "lag_s_max": float(np.max(lag)), "coalesced": sum((stats.get("coalesced") or {}).values()),
            "received": sum((stats.get("received") or {}).values())}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gesturebot bench viewer")
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--rate", type=float, default=120.0, help="hand frames (two hands each) per second")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    runs = [run(args.seconds, args.rate, keep_up) for keep_up in (True, False)]
    rows = [("newest only (default)" if r["keep_up"] else "every message", r["rate_hz"], r["received"],
             r["coalesced"], r["lag_s_median"], r["lag_s_max"]) for r in runs]
    text = table(("viewer draws", "frames/s sent", "received", "skipped", "lag s median", "lag s max"), rows,
                 title=f"Live viewer lag, 2 hands x {args.rate:.0f} Hz + probabilities, {args.seconds:.0f} s "
                       f"(target <= 0.5 s)")
    emit({"runs": runs}, args.json, text)
    return 0
