"""``gesturebot bench deictic``: the pointing experiment on the 3 x 3 grid, in the simulator.

Nine objects 0.2 m apart (data/scenes/grid9.yaml). Each simulated user points at every object in
turn ("grab; point gXY", one sentence each) with a systematic offset of their own plus a fresh
error per pointing (together about 7 deg mean angular error, as measured for human pointing:
Breuer et al. 2010, 7.28 deg) and physiological tremor; the pipeline (static classifier, intent
fuser with deixis) picks the object. Without feedback the user points once; with feedback the
user sees the highlighted candidate and corrects while it is wrong. Accuracy = the intent names
the object the user meant; reported overall and per grid position.

Also reported: the same users without feedback but with the fuser's online offset calibration
(``calibrate=true``), and the *ceiling* without feedback: the accuracy of an ideal decoder that
picks the object nearest in angle to a ray carrying only the users' error model (offset + jitter,
no tremor or sensor noise), from the hand positions the users pointed from - what no deixis method
can beat for single pointings at this geometry and noise; and that ceiling for a user whose offset
is known exactly (only the per-pointing jitter left), the best any calibration can give.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from pipelines.bench._report import emit, table
from pipelines.engines.catalog import make_node
from pipelines.engines.closed_loop import ClosedLoop
from runtime.codec import decode
from runtime.geometry import angle_between
from schemas import Deixis, Intent

GRID = [f"g{r}{c}" for r in range(3) for c in range(3)]


def run_user(seed: int, feedback: bool, bias_deg: float, jitter_deg: float, calibrate: bool = False) -> dict:
    order = list(np.random.default_rng(1000 + seed).permutation(GRID))
    script = " | ".join(f"grab; point {t}" for t in order)
    intents: dict[int, Intent] = {}
    rays: dict[int, list] = {}

    def tap(now, topic, payload):
        if topic == "intent":
            msg = decode(payload, Intent)
            intents[msg.episode_id] = msg
        elif topic == "deixis":
            msg = decode(payload, Deixis)
            rays.setdefault(msg.episode_id, []).append((msg.ray_origin, msg.ray_direction))

    sim = make_node("sim_robot", {"scene": "grid9", "seed": seed})
    nodes = [make_node("pose_source"), make_node("static_classifier"),
             make_node("intent_fuser", {"calibrate": calibrate})]
    loop = ClosedLoop(sim, nodes, tap=tap)
    hand = make_node("hand_source", {"source": "operator", "script": script, "seed": seed, "use_feedback": feedback,
                                     "point_bias_deg": bias_deg, "point_jitter_deg": jitter_deg})
    loop.add(hand)
    loop.run_until(lambda: hand.operator.done and loop.now > 1.0, 120.0)
    loop.run_until(lambda: False, 1.0)
    positions = {b.name: np.asarray(b.pose.position) for b in sim.sim_state().bodies}
    loop.close()
    hits, errors, origins = {}, [], []
    episodes = sorted(rays)
    for k, target in enumerate(order):
        ep = episodes[k] if k < len(episodes) else None
        got = intents.get(ep).target_object if ep in intents else None
        hits[target] = got == target
        if ep is not None:  # the pointing's typical error (the median skips the swings in and out)
            errors.append(float(np.median([math.degrees(angle_between(d, positions[target] - np.asarray(o)))
                                           for o, d in rays[ep]])))
            origins.append((np.median([o for o, _ in rays[ep]], axis=0), target))
    return {"hits": hits, "errors": errors, "origins": origins,
            "positions": {t: positions[t] for t in GRID}}


def ceiling(runs: list[dict], bias_deg: float, jitter_deg: float, draws: int = 400, seed: int = 0) -> dict:
    """Accuracy per grid position of an ideal decoder (nearest object in angle) on rays from the
    users' hand positions carrying only the operator's error model: a per-user offset of size
    |N(bias, bias/3)| in a random direction plus N(0, jitter) per axis per pointing."""
    rng = np.random.default_rng(seed)
    hits: dict[str, list[float]] = {t: [] for t in GRID}
    for run in runs:
        pos = run["positions"]
        centres = np.array([pos[t] for t in GRID])
        for origin, target in run["origins"]:
            d0 = pos[target] - origin
            d0 = d0 / np.linalg.norm(d0)
            side = np.cross(d0, (0.0, 0.0, 1.0))
            side /= np.linalg.norm(side)
            up = np.cross(side, d0)
            direction = rng.normal(0, 1, (draws, 2))
            offset = direction / np.linalg.norm(direction, axis=1, keepdims=True) * np.abs(
                rng.normal(bias_deg, bias_deg / 3, (draws, 1)))
            err = np.radians(offset + rng.normal(0, jitter_deg, (draws, 2)))
            rays = d0 + np.tan(err[:, :1]) * side + np.tan(err[:, 1:]) * up
            rays /= np.linalg.norm(rays, axis=1, keepdims=True)
            to = centres - origin
            to /= np.linalg.norm(to, axis=1, keepdims=True)
            chosen = np.argmax(rays @ to.T, axis=1)
            hits[target].append(float(np.mean(chosen == GRID.index(target))))
    per_pos = {t: float(np.mean(v)) for t, v in hits.items() if v}
    return {"accuracy": float(np.mean(list(per_pos.values()))), "per_position": per_pos}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gesturebot bench deictic")
    p.add_argument("--users", type=int, default=8, help="simulated users (seeds)")
    p.add_argument("--bias-deg", type=float, default=4.0, help="typical systematic pointing offset per user")
    p.add_argument("--jitter-deg", type=float, default=3.0, help="error added per pointing")
    p.add_argument("--plot", default="out/bench/deictic.png")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    results, t0 = {}, time.perf_counter()
    conditions = {False: (False, False), "calibrated": (False, True), True: (True, False)}
    for name, (feedback, calibrate) in conditions.items():
        runs = []
        for seed in range(args.users):
            runs.append(run_user(seed, feedback, args.bias_deg, args.jitter_deg, calibrate))
            print(f"  deictic: feedback={feedback} calibrate={calibrate} user {seed + 1}/{args.users} "
                  f"({sum(runs[-1]['hits'].values())}/9)", flush=True, file=sys.stderr)
        per_pos = {t: float(np.mean([r["hits"][t] for r in runs])) for t in GRID}
        errors = [e for r in runs for e in r["errors"]]
        results[name] = {"accuracy": float(np.mean(list(per_pos.values()))), "per_position": per_pos,
                         "mean_error_deg": float(np.mean(errors)) if errors else float("nan")}
        if name is False:
            results["ceiling"] = ceiling(runs, args.bias_deg, args.jitter_deg)
            # a perfectly calibrated user: the offset known and taken off, the jitter left
            results["ceiling_calibrated"] = ceiling(runs, 0.0, args.jitter_deg)
    cols = (False, "calibrated", True, "ceiling", "ceiling_calibrated")
    rows = [(t, *(results[c]["per_position"][t] for c in cols)) for t in GRID]
    rows.append(("all", *(results[c]["accuracy"] for c in cols)))
    text = table(("grid position", "no feedback", "no feedback, calibrating", "feedback", "ceiling, no feedback",
                  "ceiling, offset known"), rows,
                 title=f"Pointing on the 3x3 grid, {args.users} simulated users, mean angular error "
                       f"{results[False]['mean_error_deg']:.1f} deg (research system: 41-69% without, 100% with feedback)")
    save_plot(results, args.plot)
    result = {"accuracy_no_feedback": results[False]["accuracy"], "accuracy_feedback": results[True]["accuracy"],
              "accuracy_no_feedback_calibrated": results["calibrated"]["accuracy"],
              "ceiling_no_feedback": results["ceiling"]["accuracy"],
              "ceiling_no_feedback_offset_known": results["ceiling_calibrated"]["accuracy"],
              "per_position_no_feedback": results[False]["per_position"],
              "per_position_feedback": results[True]["per_position"],
              "per_position_ceiling": results["ceiling"]["per_position"],
              "mean_angular_error_deg": results[False]["mean_error_deg"], "users": args.users,
              "bias_deg": args.bias_deg, "jitter_deg": args.jitter_deg,
              "wall_s": time.perf_counter() - t0, "plot": args.plot}
    emit(result, args.json, text)
    return 0


def save_plot(results: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pathlib import Path

    fig, axes = plt.subplots(1, 2, figsize=(8, 3.6))
    for ax, feedback in zip(axes, (False, True)):
        grid = np.array([[results[feedback]["per_position"][f"g{r}{c}"] for c in range(3)] for r in range(3)])
        ax.imshow(grid, vmin=0, vmax=1, cmap="RdYlGn")
        for r in range(3):
            for c in range(3):
                ax.text(c, r, f"{grid[r, c]:.0%}", ha="center", va="center")
        ax.set_title(f"{'with' if feedback else 'without'} feedback: {results[feedback]['accuracy']:.0%}")
        ax.set_xticks(range(3), ["y=-0.2", "0", "0.2"])
        ax.set_yticks(range(3), ["x=0.35", "0.55", "0.75"])
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
