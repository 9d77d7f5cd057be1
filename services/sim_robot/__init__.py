"""sim_robot: MuJoCo table-top world behind the robot command protocol (see README.md)."""
import os

# headless offscreen rendering unless the caller chose a GL backend (must precede importing mujoco)
os.environ.setdefault("MUJOCO_GL", "egl")
