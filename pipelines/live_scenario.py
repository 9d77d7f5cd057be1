"""Run a scenario over live Zenoh: every service of compose.yaml in its own process, started by the
runner with the scenario's scene and operator script, judged from the bus by a plain subscriber
(first and last sim/state: the simulator's ground truth)."""
from __future__ import annotations

import dataclasses
import io
import os
import threading
import time
from typing import Optional

from pipelines.engines.compose import default_path, load
from pipelines.engines.runner import Runner
from pipelines.scenario_run import TERMINAL, Outcome, describe
from pipelines.scenarios import evaluate, load_scenario
from runtime.bus import Bus
from runtime.codec import decode
from runtime.config import BusConfig, load_bus_config
from schemas import BtStatus, HandFrame, Intent, RobotState, SimState


class Watch:
    """What a bus client sees of the run."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.first_sim: Optional[SimState] = None
        self.last_sim: Optional[SimState] = None
        self.first_robot: Optional[RobotState] = None
        self.last_robot: Optional[RobotState] = None
        self.intents: list[Intent] = []
        self.status: dict[str, BtStatus] = {}
        self.first_hand: Optional[float] = None
        self.last_hand: Optional[float] = None

    def on(self, topic: str, payload: bytes) -> None:
        with self.lock:
            if topic == "sim/state":
                self.last_sim = decode(payload, SimState)
                self.first_sim = self.first_sim or self.last_sim
            elif topic == "robot/state":
                self.last_robot = decode(payload, RobotState)
                self.first_robot = self.first_robot or self.last_robot
            elif topic == "intent":
                self.intents.append(decode(payload, Intent))
            elif topic == "bt/status":
                msg = decode(payload, BtStatus)
                if msg.intent_id:
                    self.status[msg.intent_id] = msg
            elif topic == "hand/frame":
                msg = decode(payload, HandFrame)
                if msg.hands:
                    self.first_hand = self.first_hand if self.first_hand is not None else msg.stamp
                    self.last_hand = msg.stamp

    def done(self, quiet_s: float = 2.0) -> bool:
        """An intent has ended and the operator's hand has been gone a while."""
        with self.lock:
            if not self.intents or self.last_sim is None or self.last_hand is None:
                return False
            ended = all(i.id in self.status and self.status[i.id].state in TERMINAL for i in self.intents)
            return ended and self.last_sim.stamp - self.last_hand > quiet_s


def scenario_compose(name: str, seed: int, speed: float, script: Optional[str] = None):
    """The default compose file with this scenario's scene, seed and script (or ``script``)."""
    scenario = load_scenario(name)
    compose = load(default_path())
    extra = {"sim_robot": [f"scene={scenario.scene}", f"seed={seed}", f"speed={speed}"],
             # performed once (compose.yaml's operator loops its script so a bare `up` never falls silent)
             "hand_source": [f"script={script or scenario.operator}", f"seed={seed}", "use_feedback=true", "loop=false"]}
    for svc, sets in extra.items():
        spec = compose.services[svc]
        args = [a for s in sets for a in ("--set", s)]
        compose.services[svc] = dataclasses.replace(spec, command=spec.command + args)
    return scenario, compose


def run_live(name: str, seed: int = 0, speed: float = 2.0, bus_cfg: Optional[BusConfig] = None,
             log: Optional[io.TextIOBase] = None, start_timeout_s: float = 90.0) -> Outcome:
    scenario, compose = scenario_compose(name, seed, speed)
    bus_cfg = bus_cfg or load_bus_config()
    env = dict(os.environ, GB_NAMESPACE=bus_cfg.namespace, GB_PORT=str(bus_cfg.port))
    names = [n for n in compose.select() if n != "recorder"]
    runner = Runner(compose, names, out=log or io.StringIO(), color=False, bus_cfg=bus_cfg, env=env)
    thread = threading.Thread(target=runner.run, kwargs={"install_signals": False}, daemon=True)
    watch = Watch()
    wall0 = time.perf_counter()
    with Bus(bus_cfg) as bus:
        for topic in ("sim/state", "robot/state", "intent", "bt/status", "hand/frame"):
            bus.subscribe_topic(topic, watch.on)
        thread.start()
        try:
            deadline = time.monotonic() + start_timeout_s
            while watch.first_sim is None and time.monotonic() < deadline:
                time.sleep(0.1)
            sim_deadline = (watch.first_sim.stamp if watch.first_sim else 0.0) + scenario.timeout_s
            while not watch.done() and time.monotonic() < deadline + scenario.timeout_s / max(speed, 0.1) * 3:
                if watch.last_sim is not None and watch.last_sim.stamp > sim_deadline:
                    break
                time.sleep(0.1)
            time.sleep(0.5)
        finally:
            runner.stop_requested.set()
            thread.join(timeout=60)
    if watch.first_sim is None:
        return Outcome(scenario=name, seed=seed, success=False, checks=[], completion_s=0.0, user_s=0.0,
                       intents=[], results=[], wall_s=time.perf_counter() - wall0,
                       reason="the simulator never published sim/state")
    checks = []
    for check in scenario.success:
        ok, detail = evaluate(check, watch.first_sim, watch.last_sim, watch.first_robot, watch.last_robot)
        checks.append((describe(check), ok, detail))
    t0 = watch.first_hand or watch.first_sim.stamp
    done = max([watch.status[i.id].stamp for i in watch.intents if i.id in watch.status] + [t0])
    return Outcome(scenario=name, seed=seed, success=bool(watch.intents) and all(ok for _, ok, _ in checks),
                   checks=checks, completion_s=done - t0,
                   user_s=(watch.last_hand - watch.first_hand) if watch.first_hand is not None else 0.0,
                   intents=[f"{i.action} {' '.join(i.objects)}".strip() for i in watch.intents],
                   results=[watch.status[i.id].state if i.id in watch.status else "none" for i in watch.intents],
                   wall_s=time.perf_counter() - wall0)
