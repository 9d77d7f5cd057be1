"""The user-study tasks over live Zenoh: every service of compose.yaml in its own process, started
by the runner, the simulated operator gesturing, judged from the bus on the simulator's ground
truth."""
from __future__ import annotations

import pytest

from pipelines.live_scenario import run_live


@pytest.mark.timeout(400)
@pytest.mark.parametrize("name", ["put_into_bowl", "swap", "put_into_occupied_bowl"])
def test_study_task_over_live_zenoh(name, bus_config):
    out = run_live(name, seed=0, speed=3.0, bus_cfg=bus_config)
    assert out.success, out.story()
    assert out.results == ["succeeded"], out.story()  # one sentence, one intent, executed once
