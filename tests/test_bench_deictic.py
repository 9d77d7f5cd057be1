"""The pointing experiment's pieces: one simulated user through the real pipeline, and the ceiling."""
from __future__ import annotations

import numpy as np

from pipelines.bench.deictic import GRID, ceiling, run_user


def _geometry():
    positions = {t: np.array([0.35 + 0.2 * int(t[1]), -0.2 + 0.2 * int(t[2]), 0.03]) for t in GRID}
    origin = np.array([1.05, 0.02, 0.22])
    return {"positions": positions, "origins": [(origin, t) for t in GRID]}


def test_ceiling_falls_with_noise():
    run = _geometry()
    assert ceiling([run], 0.0, 0.0)["accuracy"] == 1.0            # no error: every pointing lands
    low, high = ceiling([run], 2.0, 1.0)["accuracy"], ceiling([run], 8.0, 4.0)["accuracy"]
    assert 0.3 < high < low <= 1.0


def test_user_with_feedback_selects_every_object():
    out = run_user(seed=3, feedback=True, bias_deg=5.0, jitter_deg=2.5)
    assert sum(out["hits"].values()) >= 8, out["hits"]          # re-aims until the shown candidate is right
    assert len(out["origins"]) == 9 and all(e < 25 for e in out["errors"])
