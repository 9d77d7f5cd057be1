"""Every task scenario end to end in the closed loop: simulated operator -> hand frames ->
classifiers -> fuser -> executor -> simulated arm, judged on the simulator's ground truth."""
from __future__ import annotations

import pytest

from pipelines.scenario_run import run_scenario
from pipelines.scenarios import load_scenario, scenario_names


@pytest.mark.parametrize("name", scenario_names())
def test_scenario(name):
    out = run_scenario(name, seed=0)
    assert out.success, out.story()
    assert out.intents, "the operator's gestures produced no intent"


@pytest.mark.parametrize("name", ["put_into_bowl", "swap", "put_into_occupied_bowl"])
def test_study_tasks_hold_for_another_user_and_world(name):
    """Another seed changes the simulated user (hand size, timing, pointing bias) and the object
    placements."""
    out = run_scenario(name, seed=3)
    assert out.success, out.story()


def test_every_scenario_declares_a_valid_checkable_goal():
    for name in scenario_names():
        s = load_scenario(name)
        assert s.success and s.operator.strip(), name
        assert 0 <= s.complexity <= 3
    assert {n for n in scenario_names() if load_scenario(n).study} == {"put_into_bowl", "swap", "put_into_occupied_bowl"}


def test_a_new_sentence_supersedes_the_wrong_one():
    out = run_scenario("corrected_by_new_sentence", seed=0)
    assert out.intents == ["put spam bowl", "put can bowl"]
    assert out.results == ["cancelled", "succeeded"], out.results
    # the run's story (what a failure message shows) tells both sentences as the fuser read them
    told = [line.split("s] ", 1)[1] for line in out.trace if " complete " in line]
    assert told == ["sentence 1 complete put [object=spam container=bowl] missing -",
                    "sentence 2 complete put [object=can container=bowl] missing -"], out.story()


KINEMATIC_QUICK = ["put_into_bowl", "open_drawer", "pour_into_bowl", "stack_three"]


@pytest.mark.parametrize("name", KINEMATIC_QUICK + [
    pytest.param(n, marks=pytest.mark.slow) for n in scenario_names() if n not in KINEMATIC_QUICK])
def test_scenario_on_the_kinematic_backend(name):
    """The same closed loop and checks with the kinematic world behind the robot protocol (a few by
    default, every scenario in the slow tier; all of them, timed: ``gesturebot bench backends``)."""
    out = run_scenario(name, seed=0, sim_overrides={"backend": "kinematic"})
    assert out.success, out.story()
