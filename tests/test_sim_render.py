"""Offscreen rendering: PNG from each named camera is not blank; a short run writes an MP4 and a GIF."""
from __future__ import annotations

import numpy as np
import pytest

from services.sim_robot import render
from services.sim_robot.node import SimRobotConfig, SimRobotNode
from schemas.robot import MoveTo

REASON = render.gl_available()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"no offscreen GL here: {REASON}")


@pytest.mark.parametrize("camera", render.CAMERAS)
def test_png_not_blank(tmp_path, camera):
    import imageio.v3 as iio

    node = SimRobotNode(SimRobotConfig(scene="default"))
    path = tmp_path / f"{camera}.png"
    img = render.render_png(node.model, node.data, camera, path, 320, 240)
    back = iio.imread(path)
    assert back.shape == (240, 320, 3)
    assert img.std() > 10 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50  # a scene, not a flat fill


def test_video_of_a_run(tmp_path):
    import imageio.v3 as iio

    for name in ("run.mp4", "run.gif"):
        node = SimRobotNode(SimRobotConfig(scene="bowl_can", video=str(tmp_path / name), video_fps=10,
                                           video_size=(160, 120)))
        node.execute(MoveTo(position=(0.5, 0.0, 0.2)))
        n = len(node.recorder.frames)
        node.close()
        frames = iio.imread(tmp_path / name)  # read back: every frame, at the size asked for
        assert n >= 5 and frames.shape[0] >= n - 1 and frames.shape[1:3] == (120, 160), (n, frames.shape)
        # the arm moves: the first and last frames differ where it was and went
        assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0
