"""Offscreen rendering from the scene's named cameras ("front", "top", "operator") to PNG, MP4, GIF.

Set MUJOCO_GL=egl (headless GPU/Mesa) or osmesa before the first import of mujoco when there is no
display; Debian packages: libegl1 libgl1 libosmesa6 libglx-mesa0. ``gl_available()`` says whether
a GL context can be made here (tests skip cleanly otherwise).

    from services.sim_robot.render import render_png, VideoRecorder
    render_png(node.model, node.data, "front", "out.png")
    node = SimRobotNode(SimRobotConfig(scene="pour", video="pour.mp4", video_camera="front"))
    ...  # drive it; node.close() writes the file
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

import mujoco
import numpy as np

CAMERAS = ("front", "top", "operator")
os.environ.setdefault("MUJOCO_GL", "egl")


def gl_available() -> Optional[str]:
    """None when offscreen rendering works here, else the reason it does not."""
    try:
        m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
        r = mujoco.Renderer(m, 8, 8)
        r.close()
        return None
    except Exception as exc:  # no EGL/OSMesa library, no device
        return f"{type(exc).__name__}: {exc}"


class Camera:
    """A renderer bound to one named camera of a model."""

    def __init__(self, model: mujoco.MjModel, camera: str = "front", width: int = 640, height: int = 480) -> None:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            raise ValueError(f"no camera {camera!r}; known: {', '.join(CAMERAS)}")
        self.camera = camera
        self.renderer = mujoco.Renderer(model, height, width)

    def frame(self, data: mujoco.MjData) -> np.ndarray:
        self.renderer.update_scene(data, camera=self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def render_png(model: mujoco.MjModel, data: mujoco.MjData, camera: str, path: str | Path,
               width: int = 640, height: int = 480) -> np.ndarray:
    """Render one frame from ``camera`` and write it as PNG; returns the RGB image."""
    import imageio.v3 as iio

    cam = Camera(model, camera, width, height)
    try:
        img = cam.frame(data)
    finally:
        cam.close()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, img)
    return img


def write_video(frames: list[np.ndarray], path: str | Path, fps: float = 25.0) -> Path:
    """Frames to .mp4 (H.264 via imageio-ffmpeg) or .gif, by the file's suffix."""
    import imageio.v2 as iio2

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        iio2.mimsave(path, frames, duration=1.0 / fps, loop=0)
    else:
        with iio2.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=8) as w:
            for f in frames:
                w.append_data(f)
    return path


class VideoRecorder:
    """Captures a frame every 1/fps of sim time (``maybe_capture``) and writes the file on close."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, path: str | Path, camera: str = "front",
                 fps: float = 25.0, width: int = 640, height: int = 480) -> None:
        self.data, self.path, self.fps = data, Path(path), fps
        self.cam = Camera(model, camera, width, height)
        self.frames: list[np.ndarray] = []
        self.next_t = 0.0

    def maybe_capture(self, t: float) -> None:
        if t + 1e-9 >= self.next_t:
            self.frames.append(self.cam.frame(self.data))
            self.next_t = t + 1.0 / self.fps

    def close(self) -> Optional[Path]:
        self.cam.close()
        if not self.frames:
            return None
        return write_video(self.frames, self.path, self.fps)
