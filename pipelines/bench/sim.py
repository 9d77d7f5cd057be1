"""``gesturebot bench sim [--json] [--seeds N] [--seconds S]``: the simulator's speed.

* real_time_factor: sim seconds per wall second of bare physics (mj_step, one core) on the default
  scene with the arm holding still; node_real_time_factor: the same through the node (100 Hz control,
  100 Hz robot/state and sim/state messages built).
* primitives: wall and sim time of each command of the protocol, as executed in the task scenarios
  (mean over every occurrence), plus planning wall time of a 0.3 m MoveTo.
* tasks: success of each task scenario per seed (``--seeds``, default 2).
"""
from __future__ import annotations

import argparse
import math
import time
from collections import defaultdict

from pipelines.bench._report import emit, table


def physics_rtf(seconds: float) -> tuple[float, float]:
    import mujoco

    from services.sim_robot.node import SimRobotConfig, SimRobotNode

    node = SimRobotNode(SimRobotConfig(scene="default"))
    m, d = node.model, node.data
    n = int(seconds / m.opt.timestep)
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, n)
    raw = n * m.opt.timestep / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    node.advance(seconds)
    return raw, seconds / (time.perf_counter() - t0)


def tasks():
    from services.sim_robot.harness import Client

    def can_bowl(c): c.put_in("can", "bowl")
    def drawer(c): c.open_drawer("drawer"); c.put_in_drawer("spam", "drawer"); c.close_drawer("drawer")
    def pour(c): c.pour("mug", "bowl")
    def stack(c): c.stack_on("cube_green", "cube_red"); c.stack_on("cube_blue", "cube_green")
    def push(c): c.push_by("cube_red", (1.0, 0.0, 0.0), 0.10)
    def rotate(c): c.rotate_held("spam", math.pi)
    def swap(c): c.swap("can", "bowl")
    return {"can_into_bowl": ("bowl_can", can_bowl), "drawer_put_close": ("drawer", drawer),
            "pour": ("pour", pour), "stack3": ("stack", stack), "push_10cm": ("stack", push),
            "rotate_180": ("bowl_can", rotate), "swap": ("swap", swap)}, Client


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gesturebot bench sim")
    p.add_argument("--json", action="store_true")
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--seconds", type=float, default=10.0, help="sim seconds for the real-time factor")
    args = p.parse_args(argv)

    from schemas.robot import Home, MoveJoints, MoveTo, Stop
    from services.sim_robot.harness import StepFailed
    from services.sim_robot.node import SimRobotConfig, SimRobotNode

    raw, node_rtf = physics_rtf(args.seconds)
    jobs, Client = tasks()
    prim = defaultdict(lambda: [0, 0.0, 0.0])
    results = {}
    for name, (scene, fn) in jobs.items():
        for seed in range(args.seeds):
            node = SimRobotNode(SimRobotConfig(scene=scene, seed=seed))
            c = Client(node)
            w0 = time.perf_counter()
            try:
                fn(c)
                ok, why = True, ""
            except StepFailed as exc:
                ok, why = False, str(exc)
            results[f"{name}/seed{seed}"] = {"ok": ok, "reason": why, "sim_s": round(node.time, 2),
                                             "wall_s": round(time.perf_counter() - w0, 3)}
            for op, st, sim_s, wall_s in c.log:
                acc = prim[op]
                acc[0] += 1
                acc[1] += sim_s
                acc[2] += wall_s
    node = SimRobotNode(SimRobotConfig(scene="default"))
    w0 = time.perf_counter()
    node.send(MoveTo(position=(0.5, 0.2, 0.2)))
    plan_ms = (time.perf_counter() - w0) * 1000
    c = Client(node)
    for op in (MoveJoints(q=[0.6, -0.5, 0.0, -2.2, 0.0, 1.7, 0.8]), Home(), Stop()):
        try:
            c.do(op)
        except StepFailed:
            pass
    for op, st, sim_s, wall_s in c.log:
        acc = prim[op]
        acc[0] += 1
        acc[1] += sim_s
        acc[2] += wall_s
    primitives = {op: {"count": n, "sim_s": round(s / n, 3), "wall_s": round(w / n, 4),
                       "speedup": round(s / w, 1) if w else None}
                  for op, (n, s, w) in sorted(prim.items())}
    result = {"real_time_factor": round(raw, 1), "node_real_time_factor": round(node_rtf, 1),
              "plan_move_to_ms": round(plan_ms, 1), "primitives": primitives, "tasks": results,
              "tasks_ok": sum(r["ok"] for r in results.values()), "tasks_run": len(results)}
    text = "\n\n".join([
        f"physics real-time factor {raw:.1f}x (bare mj_step), {node_rtf:.1f}x through the node; "
        f"MoveTo planning {plan_ms:.1f} ms",
        table(["primitive", "count", "sim s", "wall s", "x real time"],
              [[k, v["count"], v["sim_s"], v["wall_s"], v["speedup"]] for k, v in primitives.items()],
              "each primitive (mean)"),
        table(["task/seed", "ok", "sim s", "wall s", "reason"],
              [[k, v["ok"], v["sim_s"], v["wall_s"], v["reason"]] for k, v in results.items()], "tasks"),
    ])
    emit(result, args.json, text)
    return 0 if result["tasks_ok"] == result["tasks_run"] else 1
