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
from pipelines.scenario_watch import WATCHED, Outcome, Watch, judge
from pipelines.scenarios import load_scenario
from runtime.bus import Bus
from runtime.config import BusConfig, load_bus_config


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
        for topic in WATCHED:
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
    return judge(scenario, seed, watch, watch.first_sim, watch.last_sim, watch.first_robot, watch.last_robot,
                 time.perf_counter() - wall0)
