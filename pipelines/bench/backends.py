"""``gesturebot bench backends [--json] [--seed N] [--only a,b]``: every task scenario end to end
(the closed loop of pipelines/scenario_run.py) on each sim_robot backend, in one run, interleaved
per scenario so machine load falls on both alike, after one untimed warm-up run per backend:
success per backend, wall seconds, and the speed ratios of the kinematic backend over MuJoCo: end
to end (total MuJoCo wall s / total kinematic wall s, every node of the loop included: the hand
source, classifiers, fuser and executor cost the same on both), the simulator's own (sim_robot's
wall s advancing the world: control, planning, the backend, robot/state and sim/state) and the
backend's steps alone (MuJoCo's physics steps vs the kinematic update; planning and the protocol
are shared and excluded).
"""
from __future__ import annotations

import argparse

from pipelines.bench._report import emit, table

BACKENDS = ("mujoco", "kinematic")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gesturebot bench backends")
    p.add_argument("--json", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--only", default="", help="comma-separated scenario names (default: all)")
    args = p.parse_args(argv)

    from pipelines.scenario_run import run_scenario
    from pipelines.scenarios import scenario_names

    names = [n for n in args.only.split(",") if n] or scenario_names()
    for backend in BACKENDS:  # imports, model files and MuJoCo's first compile: paid once, before timing
        run_scenario(names[0], seed=args.seed, sim_overrides={"backend": backend})
    runs: dict[str, dict] = {}
    for name in names:
        runs[name] = {}
        for backend in BACKENDS:
            out = run_scenario(name, seed=args.seed, sim_overrides={"backend": backend})
            failed = out.reason or "; ".join(f"{c}: {d}" for c, ok, d in out.checks if not ok)
            runs[name][backend] = {"ok": out.success, "wall_s": round(out.wall_s, 2),
                                   "sim_wall_s": round(out.sim_wall_s, 2), "world_wall_s": round(out.world_wall_s, 3),
                                   "completion_s": round(out.completion_s, 1), "why": failed}
    total = {b: sum(r[b]["wall_s"] for r in runs.values()) for b in BACKENDS}
    sim = {b: sum(r[b]["sim_wall_s"] for r in runs.values()) for b in BACKENDS}
    world = {b: sum(r[b]["world_wall_s"] for r in runs.values()) for b in BACKENDS}
    ok = {b: sum(r[b]["ok"] for r in runs.values()) for b in BACKENDS}
    ratio, sim_ratio = total["mujoco"] / total["kinematic"], sim["mujoco"] / sim["kinematic"]
    world_ratio = world["mujoco"] / world["kinematic"]
    result = {"runs": runs, "wall_s": total, "sim_wall_s": sim, "world_wall_s": world, "ok": ok, "run": len(runs),
              "seed": args.seed, "speed_ratio": round(ratio, 2), "sim_speed_ratio": round(sim_ratio, 2),
              "world_speed_ratio": round(world_ratio, 1)}
    rows = [[n, r["mujoco"]["ok"], r["kinematic"]["ok"], r["mujoco"]["wall_s"], r["kinematic"]["wall_s"],
             r["mujoco"]["sim_wall_s"], r["kinematic"]["sim_wall_s"],
             round(r["mujoco"]["sim_wall_s"] / max(r["kinematic"]["sim_wall_s"], 1e-9), 1),
             r["mujoco"]["why"] or r["kinematic"]["why"]] for n, r in runs.items()]
    text = "\n\n".join([
        table(["scenario", "mujoco ok", "kinematic ok", "mujoco wall s", "kinematic wall s", "mujoco sim s",
               "kinematic sim s", "sim x", "failed checks"],
              rows, f"every scenario on both backends (seed {args.seed}; sim s: the simulator's own wall s)"),
        f"succeeded: mujoco {ok['mujoco']}/{len(runs)}, kinematic {ok['kinematic']}/{len(runs)}\n"
        f"end to end: mujoco {total['mujoco']:.1f} s, kinematic {total['kinematic']:.1f} s: {ratio:.1f}x faster\n"
        f"the rest of the loop (hand source, classifiers, fuser, executor, routing, set-up): "
        f"mujoco {total['mujoco'] - sim['mujoco']:.1f} s, kinematic {total['kinematic'] - sim['kinematic']:.1f} s\n"
        f"the simulator alone: mujoco {sim['mujoco']:.1f} s, kinematic {sim['kinematic']:.1f} s: {sim_ratio:.1f}x faster\n"
        f"the backend's steps alone: mujoco {world['mujoco']:.2f} s, kinematic {world['kinematic']:.2f} s: "
        f"{world_ratio:.1f}x faster",
    ])
    emit(result, args.json, text)
    return 0 if ok["kinematic"] == len(runs) and ok["mujoco"] == len(runs) else 1
