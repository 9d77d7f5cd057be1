"""Run one scenario end to end in the closed loop: simulated operator -> hand frames ->
classifiers -> fuser -> executor -> simulator, judged on the simulator's ground truth."""
from __future__ import annotations

import time
from typing import Callable, Optional

import msgspec

from pipelines.engines.catalog import load_service, make_config
from pipelines.engines.closed_loop import ClosedLoop
from pipelines.scenarios import Scenario, evaluate, load_scenario
from runtime.codec import decode
from schemas import INTENT_ENDED, BtStatus, Intent, RobotState, SimState
from schemas.keys import TOPICS

TERMINAL = INTENT_ENDED  # an intent the executor is done with


class Outcome(msgspec.Struct, kw_only=True):
    scenario: str
    seed: int
    success: bool
    checks: list[tuple[str, bool, str]]
    completion_s: float  # sim time from the operator's first frame to the task's end
    user_s: float  # sim time the operator spent gesturing
    intents: list[str]
    results: list[str]
    wall_s: float
    sim_wall_s: float = 0.0  # of wall_s, the simulator's: advancing the world (sim_robot's wall_s)
    world_wall_s: float = 0.0  # of sim_wall_s, the backend's steps alone (physics or kinematics)
    reason: str = ""


class Trace:
    """Watches the bus of a closed loop: intents, executor results, operator activity; passes
    every message on to ``sink(sim_time, topic, payload)`` (a recorder) when given."""

    def __init__(self, echo: Optional[Callable[[str], None]] = None,
                 sink: Optional[Callable[[float, str, bytes], None]] = None) -> None:
        self.echo = echo
        self.sink = sink
        self.intents: list[Intent] = []
        self.status: dict[str, BtStatus] = {}
        self.first_hand: Optional[float] = None
        self.last_hand: Optional[float] = None
        self.robot: Optional[RobotState] = None
        self.sim: Optional[SimState] = None
        self._last_plan: dict[str, int] = {}

    def __call__(self, now: float, topic: str, payload: bytes) -> None:
        if self.sink is not None:
            self.sink(now, topic, payload)
        if topic not in ("intent", "bt/status", "hand/frame", "robot/state", "sim/state", "feedback"):
            return
        msg = decode(payload, TOPICS[topic])
        if topic == "hand/frame" and msg.hands:
            self.first_hand = self.first_hand if self.first_hand is not None else msg.stamp
            self.last_hand = msg.stamp
        elif topic == "robot/state":
            self.robot = msg
        elif topic == "sim/state":
            self.sim = msg
        elif topic == "intent":
            self.intents.append(msg)
            self._say(now, f"intent {msg.action} {' '.join(msg.objects)} {dict(msg.params) or ''}".rstrip())
        elif topic == "feedback":
            self._say(now, f"{'!' if msg.level != 'info' else ' '} {msg.text}")
        elif topic == "bt/status" and msg.intent_id:
            old = self.status.get(msg.intent_id)
            self.status[msg.intent_id] = msg
            if len(msg.plan) > self._last_plan.get(msg.intent_id, 0):
                self._last_plan[msg.intent_id] = len(msg.plan)
                self._say(now, f"  step: {msg.plan[-1]}")
            if msg.state in TERMINAL and (old is None or old.state != msg.state):
                self._say(now, f"  {msg.state}{': ' + msg.reason if msg.reason else ''}")

    def _say(self, now: float, text: str) -> None:
        if self.echo:
            self.echo(f"[{now:7.2f}s] {text}")


def pipeline_plan():
    """The default dataflow's nodes (compose.yaml, default profile, with its settings), less the
    simulator and the hand source, which every scenario configures itself."""
    from pipelines.engines.compose import default_path, load
    from pipelines.engines.lockstep import nodes_from_compose

    compose = load(default_path())
    return nodes_from_compose(compose, sources=("sim_robot", "hand_source"), only=compose.select()).nodes


def pipeline_nodes() -> list:
    return [p.node for p in pipeline_plan()]


def build_loop(scenario: Scenario, seed: int, trace: Trace, operator: Optional[dict] = None,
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
    loop = ClosedLoop(sim, [p.node for p in plan], tap=trace, configs=configs)
    return loop, hand


def run_setup(loop: ClosedLoop, scenario: Scenario, trace: Trace) -> str:
    """Intents that set the stage (e.g. the robot already holds the can); '' when all succeeded."""
    for i, step in enumerate(scenario.setup):
        intent = Intent(stamp=loop.now, id=f"setup{i}", action=step.action, objects=step.objects, params=step.params)
        loop.publish("intent", intent)
        loop.run_until(lambda: trace.status.get(intent.id) is not None and trace.status[intent.id].state in TERMINAL, 60)
        result = trace.status.get(intent.id)
        if result is None or result.state != "succeeded":
            return f"setup {step.action} {' '.join(step.objects)}: {result.reason if result else 'no result'}"
    return ""


def run_scenario(name: str, seed: int = 0, echo: Optional[Callable[[str], None]] = None,
                 operator: Optional[dict] = None, sim_overrides: Optional[dict] = None,
                 sink: Optional[Callable[[float, str, bytes], None]] = None) -> Outcome:
    scenario = load_scenario(name)
    trace = Trace(echo, sink)
    wall0 = time.perf_counter()
    loop, hand = build_loop(scenario, seed, trace, operator, sim_overrides, log_inputs=sink is not None)
    try:
        loop.run_until(lambda: trace.sim is not None, 1.0)
        loop.run_until(lambda: False, 0.3)  # perception settles
        problem = run_setup(loop, scenario, trace)
        start_state, robot_start = loop.sim.sim_state(), loop.sim.robot_state()
        if not problem:
            loop.add(hand)
            loop.run_until(lambda: finished(trace, hand), scenario.timeout_s)
        end_state, robot_end = loop.sim.sim_state(), loop.sim.robot_state()
    finally:
        loop.close()
    checks = []
    for check in scenario.success:
        ok, detail = evaluate(check, start_state, end_state, robot_start, robot_end)
        checks.append((describe(check), ok, detail))
    user = [i for i in trace.intents if not i.id.startswith("setup")]
    results = [trace.status[i.id].state if i.id in trace.status else "none" for i in user]
    t0 = trace.first_hand if trace.first_hand is not None else end_state.stamp
    done = max([trace.status[i.id].stamp for i in user if i.id in trace.status] + [t0])
    return Outcome(scenario=scenario.name, seed=seed, success=not problem and all(ok for _, ok, _ in checks),
                   checks=checks, completion_s=done - t0,
                   user_s=(trace.last_hand - trace.first_hand) if trace.first_hand is not None else 0.0,
                   intents=[f"{i.action} {' '.join(i.objects)}".strip() for i in user], results=results,
                   wall_s=time.perf_counter() - wall0, sim_wall_s=loop.sim.wall_s,
                   world_wall_s=loop.sim.world_wall_s, reason=problem)


def finished(trace: Trace, hand) -> bool:
    """The operator is done and every intent it caused has ended."""
    if not getattr(getattr(hand, "operator", None), "done", False):
        return False
    user = [i for i in trace.intents if not i.id.startswith("setup")]
    return all(i.id in trace.status and trace.status[i.id].state in TERMINAL for i in user)


def describe(check) -> str:
    (key, value), = ((k, v) for k, v in msgspec.structs.asdict(check).items() if v is not None)
    return f"{key} {value}"
