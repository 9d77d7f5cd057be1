"""``gesturebot bench robot_fuzz [--sequences N] [--seed S] [--workers W] [--json] [--bus]``: the robot's
command-stream fuzzer and its stop figures.

Each sequence drives sim_robot in-process in sim time through the adapter's own code path (the
inbox of runtime/inbox.py and runtime/service.deliver over the Dispatcher; only Zenoh is left
out): a few random commands, valid and invalid (NaN / inf on the wire, huge values, targets outside
the workspace, joints past their limits, reused ids, pushes, tilts, teleop streams), then one case:

- ``normal``: a valid MoveTo, stopped at a random time while it runs;
- ``push``: down to the table, then a Push, stopped while it pushes;
- ``teleop``: a 30 Hz teleop stream (targets in and out of the box), stopped mid-stream, the stream
  going on after the stop (the arm must stay still);
- ``reused_id``: a motion stopped by a Stop whose id was used before;
- ``flood``: 5,000 valid MoveTo put into the inbox at once, then a Stop.

Measured per stop: ack latency (wall time from the stop entering the inbox to its ``succeeded``
RobotState leaving the node; in sim time it is 0, as the stop is handled before the clock moves),
time to still (sim time until every joint is below 0.01 rad/s and stays below it for 0.2 s, moving
under 0.01 rad in that time; looked for over 1 s after the stop). Always: the EE's distance outside the workspace box every control cycle, where each
motion ends, and that every command got a status with its id. With ``--bus N`` also the flood case
over the real Zenoh bus on loopback (the sim_robot service in its own process with its stop guard,
wall clock), N runs with the stop on robot/stop (the safety channel) and N with a Stop command.
Every sequence is seeded (seed, index): the same arguments give the same sim-time figures.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from collections import Counter, defaultdict
from typing import Optional

import numpy as np

from pipelines.bench._report import emit, percentiles, table
from runtime.codec import decode, encode
from runtime.inbox import Inbox
from runtime.node import Dispatcher
from runtime.service import deliver
from schemas.robot import (CommandStatus, Grasp, Home, MoveJoints, MoveTo, Push, Release, RobotCommand, RobotState,
                           RobotTeleop, RotateWrist, SetGripper, Stop, StopRequest, Tilt)

CASES = ("normal", "push", "teleop", "reused_id", "flood")
STILL = 0.01  # rad/s: every joint slower than this is still
STAY_S = 0.2  # s: still means still for this long
FLOOD = 5000
ENDS = ("succeeded", "failed", "preempted")  # how a motion that was under way ends (a rejected one never moved)
MOTIONS = (MoveTo, MoveJoints, Push, Tilt, RotateWrist, Home)


class Harness:
    """One sim_robot node behind the adapter's inbox and dispatcher, stepped in sim time."""

    def __init__(self, scene: str = "stack", seed: int = 0, backend: str = "mujoco") -> None:
        from services.sim_robot.node import SimRobotConfig, SimRobotNode

        self.node = SimRobotNode(SimRobotConfig(scene=scene, seed=seed, snapshot="", backend=backend))
        self.inbox = Inbox(self.node)
        self.node.urgent_waiting = self.inbox.urgent_waiting
        self.dispatcher = Dispatcher(self.node, clock="wall")
        self.limits = self.node.limits
        self.statuses: dict[str, str] = {}  # command id -> last state seen on robot/state
        self.order: list[tuple[str, str]] = []  # every (id, state) seen, in order
        self.reasons: dict[str, str] = {}  # command id -> the reason of its last status
        self.sent: list[str] = []
        self.seq = 0
        self.joint_speed = 0.0  # rad/s, fastest joint over the last control cycle
        self.max_excess = 0.0  # m outside the box, over every control cycle
        self.motion_ends: list[float] = []  # box excess where each motion command ended
        self._ended: set[str] = set()
        self._ops: dict[str, type] = {}

    @property
    def time(self) -> float:
        return self.node.time

    def command(self, op, cmd_id: str) -> None:
        self.sent.append(cmd_id)
        self._ops[cmd_id] = type(op)
        self.inbox.put("robot/cmd", encode(RobotCommand(stamp=self.time, id=cmd_id, op=op)))

    def teleop(self, target, active: bool = True) -> None:
        self.seq += 1
        self.inbox.put("robot/teleop", encode(RobotTeleop(stamp=self.time, seq=self.seq, active=active,
                                                          ee_target=tuple(target), yaw=0.3)))

    def pump(self, until: Optional[str] = None) -> Optional[float]:
        """Deliver everything waiting; the wall seconds until ``until``'s stop ack left (if given)."""
        t0, acked = time.perf_counter(), None
        while (item := self.inbox.get(0.0)) is not None:
            for topic, wire in deliver(self.dispatcher, item):
                st = decode(wire, RobotState).command
                if st is not None:
                    self._saw(st)
                    if acked is None and st.id == until and st.state == "succeeded":
                        acked = time.perf_counter() - t0
        return acked

    def step(self, seconds: float) -> None:
        end = self.time + seconds
        node = self.node
        while self.time + 0.5 * node.control_dt <= end:
            self.pump()
            q0 = node.arm.q()
            for _, msg in node.advance(node.control_dt):
                if isinstance(msg, RobotState) and msg.command is not None:
                    self._saw(msg.command)
            self.joint_speed = float(np.abs(node.arm.q() - q0).max()) / node.control_dt
            self.max_excess = max(self.max_excess, self.limits.box_excess(node.arm.ee()[0]))

    def _saw(self, st: CommandStatus) -> None:
        """A status on robot/state; where the EE is when a motion command ends (once per command)."""
        self.statuses[st.id] = st.state
        self.order.append((st.id, st.state))
        self.reasons[st.id] = st.reason
        if st.state in ENDS and st.id not in self._ended and self._ops.get(st.id) in MOTIONS:
            self._ended.add(st.id)
            self.motion_ends.append(self.limits.box_excess(self.node.arm.ee()[0]))

    def speed(self) -> float:
        """The fastest joint over the last control cycle, from joint positions (as encoders see it):
        MuJoCo's qvel can keep a phantom value while a servo sits at its torque limit, the joint
        not moving (implicit integration)."""
        return self.joint_speed

    def still_within(self, seconds: float) -> bool:
        """Step until every joint is below STILL; whether that took at most ``seconds`` of sim time."""
        t0 = self.time
        while self.speed() >= STILL:
            if self.time - t0 > seconds:
                return False
            self.step(self.node.control_dt)
        return True

    def stop(self, cmd_id: str, stream=None) -> dict:
        """Inject a Stop; its ack latency and time to still: from the stop until every joint is
        below STILL and stays there for STAY_S (the stream, if any, going on), looked for over
        1 s; an arm pressed into something relaxes out of the contact first, which counts."""
        moving = self.speed()
        self.command(Stop(), cmd_id)
        ack_s = self.pump(until=cmd_id)
        t0, still_since, q_still = self.time, None, None
        while self.time - t0 < 1.0 + STAY_S:
            if self.speed() >= STILL:
                still_since = None
            elif still_since is None:
                still_since, q_still = self.time, self.node.arm.q()
            elif self.time - still_since >= STAY_S - 1e-9:
                break
            if stream:
                stream()
            self.step(self.node.control_dt)
        stayed = still_since is not None and self.time - still_since >= STAY_S - 1e-9
        stayed = stayed and float(np.abs(self.node.arm.q() - q_still).max()) < 0.01
        still_s = still_since - t0 if stayed else math.inf
        return {"ack_ms": None if ack_s is None else ack_s * 1000, "still_ms": still_s * 1000,
                "stayed": stayed, "acked": self.statuses.get(cmd_id) == "succeeded", "moving": moving}

    def unanswered(self) -> list[str]:
        return [c for c in self.sent if c not in self.statuses]


# --- random commands ---------------------------------------------------------------------------
BAD = (math.nan, math.inf, -math.inf, 1e9, -1e9)


def _maybe_bad(rng, values: list[float], p: float = 0.15) -> list[float]:
    values = list(values)
    if rng.random() < p:
        values[rng.integers(len(values))] = float(rng.choice(BAD))
    return values


def random_op(rng, h: Harness):
    """One random command: about half valid, the rest out of range, non-finite or huge."""
    from services.sim_robot import panda

    lo, hi = h.limits.lo, h.limits.hi
    kind = rng.choice(["move_to", "move_to", "move_joints", "push", "tilt", "rotate", "home", "gripper",
                       "grasp", "release"])
    if kind == "move_to":
        p = rng.uniform(lo - 0.3, hi + 0.3) if rng.random() < 0.4 else rng.uniform((0.3, -0.35, 0.05), (0.7, 0.35, 0.45))
        return MoveTo(position=tuple(_maybe_bad(rng, p.tolist())), speed=float(rng.choice([0.3, 0.6, 0.0, 5.0])))
    if kind == "move_joints":
        q = panda.READY + rng.normal(0, 0.3, 7) if rng.random() < 0.6 else rng.uniform(panda.Q_MIN - 0.3, panda.Q_MAX + 0.3)
        if rng.random() < 0.2:
            q[0] = 2.5  # the probe: the arm turned to behind its base
        return MoveJoints(q=_maybe_bad(rng, q.tolist()), speed_scale=float(rng.choice([0.5, 1.0, 0.0])))
    if kind == "push":
        a = rng.uniform(-math.pi, math.pi)
        return Push(direction=tuple(_maybe_bad(rng, [math.cos(a), math.sin(a), 0.0])),
                    distance=float(rng.choice([0.05, 0.2, 0.6, -0.1, 1e6])), speed=0.1)
    if kind == "tilt":
        return Tilt(angle=float(_maybe_bad(rng, [rng.uniform(-2.5, 2.5)])[0]), axis=(0.0, 1.0, 0.0),
                    speed=float(rng.choice([1.0, 50.0])))
    if kind == "rotate":
        return RotateWrist(angle=float(_maybe_bad(rng, [rng.uniform(-4, 4)])[0]), relative=bool(rng.random() < 0.7))
    if kind == "home":
        return Home()
    if kind == "gripper":
        return SetGripper(width=float(_maybe_bad(rng, [rng.uniform(-0.02, 0.1)])[0]))
    if kind == "grasp":
        return Grasp(force=float(rng.choice([50.0, -1.0, 1e9])))
    return Release()


class Sequence:
    """One random sequence on a harness: random commands, then a case, then the stop."""

    def __init__(self, h: Harness, rng, name: str) -> None:
        self.h, self.rng, self.name, self.n = h, rng, name, 0

    def cid(self) -> str:
        self.n += 1
        return f"{self.name}/{self.n}"

    def some_commands(self) -> None:
        h, rng = self.h, self.rng
        for _ in range(int(rng.integers(1, 4))):
            reuse = h.sent and rng.random() < 0.1
            h.command(random_op(rng, h), h.sent[int(rng.integers(len(h.sent)))] if reuse else self.cid())
            h.step(float(rng.uniform(0.0, 0.3)))

    def run(self, case: str) -> dict:
        h, rng = self.h, self.rng
        self.some_commands()
        stream = None
        target = rng.uniform((0.35, -0.3, 0.1), (0.65, 0.3, 0.4)).tolist()
        if case in ("normal", "reused_id", "flood"):
            h.command(Home() if rng.random() < 0.2 else MoveTo(position=tuple(target), speed=0.5), self.cid())
        elif case == "push":
            h.command(MoveTo(position=(float(target[0]), float(target[1]), 0.04), speed=0.5), self.cid())
            h.step(2.0)
            a = rng.uniform(-math.pi, math.pi)
            h.command(Push(direction=(math.cos(a), math.sin(a), 0.0), distance=0.15, speed=0.1), self.cid())
            h.step(0.3)  # the gripper closes first
        elif case == "teleop":
            far = rng.uniform(h.limits.lo - 0.3, h.limits.hi + 0.3)

            def stream() -> None:
                if round(h.time / h.node.control_dt) % 3 == 0:  # ~30 Hz
                    h.teleop(far.tolist())
            for _ in range(int(rng.integers(10, 60))):
                stream()
                h.step(h.node.control_dt)
        if case == "flood":
            h.step(float(rng.uniform(0.1, 0.5)))  # moving
            for _ in range(FLOOD):
                p = rng.uniform((0.35, -0.3, 0.1), (0.65, 0.3, 0.4))
                h.command(MoveTo(position=tuple(p.tolist()), speed=0.5), self.cid())
        if case in ("normal", "reused_id", "push"):
            h.step(float(rng.uniform(0.0, 0.5)))
        stop_id = h.sent[int(rng.integers(len(h.sent)))] if case == "reused_id" else self.cid()
        out = h.stop(stop_id, stream)
        if stream is not None:
            h.teleop(far.tolist(), active=False)
        h.step(0.05)
        return out


WEIGHTS = {"normal": 0.3, "push": 0.2, "teleop": 0.25, "reused_id": 0.23, "flood": 0.02}


def run_block(seed: int, first: int, count: int, cases=CASES, backend: str = "mujoco") -> dict:
    """Sequences ``first`` .. ``first + count - 1`` on one fresh node (seeded by ``first``), so the
    figures do not depend on how the blocks are spread over workers."""
    names = list(cases)
    p = np.array([WEIGHTS[c] for c in names], float)
    p /= p.sum()
    h = Harness(seed=seed + first, backend=backend)
    out = {"results": defaultdict(list), "failures": [], "ends": 0, "outside": 0}
    for i in range(first, first + count):
        rng = np.random.default_rng([seed, i])
        case = names[i] if i < len(names) else names[int(rng.choice(len(names), p=p))]
        n_ends = len(h.motion_ends)
        res = Sequence(h, rng, f"s{i}").run(case)
        out["results"][case].append(res)
        if not (res["acked"] and math.isfinite(res["still_ms"]) and res["stayed"]):
            out["failures"].append(f"sequence {i} ({case}, seed {seed}, backend {backend}): {res}")
        new_ends = h.motion_ends[n_ends:]
        out["ends"] += len(new_ends)
        out["outside"] += sum(e > 0.001 for e in new_ends)
    missing = h.unanswered()
    if missing:
        out["failures"].append(f"no status for {len(missing)} command(s), e.g. {missing[:3]}")
    out.update(first=first, max_excess=h.max_excess, unanswered=len(missing), results=dict(out["results"]))
    return out


def _block(args: tuple) -> dict:
    return run_block(*args)


def run(sequences: int, seed: int = 0, per_node: int = 50, workers: int = 1, cases=CASES,
        backend: str = "mujoco", progress: bool = False) -> dict:
    """Run ``sequences`` random sequences (a fresh node every ``per_node``); the figures. With
    ``progress``, a line on stderr per block done."""
    jobs = [(seed, first, min(per_node, sequences - first), cases, backend) for first in range(0, sequences, per_node)]
    blocks: list[dict] = []
    w0 = time.perf_counter()

    def done(block: dict) -> None:
        blocks.append(block)
        if progress:
            for failure in block["failures"]:
                print(f"robot_fuzz {backend}: {failure}", file=sys.stderr, flush=True)
            n = sum(len(v) for b in blocks for v in b["results"].values())
            print(f"robot_fuzz {backend}: {n}/{sequences} sequences, {sum(len(b['failures']) for b in blocks)} "
                  f"failures, {time.perf_counter() - w0:.0f} s", file=sys.stderr, flush=True)
    if workers > 1:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            for block in pool.imap_unordered(_block, jobs):
                done(block)
    else:
        for job in jobs:
            done(_block(job))
    blocks.sort(key=lambda b: b["first"])  # the same figures and failure order however they were spread
    per_case: dict[str, list[dict]] = defaultdict(list)
    for b in blocks:
        for case, results in b["results"].items():
            per_case[case] += results
    return {"sequences": sequences, "seed": seed, "backend": backend, "motion_ends": sum(b["ends"] for b in blocks),
            "motions_ending_outside": sum(b["outside"] for b in blocks),
            "max_outside_mm": round(max(b["max_excess"] for b in blocks) * 1000, 2),
            "unanswered": sum(b["unanswered"] for b in blocks),
            "failures": [f for b in blocks for f in b["failures"]],
            "cases": {c: summary(v) for c, v in per_case.items()}}


def summary(results: list[dict]) -> dict:
    return {"n": len(results), "acked": sum(r["acked"] for r in results),
            "stayed_still": sum(r["stayed"] for r in results),
            "moving_at_stop": sum(r["moving"] >= STILL for r in results),
            "ack_wall_ms": percentiles([r["ack_ms"] for r in results if r["ack_ms"] is not None], 3),
            "still_sim_ms": percentiles([r["still_ms"] for r in results], 3)}


def bus_flood(channel: str, n: int = FLOOD, port: int = 17480) -> dict:
    """The sim_robot service in its own process (``python -m services.sim_robot``, wall clock,
    with its stop guard), this process a client on loopback: once the arm moves, ``n`` MoveTo
    published back to back, then a stop on ``channel`` (``robot/stop``: a StopRequest, the safety
    channel its guard answers; ``robot/cmd``: a Stop command, behind the flood on the robot's own
    path); wall time from the stop's put to its ``succeeded`` robot/state, and to the first
    robot/state after it with every joint below 0.01 rad/s."""
    from pipelines.bench.stop_ack import bus_config, robot_process, state_peek
    from runtime.bus import Bus

    bus_cfg = bus_config(port)
    request = StopRequest(stamp=1.0, station="bench")
    stop_id = request.command_id if channel == "robot/stop" else "bus-stop"
    got: dict = {"states": Counter()}
    with Bus(bus_cfg) as bus:
        def on_state(_, payload: bytes) -> None:
            st = state_peek.decode(payload)  # the client must keep up with ~5,000 refusals
            now, cmd = time.perf_counter(), st.command
            speed = max(abs(v) for v in st.dq)
            if "t0" not in got:
                got["speed"] = speed  # the arm's speed just before the stop
            if cmd is None:
                return
            if cmd.id.startswith("flood"):
                got["states"][(cmd.id, cmd.state)] += 1
            if cmd.id == stop_id and cmd.state == "succeeded":
                got.setdefault("ack", now)
                if speed < STILL:
                    got.setdefault("still", now)
        bus.subscribe_topic("robot/state", on_state)
        with robot_process(bus_cfg, bus):
            time.sleep(0.5)
            bus.put("robot/cmd", encode(RobotCommand(id="warm", op=MoveTo(position=(0.6, -0.3, 0.15)))))
            deadline = time.perf_counter() + 20
            while got.get("speed", 0.0) < 0.2 and time.perf_counter() < deadline:
                time.sleep(0.001)  # until it moves
            rng = np.random.default_rng(0)
            for i in range(n):
                p = rng.uniform((0.35, -0.3, 0.1), (0.65, 0.3, 0.4))
                bus.put("robot/cmd", encode(RobotCommand(id=f"flood{i}", op=MoveTo(position=tuple(p.tolist())))))
            got["t0"] = t0 = time.perf_counter()
            if channel == "robot/stop":
                bus.put("robot/stop", encode(request))
            else:
                bus.put("robot/cmd", encode(RobotCommand(id=stop_id, op=Stop())))
            deadline = t0 + 30
            while "still" not in got and time.perf_counter() < deadline:
                time.sleep(0.001)
            time.sleep(2.0)  # the refusals of what the stop overtook
    by_state = Counter(state for (_, state), _n in got["states"].items())
    ms = {k: round((got[k] - t0) * 1000, 2) for k in ("ack", "still") if k in got}
    return {"channel": channel, "commands": n, "speed_at_stop": round(got.get("speed", 0.0), 3), "ack_ms": ms.get("ack"),
            "still_ms": ms.get("still"), "flood_statuses": dict(by_state)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="gesturebot bench robot_fuzz")
    ap.add_argument("--sequences", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1, help="processes (blocks of 50 sequences each)")
    ap.add_argument("--backend", choices=("mujoco", "kinematic"), default="mujoco")
    ap.add_argument("--progress", action="store_true", help="a line on stderr per 50 sequences done, and each failure")
    ap.add_argument("--bus", type=int, default=0, metavar="RUNS",
                    help="also the flood case over Zenoh on loopback, this many times")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    w0 = time.perf_counter()
    result = run(args.sequences, args.seed, workers=args.workers, backend=args.backend, progress=args.progress)
    result["wall_s"] = round(time.perf_counter() - w0, 1)
    result["bus_flood"] = {}
    for channel in ("robot/stop", "robot/cmd") if args.bus else ():
        runs = [bus_flood(channel) for _ in range(args.bus)]
        acks = [r["ack_ms"] for r in runs if r["ack_ms"] is not None]
        result["bus_flood"][channel] = {
            "runs": runs, "acked": len(acks), "ack_ms": percentiles(acks, 3),
            "still_ms": percentiles([r["still_ms"] for r in runs if r["still_ms"] is not None], 3)}
    rows = [[c, s["n"], s["moving_at_stop"], s["acked"], s["stayed_still"], s["ack_wall_ms"]["p50"], s["ack_wall_ms"]["p99"],
             s["ack_wall_ms"]["max"], s["still_sim_ms"]["p50"], s["still_sim_ms"]["p99"], s["still_sim_ms"]["max"]]
            for c, s in sorted(result["cases"].items())]
    text = "\n\n".join([
        f"{result['sequences']} sequences ({result['backend']}, seed {result['seed']}, {result['wall_s']} s wall): "
        f"{result['motions_ending_outside']} of {result['motion_ends']} motions ended outside the workspace "
        f"(max {result['max_outside_mm']} mm outside over every control cycle); "
        f"{result['unanswered']} commands without a status; {len(result['failures'])} failures",
        table(["case", "stops", "moving", "acked", "still after", "ack p50 ms", "p99", "max", "to still p50 ms", "p99", "max"],
              rows, "stop: ack latency (wall, through inbox + dispatcher + node) and time to still (sim)"),
        *[f"flood over Zenoh (sim_robot's own process with its stop guard, loopback, wall clock), stop on "
          f"{channel}, {args.bus} runs: acked {flood['acked']}/{args.bus}, ack ms {flood['ack_ms']}, "
          f"still ms {flood['still_ms']}" for channel, flood in result["bus_flood"].items()],
        *result["failures"][:20],
    ])
    emit(result, args.json, text)
    ok = not result["failures"] and result["motions_ending_outside"] == 0
    return 0 if ok else 1
