"""The simulated teleoperator (hand_source source "teleop") in the closed loop, and the study bench."""
from __future__ import annotations

import json

import numpy as np
import pytest

from people.teleoperator import parse_plan


def test_plan_grammar():
    plan = parse_plan("thumbsup | reach can; close; lift; over bowl; lower; open; lift | thumbsup")
    assert [s[0].kind for s in plan] == ["gesture", "reach", "gesture"]
    assert [p.kind for p in plan[1]] == ["reach", "close", "lift", "over", "lower", "open", "lift"]
    assert parse_plan("over 0.4,0.1 z=0.2; reach bowl@start rim")[0][0].target == (0.4, 0.1)
    assert parse_plan("reach bowl rim")[0][0].opts["rim"] is True


def test_teleoperator_moves_end_effector_to_target():
    from pipelines.engines.catalog import make_node
    from pipelines.scenario_run import build_loop
    from pipelines.scenario_watch import Watch
    from pipelines.scenarios import load_scenario

    target = np.array([0.58, -0.05, 0.25])
    trace = Watch()
    loop, _ = build_loop(load_scenario("put_into_bowl"), 0, trace)
    try:
        loop.run_until(lambda: trace.last_sim is not None, 1.0)
        loop.run_until(lambda: False, 0.3)
        hand = make_node("hand_source", {"source": "teleop", "seed": 0,
                                         "plan": f"thumbsup | over {target[0]},{target[1]} z={target[2]}; wait 3"})
        loop.add(hand)
        op = hand.operator
        assert loop.run_until(lambda: any(text.startswith("wait") for _, text in op.log), 60.0), op.log
        loop.run_until(lambda: False, 0.3)
        ee = np.asarray(loop.sim.robot_state().ee_pose.position)
        assert loop.sim.robot_state().mode == "teleop"
    finally:
        loop.close()
    assert np.linalg.norm(ee[:2] - target[:2]) <= 0.02, (ee, op.log)
    assert abs(ee[2] - target[2]) <= 0.04, (ee, op.log)
    assert op.moves >= 1 and op.clutches >= 1          # reaching took sub-movements and a clutch


def test_teleop_pick_and_put_succeeds():
    from pipelines.bench.scenarios import run_one

    results = []
    for seed in (0, 1):
        r = run_one("put_into_bowl", "teleop", seed)
        results.append(r)
        if r["success"]:
            break
    assert any(r["success"] for r in results), results
    r = next(r for r in results if r["success"])
    assert 5.0 < r["completion_s"] < 120.0
    assert r["user_s"] > 0.5 * r["completion_s"]        # teleoperation keeps the user busy throughout
    assert r["intents"][:1] == ["teleop"]


@pytest.mark.parametrize("plot", [True])
def test_bench_reports_each_mode_and_the_study_finding(tmp_path, capsys, plot):
    from pipelines.bench import scenarios

    assert scenarios.main(["--tasks", "put_into_bowl", "--seeds", "1", "--json", "--out", str(tmp_path)]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    modes = {name: mode["put_into_bowl"] for name, mode in res["modes"].items()}
    assert set(modes) == {"teleop", "low_level", "high_level"}
    for name, m in modes.items():
        assert m["success_rate"] == 1.0, (name, m)
        assert 0.0 < m["user_s"] <= m["completion_s"], (name, m)
    # the study's finding, on one seed: one sentence beats steering the arm, and leaves the user free
    assert modes["high_level"]["completion_s"] < modes["teleop"]["completion_s"], modes
    assert modes["high_level"]["user_s"] < 0.5 * modes["teleop"]["user_s"], modes
    assert (tmp_path / "scenarios_times.png").exists()


def test_teleoperator_sees_depth_worse_than_across():
    """A look's estimate of the gripper-to-target offset errs mostly along the line of sight; the
    gap to a support (lowering) is judged as finely as across; longer looks see better."""
    from people.teleoperator import Teleoperator

    op = Teleoperator(parse_plan("reach can"), seed=3, sensor_t=np.array([1.05, 0.0, 0.0]))
    op.ee = np.array([0.45, 0.0, 0.15])
    target = np.array([0.45, 0.0, 0.10])
    u = (target - op.eye) / np.linalg.norm(target - op.eye)
    errs = np.array([op.seen_offset(target) - (target - op.ee) for _ in range(4000)])
    along = errs @ u
    across = errs - np.outer(along, u)
    dist = np.linalg.norm(target - op.eye)
    assert np.std(along) == pytest.approx(op.depth_sd * dist, rel=0.1)
    assert np.std(along) > 3 * np.linalg.norm(across, axis=1).std()
    gap = np.array([op.seen_offset(target, gap=True)[2] - (target - op.ee)[2] for _ in range(4000)])
    assert np.std(gap) < 0.5 * np.std(errs[:, 2])
    later = np.array([op.seen_offset(target, looks=4) - (target - op.ee) for _ in range(4000)]) @ u
    assert np.std(later) == pytest.approx(np.std(along) / 2, rel=0.15)
