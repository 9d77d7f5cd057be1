"""``gesturebot bench scenarios [--json]``: the user study's three tasks (put into bowl, swap, put
into an occupied bowl) under direct teleoperation, low-level action gestures and high-level action
gestures, in the closed loop, for several seeds (each seed: another scene jitter and another
simulated user).

Per run: completion_s = sim time from the operator's first hand frame until the task's success
checks (pipelines/scenarios.py, on the simulator's ground truth, evaluated every 0.5 s) hold;
user_s = time the operator's hand is in view; success = the checks held before the timeout;
commands_done_s = until the last intent ended (teleoperation: the closing thumbs up), also for
runs whose checks failed.
Scripts per task and mode: data/study_modes.yaml. Plots: out/bench/scenarios_*.png.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import yaml

from pipelines.bench._report import emit, table

TASKS = ("put_into_bowl", "swap", "put_into_occupied_bowl")
MODES = ("teleop", "low_level", "high_level")
# the research system's earlier user study (s): completion per task, and the user's own time
PAPER = {"teleop": {"put_into_bowl": 48, "swap": 118, "put_into_occupied_bowl": 119},
         "low_level": {"put_into_bowl": 35, "swap": 98, "put_into_occupied_bowl": 104},
         "high_level": {"put_into_bowl": 34, "swap": 40, "put_into_occupied_bowl": 39}}
PAPER_USER = {"high_level": {"put_into_bowl": 7, "swap": 9, "put_into_occupied_bowl": 8}}
CHECK_EVERY_S = 0.5


def study_modes() -> dict:
    from runtime.service import data_dir

    return yaml.safe_load((data_dir() / "study_modes.yaml").read_text())


def run_one(task: str, mode: str, seed: int, timeout_s: float | None = None, echo=None,
            teleop: dict | None = None) -> dict:
    """One closed-loop run; a dict with completion_s, user_s, success, wall_s and details.
    ``teleop``: extra hand_source settings for the teleoperator (fitts_a, fitts_b, reaction_s)."""
    import numpy as np

    from pipelines.scenario_run import build_loop, run_setup
    from pipelines.scenario_watch import Watch
    from pipelines.scenarios import evaluate, load_scenario
    from runtime.codec import decode
    from schemas import HandFrame

    scenario = load_scenario(task)
    script = study_modes()[task][mode]
    trace = Watch(echo)
    view = {"s": 0.0, "last": None}

    def tap(now, topic, payload):
        trace(now, topic, payload)
        if topic == "hand/frame":
            msg = decode(payload, HandFrame)
            if msg.hands:
                if view["last"] is not None:
                    view["s"] += min(msg.stamp - view["last"], 0.1)   # dropped frames still count
                view["last"] = msg.stamp
            else:
                view["last"] = None

    wall0 = time.perf_counter()
    loop, _ = build_loop(scenario, seed, trace)
    loop.tap = tap
    try:
        loop.run_until(lambda: trace.last_sim is not None and len(loop.dispatchers) > 0, 1.0)
        loop.run_until(lambda: False, 0.3)
        problem = run_setup(loop, scenario, trace)
        start_state, robot_start = loop.sim.sim_state(), loop.sim.robot_state()
        bodies = {b.name: b.pose.position for b in start_state.bodies}
        if mode == "teleop":
            cfg = {"source": "teleop", "plan": script, **(teleop or {})}
        else:
            text = scenario.operator if script == "scenario" else script
            for name, pos in bodies.items():
                text = text.replace("{" + name + "}", f"{pos[0]:.3f},{pos[1]:.3f}")
            cfg = {"script": text, "await_robot": True, "use_feedback": True}
        from pipelines.engines.catalog import make_node

        hand = make_node("hand_source", {"source": "operator", "script": scenario.operator, "seed": seed, **cfg})
        loop.add(hand)
        t_add = loop.now
        limit = timeout_s or (240.0 if mode == "teleop" else max(scenario.timeout_s, 150.0))
        completion = None
        while not problem and loop.now - t_add < limit:
            loop.run_until(lambda: False, CHECK_EVERY_S)
            op = hand.operator
            if completion is None:
                end, robot_end = loop.sim.sim_state(), loop.sim.robot_state()
                if all(evaluate(c, start_state, end, robot_start, robot_end)[0] for c in scenario.success):
                    completion = loop.now - (trace.first_hand if trace.first_hand is not None else t_add)
            if completion is not None and (op.done or loop.now - t_add > completion + 20.0):
                break
            if op.done and completion is None and not _busy(trace):
                loop.run_until(lambda: False, 2.0)   # let the last motion settle, check once more
                end, robot_end = loop.sim.sim_state(), loop.sim.robot_state()
                if all(evaluate(c, start_state, end, robot_start, robot_end)[0] for c in scenario.success):
                    completion = loop.now - (trace.first_hand if trace.first_hand is not None else t_add)
                break
        op = hand.operator
        end, robot_end = loop.sim.sim_state(), loop.sim.robot_state()
        checks = [evaluate(c, start_state, end, robot_start, robot_end) for c in scenario.success]
    finally:
        loop.close()
    from schemas import INTENT_ENDED

    t0 = trace.first_hand if trace.first_hand is not None else t_add
    ends = [trace.status[i.id].stamp for i in trace.intents if i.id in trace.status
            and trace.status[i.id].state in INTENT_ENDED]
    out = {"task": task, "mode": mode, "seed": seed, "success": completion is not None,
           "commands_done_s": (max(ends) - t0) if ends else None,   # the last intent ended
           "completion_s": completion, "user_s": view["s"], "wall_s": time.perf_counter() - wall0,
           "sim_s": loop.now - t_add, "reason": problem,
           "checks": [f"{'ok' if ok else 'FAIL'} {detail}" for ok, detail in checks],
           "intents": [f"{i.action} {' '.join(i.objects)}".strip() for i in trace.intents]}
    if hasattr(op, "phases"):
        out["phases"] = {k: round(float(v), 2) for k, v in sorted(op.phases.items())}
    for k in ("moves", "clutches", "corrections", "grasp_retries"):
        if hasattr(op, k):
            out[k] = getattr(op, k)
    _ = np
    return out


def _busy(trace) -> bool:
    from schemas import INTENT_ENDED

    return any(i.id not in trace.status or (trace.status[i.id].state not in INTENT_ENDED and i.action != "teleop")
               for i in trace.intents)


def _mean(v):
    v = [x for x in v if x is not None]
    return sum(v) / len(v) if v else None


def _std(v):
    v = [x for x in v if x is not None]
    if len(v) < 2:
        return 0.0 if v else None
    m = sum(v) / len(v)
    return math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))


def summarise(runs: list[dict], tasks, modes) -> dict:
    res: dict = {"modes": {}, "runs": runs}
    for mode in modes:
        res["modes"][mode] = {}
        for task in tasks:
            rs = [r for r in runs if r["task"] == task and r["mode"] == mode]
            ok = [r for r in rs if r["success"]]
            res["modes"][mode][task] = {
                "completion_s": _mean([r["completion_s"] for r in ok]),
                "completion_std": _std([r["completion_s"] for r in ok]),
                "user_s": _mean([r["user_s"] for r in rs]),
                "user_std": _std([r["user_s"] for r in rs]),
                "success_rate": len(ok) / len(rs) if rs else 0.0,
                "commands_done_s": _mean([r["commands_done_s"] for r in rs]),
                "seeds": [r["seed"] for r in rs]}
    if "teleop" in modes and "high_level" in modes:
        res["reduction_vs_teleop"] = {}
        for task in tasks:
            t, h = res["modes"]["teleop"][task]["completion_s"], res["modes"]["high_level"][task]["completion_s"]
            res["reduction_vs_teleop"][task] = None if not t or h is None else 1.0 - h / t
        red = [v for v in res["reduction_vs_teleop"].values()]
        users = [res["modes"]["high_level"][t]["user_s"] for t in tasks]
        res["target_met"] = (all(v is not None and v >= 0.6 for v in red)
                             and all(u is not None and u < 5.0 for u in users))
    return res


def plot(res: dict, tasks, modes, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / len(modes)
    for ax, key, title in ((axes[0], "completion_s", "completion time"), (axes[1], "user_s", "user time")):
        for i, mode in enumerate(modes):
            vals = [res["modes"][mode][t][key] or 0.0 for t in tasks]
            errs = [res["modes"][mode][t][key.replace("_s", "_std")] or 0.0 for t in tasks]
            xs = [j + (i - (len(modes) - 1) / 2) * width for j in range(len(tasks))]
            ax.bar(xs, vals, width, yerr=errs, capsize=3, label=mode)
            for x, t in zip(xs, tasks):
                if key == "completion_s" and res["modes"][mode][t]["success_rate"] == 0:
                    ax.text(x, 2, "failed", rotation=90, ha="center", va="bottom", fontsize=7)
            if key == "completion_s":
                ax.scatter(xs, [PAPER[mode][t] for t in tasks], marker="_", s=300, color="k", zorder=3,
                           label="earlier study" if i == 0 else None)
        ax.set_xticks(range(len(tasks)))
        ax.set_xticklabels([t.replace("_", " ") for t in tasks], fontsize=8)
        ax.set_ylabel("s")
        ax.set_title(title)
        ax.legend(fontsize=7)
    fig.tight_layout()
    p = out_dir / "scenarios_times.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(str(p))
    return paths


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="gesturebot bench scenarios", description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    ap.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 (scene jitter and simulated user)")
    ap.add_argument("--timeout", type=float, default=None, help="sim seconds per run")
    ap.add_argument("--out", default="out/bench")
    ap.add_argument("--no-plot", action="store_true")
    ap.add_argument("--fitts-a", type=float, default=None, help="teleoperator Fitts intercept (s), default 0.20")
    ap.add_argument("--fitts-b", type=float, default=None, help="teleoperator Fitts slope (s/bit), default 0.20")
    ap.add_argument("--reaction", type=float, default=None, help="teleoperator reaction time (s), default 0.25")
    ap.add_argument("--depth-error", type=float, default=None,
                    help="teleoperator's depth misjudgement, sd as a fraction of viewing distance, default 0.015")
    ap.add_argument("--lateral-error", type=float, default=None,
                    help="the same across the line of sight, default 0.003")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    teleop = {k: v for k, v in (("fitts_a", args.fitts_a), ("fitts_b", args.fitts_b), ("reaction_s", args.reaction),
                                ("depth_error", args.depth_error), ("lateral_error", args.lateral_error))
              if v is not None}
    runs = []
    n = len(args.tasks) * len(args.modes) * args.seeds
    for task in args.tasks:
        for mode in args.modes:
            for seed in range(args.seeds):
                r = run_one(task, mode, seed, args.timeout, teleop=teleop)
                runs.append(r)
                c = f"{r['completion_s']:.1f} s" if r["completion_s"] is not None else "FAILED"
                extra = f" clutches {r['clutches']} sub-moves {r['moves']}" if "clutches" in r else ""
                print(f"[{len(runs)}/{n}] {task} {mode} seed {seed}: {c}, user {r['user_s']:.1f} s"
                      f"{extra} (wall {r['wall_s']:.0f} s){' ' + r['reason'] if r['reason'] else ''}",
                      file=sys.stderr, flush=True)
    res = summarise(runs, args.tasks, args.modes)
    if not args.no_plot:
        res["plots"] = plot(res, args.tasks, args.modes, Path(args.out))
    rows = []
    for task in args.tasks:
        for mode in args.modes:
            m = res["modes"][mode][task]
            rows.append([task, mode, _f(m["completion_s"]), _f(m["completion_std"]), _f(m["user_s"]),
                         f"{m['success_rate']:.0%}", _f(m["commands_done_s"]), PAPER[mode][task],
                         PAPER_USER.get(mode, {}).get(task, "-")])
    text = table(["task", "mode", "completion s", "+-", "user s", "success", "cmds done s", "study s",
                  "study user s"], rows,
                 title=f"study tasks, {args.seeds} seed(s) each (mean over successful runs)")
    if "reduction_vs_teleop" in res:
        text += "\nhigh-level vs teleoperation, completion time cut: " + ", ".join(
            f"{t} {_pct(v)}" for t, v in res["reduction_vs_teleop"].items())
        text += f"\ntarget (>= 60 % cut on every task, user time < 5 s): {'met' if res['target_met'] else 'NOT met'}"
    emit(res, args.json, text)
    return 0


def _f(v):
    return "-" if v is None else round(float(v), 1)


def _pct(v):
    return "-" if v is None else f"{v:.0%}"


if __name__ == "__main__":
    raise SystemExit(main())
