"""Run one scenario end to end in the closed loop: simulated operator -> hand frames ->
classifiers -> fuser -> executor -> simulator, judged on the simulator's ground truth."""
from __future__ import annotations

import time
from typing import Callable, Optional

from pipelines.engines.catalog import load_service, make_config
from pipelines.engines.closed_loop import ClosedLoop
from pipelines.scenario_watch import Outcome, Watch, judge
from pipelines.scenarios import Scenario, load_scenario
from schemas import Intent

def pipeline_plan():
    """The default dataflow's nodes (compose.yaml, default profile, with its settings), less the
    simulator and the hand source, which every scenario configures itself."""
    from pipelines.engines.compose import default_path, load
    from pipelines.engines.lockstep import nodes_from_compose

    compose = load(default_path())
    return nodes_from_compose(compose, sources=("sim_robot", "hand_source"), only=compose.select()).nodes


def pipeline_nodes() -> list:
    return [p.node for p in pipeline_plan()]


def build_loop(scenario: Scenario, seed: int, watch: Watch, operator: Optional[dict] = None,
               sim_overrides: Optional[dict] = None, log_inputs: bool = False) -> tuple[ClosedLoop, object]:
    """The scenario's closed loop and its (not yet added) simulated operator; with ``log_inputs``
    every node publishes its input log, for a recording that ``replay --check`` can check."""
    sim_config = make_config("sim_robot", {"scene": scenario.scene, "seed": seed, **(sim_overrides or {})})
    # the operator sees the system's feedback (the highlighted candidate) and corrects its aim,
    # as a user in front of the viewer would
    hand_config = make_config("hand_source", {"source": "operator", "script": scenario.operator, "seed": seed,
                                              "use_feedback": True, **(operator or {})})
    sim, hand = load_service("sim_robot")[0](sim_config), load_service("hand_source")[0](hand_config)
    plan = pipeline_plan()
    configs = {sim: sim_config, hand: hand_config, **{p.node: p.config for p in plan}} if log_inputs else None
    loop = ClosedLoop(sim, [p.node for p in plan], tap=watch, configs=configs)
    return loop, hand


def run_setup(loop: ClosedLoop, scenario: Scenario, watch: Watch) -> str:
    """Intents that set the stage (e.g. the robot already holds the can); '' when all succeeded."""
    for i, step in enumerate(scenario.setup):
        intent = Intent(stamp=loop.now, id=f"setup{i}", action=step.action, objects=step.objects, params=step.params,
                        side_grasp=step.side_grasp)
        loop.publish("intent", intent)
        loop.run_until(lambda: watch.ended([intent]), 60)
        result = watch.status.get(intent.id)
        if result is None or result.state != "succeeded":
            return f"setup {step.action} {' '.join(step.objects)}: {result.reason if result else 'no result'}"
    return ""


def run_scenario(name: str, seed: int = 0, echo: Optional[Callable[[str], None]] = None,
                 operator: Optional[dict] = None, sim_overrides: Optional[dict] = None,
                 sink: Optional[Callable[[float, str, bytes], None]] = None) -> Outcome:
    scenario = load_scenario(name)
    watch = Watch(echo, sink)
    wall0 = time.perf_counter()
    loop, hand = build_loop(scenario, seed, watch, operator, sim_overrides, log_inputs=sink is not None)
    try:
        loop.run_until(lambda: watch.last_sim is not None, 1.0)
        loop.run_until(lambda: False, 0.3)  # perception settles
        problem = run_setup(loop, scenario, watch)
        start_state, robot_start = loop.sim.sim_state(), loop.sim.robot_state()
        if not problem:
            loop.add(hand)
            loop.run_until(lambda: finished(watch, hand), scenario.timeout_s)
        end_state, robot_end = loop.sim.sim_state(), loop.sim.robot_state()
    finally:
        loop.close()
    # the world from the simulator itself, not from the bus: ground truth at the very start and end
    return judge(scenario, seed, watch, start_state, end_state, robot_start, robot_end,
                 time.perf_counter() - wall0, problem, sim_wall_s=loop.sim.wall_s, world_wall_s=loop.sim.world_wall_s)


def finished(watch: Watch, hand) -> bool:
    """The operator is done and every intent it caused has ended."""
    return getattr(getattr(hand, "operator", None), "done", False) and watch.ended()
