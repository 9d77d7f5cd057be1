"""``gesturebot bench latency``: the pipeline's delays and costs, over live Zenoh.

1. Load: the classifiers and the fuser run as their own processes (the runner, compose.yaml's
   commands); this process streams two-hand frames at 120 Hz and measures hand frame -> gesture
   probabilities (receive to receive) and each service's CPU share.
2. Sentences: the whole pipeline runs a script of many short sentences; a bus monitor measures the
   last gesture of each sentence (the first frame without the hand, which ends the episode) ->
   intent, and intent -> the first robot command with that intent's id.
3. Replay: a recorded closed-loop session replayed lock-step, messages per second.
"""
from __future__ import annotations

import argparse
import io
import sys
import os
import threading
import time

import numpy as np

from pipelines.bench._report import emit, table
from pipelines.bench.frames import hand_frame
from pipelines.engines.compose import default_path, load
from pipelines.engines.runner import Runner
from runtime.bus import Bus
from runtime.codec import decode, encode
from runtime.config import load_bus_config
from schemas import HandFrame, Intent, RobotCommand, StaticGesture


def stats(ms: list[float]) -> dict:
    if not ms:
        return {"p50": float("nan"), "p99": float("nan"), "n": 0}
    return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "n": len(ms)}


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process and its children so far (s)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    ticks = sum(int(x) for x in fields[11:15])
    return ticks / os.sysconf("SC_CLK_TCK")


def start(names, bus_cfg, compose=None):
    compose = compose or load(default_path())
    env = dict(os.environ, GB_NAMESPACE=bus_cfg.namespace, GB_PORT=str(bus_cfg.port))
    runner = Runner(compose, names, out=io.StringIO(), color=False, bus_cfg=bus_cfg, env=env)
    thread = threading.Thread(target=runner.run, kwargs={"install_signals": False}, daemon=True)
    thread.start()
    return runner, thread


def wait_healthy(bus: Bus, names, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if set(names) <= set(bus.alive(timeout=0.5)):
            return
        time.sleep(0.2)
    raise RuntimeError(f"services not up after {timeout:.0f} s: {set(names) - set(bus.alive())}")


def load_phase(seconds: float, rate: float) -> dict:
    bus_cfg = load_bus_config(namespace=f"benchlat{os.getpid()}", port=21000 + os.getpid() % 5000)
    names = ["static_classifier", "swipe_detector", "intent_fuser"]
    runner, thread = start(names, bus_cfg)
    sent: dict[int, float] = {}
    got: dict[int, float] = {}
    try:
        with Bus(bus_cfg) as bus:
            wait_healthy(bus, names)
            bus.subscribe_topic("gesture/static", lambda t, p: got.setdefault(decode(p, StaticGesture).frame_seq,
                                                                                time.perf_counter()))
            bus.wait_matched(["hand/frame"], 10)
            pids = {n: runner.procs[n].pid for n in names}
            cpu0 = {n: cpu_seconds(pid) for n, pid in pids.items()}
            t0 = time.perf_counter()
            n = int(seconds * rate)
            for seq in range(n):
                due = t0 + seq / rate
                while time.perf_counter() < due:
                    time.sleep(max(0.0, min(0.001, due - time.perf_counter())))
                payload = encode(hand_frame(seq, seq / rate))
                sent[seq] = time.perf_counter()
                bus.put("hand/frame", payload)
            time.sleep(0.5)
            wall = time.perf_counter() - t0
            cpu = {n: (cpu_seconds(pid) - cpu0[n]) / wall for n, pid in pids.items()}
    finally:
        runner.stop_requested.set()
        thread.join(timeout=60)
    lat = [(got[s] - sent[s]) * 1000 for s in sent if s in got]
    return {"frame_to_gesture_ms": stats(lat), "frames_sent": len(sent), "frames_answered": len(lat),
            "cpu_share": cpu, "rate_hz": rate, "hands": 2}


def sentence_phase(sentences: int, speed: float) -> dict:
    from pipelines.live_scenario import scenario_compose
    from pipelines.scenario_watch import Watch

    objects = ["can", "spam"]
    script = " | ".join(f"grab; point {objects[i % 2]}" for i in range(sentences))
    _, compose = scenario_compose("pick_can", seed=0, speed=speed, script=script)
    bus_cfg = load_bus_config(namespace=f"benchsen{os.getpid()}", port=22000 + os.getpid() % 5000)
    names = [n for n in compose.select() if n != "recorder"]
    runner, thread = start(names, bus_cfg, compose)
    frames: list[tuple[float, float, bool]] = []  # (stamp, receive time, hand in view)
    intents: dict[str, tuple[float, float]] = {}  # id -> (stamp, receive time)
    commands: dict[str, float] = {}
    watch = Watch()

    def on(topic, payload):
        now = time.perf_counter()
        watch.on(topic, payload)
        if topic == "hand/frame":
            msg = decode(payload, HandFrame)
            frames.append((msg.stamp, now, bool(msg.hands)))
        elif topic == "intent":
            msg = decode(payload, Intent)
            intents[msg.id] = (msg.stamp, now)
        elif topic == "robot/cmd":
            cmd = decode(payload, RobotCommand)
            if cmd.intent_id and cmd.intent_id not in commands:
                commands[cmd.intent_id] = now

    try:
        with Bus(bus_cfg) as bus:
            for topic in ("hand/frame", "intent", "robot/cmd", "sim/state", "bt/status"):
                bus.subscribe_topic(topic, on)
            deadline = time.monotonic() + 90 + sentences * 8 / speed
            while time.monotonic() < deadline and not (len(intents) >= sentences and watch.done(1.0)):
                time.sleep(0.2)
    finally:
        runner.stop_requested.set()
        thread.join(timeout=60)
    # last gesture -> intent = how long after the hand left the fuser decided (in the run's time
    # base, i.e. frame stamps: the leave grace) + how long the deciding frame took to come out as
    # an intent (wall clock, receive to receive)
    to_intent = []
    for stamp, received in intents.values():
        deciding = min(frames, key=lambda f: abs(f[0] - stamp), default=None)
        leave = [f for f, g in zip(frames, frames[1:]) if not g[2] and f[2] and g[0] <= stamp]
        if deciding is None or not leave:
            continue
        left_at = next(g for f, g in zip(frames, frames[1:]) if f is leave[-1])[0]
        to_intent.append((stamp - left_at) * 1000 / speed + (received - deciding[1]) * 1000)
    to_cmd = [(commands[i] - t) * 1000 for i, (_, t) in intents.items() if i in commands]
    return {"gesture_to_intent_ms": stats(to_intent), "intent_to_command_ms": stats(to_cmd),
            "sentences": sentences, "intents": len(intents)}


def replay_phase() -> dict:
    from pipelines.engines.catalog import make_node
    from pipelines.engines.lockstep import run_lockstep
    from pipelines.scenario_run import pipeline_nodes, run_scenario

    recorded: list[tuple[int, str, bytes]] = []
    run_scenario("put_into_bowl", sink=lambda now, topic, payload: recorded.append((int(now * 1e9), topic, payload)))
    nodes = pipeline_nodes() + [make_node("hand_source", {"script": "grab; point can"})]
    produced = {t for n in nodes for t in n.publishes}
    inputs = [m for m in recorded if m[1] not in produced]
    t0 = time.perf_counter()
    out, _ = run_lockstep(nodes, inputs)
    wall = time.perf_counter() - t0
    sim_s = (recorded[-1][0] - recorded[0][0]) / 1e9
    return {"replay_msgs_per_s": (len(inputs) + len(out)) / wall, "replay_speed_x": sim_s / wall,
            "replay_messages": len(inputs) + len(out)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gesturebot bench latency")
    p.add_argument("--seconds", type=float, default=8.0, help="length of the 2 x 120 Hz load phase")
    p.add_argument("--sentences", type=int, default=10)
    p.add_argument("--speed", type=float, default=1.0, help="simulator speed in the sentence phase")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    log = sys.stderr
    print("latency: load phase (2 hands x 120 Hz)...", file=log, flush=True)
    result = load_phase(args.seconds, 120.0)
    print("latency: sentence phase...", file=log, flush=True)
    result.update(sentence_phase(args.sentences, args.speed))
    print("latency: replay phase...", file=log, flush=True)
    result.update(replay_phase())
    rows = [(k.replace("_ms", ""), result[k]["p50"], result[k]["p99"], result[k]["n"], target)
            for k, target in (("frame_to_gesture_ms", "p99 < 5"), ("gesture_to_intent_ms", "< 50"),
                              ("intent_to_command_ms", "< 20"))]
    text = table(("delay (ms)", "p50", "p99", "n", "target"), rows, title="Latency over live Zenoh (receive to receive)")
    text += "\n" + table(("service", "CPU share of one core at 2 x 120 Hz"),
                         sorted(result["cpu_share"].items()))
    text += (f"\nreplay, lock-step: {result['replay_msgs_per_s']:.0f} msgs/s, "
             f"{result['replay_speed_x']:.1f}x real time ({result['replay_messages']} messages)")
    emit(result, args.json, text)
    return 0
