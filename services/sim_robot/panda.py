"""A Panda-class 7-DoF arm with a parallel gripper, built from the public kinematics.

Source of the numbers: Franka Emika's published modified Denavit-Hartenberg table (Craig
convention), joint position limits and joint velocity limits of the Panda (FR3 differs slightly).
Geometry is ~20 primitive geoms (capsules between joint origins, boxes for hand and fingers), so
the arm is cheap to simulate; masses come from the geoms (density 1000, about 2-4 kg per link).

MDH row i: (a_{i-1}, d_i, alpha_{i-1}); body i's frame relative to body i-1 is
RotX(alpha) * TransX(a) * TransZ(d), i.e. pos = (a, -d sin(alpha), d cos(alpha)), quat = RotX(alpha),
and joint i turns about the body's z axis.
"""
from __future__ import annotations

import math

import numpy as np

# (a_{i-1}, d_i, alpha_{i-1}) for joints 1..7, then the flange (F).
MDH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
]
FLANGE = (0.0, 0.107, 0.0)
Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
V_MAX = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])  # rad/s
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])  # gripper down, fingers along y
HAND_OFFSET = 0.1034  # flange -> point between the finger pads (m)
MAX_WIDTH = 0.08  # gripper opening (m)
FINGER_HALF_THICK = 0.007  # finger half-thickness along the closing axis (m)
PAD_HALF_HEIGHT = 0.018  # pads reach this far below the EE point (m)

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
FINGERS = ["finger_left", "finger_right"]
LINKS = [f"link{i}" for i in range(8)] + ["hand"] + FINGERS  # the arm's bodies, base to fingers
# Servo gains per joint (N m / rad, N m s / rad); wrist gains are low enough that its 12 N m
# limit rarely saturates (a saturated servo creeps under implicit damping).
KP = [4500, 4500, 3500, 3500, 600, 600, 600]
KV = [450, 450, 350, 350, 60, 60, 60]
TAU_MAX = [87, 87, 87, 87, 12, 12, 12]  # N m, the Panda's joint torque limits
RADII = [0.06, 0.06, 0.06, 0.055, 0.05, 0.045, 0.04]


def _f(v) -> str:
    return " ".join(f"{x:.6g}" for x in v)


def mdh_frame(a: float, d: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """(pos, quat wxyz) of a child frame in its parent for one MDH row."""
    pos = np.array([a, -d * math.sin(alpha), d * math.cos(alpha)])
    quat = np.array([math.cos(alpha / 2), math.sin(alpha / 2), 0.0, 0.0])
    return pos, quat


def arm_xml(prefix: str = "") -> str:
    """The <body> tree of the arm (base on the world origin), to put inside <worldbody>."""
    # link geoms: a capsule from each joint origin to the next one (expressed in this link's frame)
    rows = MDH[1:] + [FLANGE]
    lines = [f'<body name="{prefix}link0" childclass="panda">',
             '<geom class="panda_nocoll" type="cylinder" size="0.07 0.04" pos="0 0 0.04"/>',
             '<geom class="panda_nocoll" type="capsule" fromto="0 0 0.05 0 0 0.26" size="0.06"/>']
    depth = 1
    for i, (a, d, alpha) in enumerate(MDH):
        pos, quat = mdh_frame(a, d, alpha)
        lines.append(f'<body name="{prefix}link{i + 1}" pos="{_f(pos)}" quat="{_f(quat)}" gravcomp="1">')
        lines.append(f'<joint name="{prefix}{JOINTS[i]}" range="{Q_MIN[i]:.4f} {Q_MAX[i]:.4f}"/>')
        child, _ = mdh_frame(*rows[i])
        cls = "panda_nocoll" if i == 0 else "panda_link"
        if np.linalg.norm(child) > 1e-6:
            lines.append(f'<geom class="{cls}" type="capsule" fromto="0 0 0 {_f(child)}" size="{RADII[i]}"/>')
        else:
            lines.append(f'<geom class="{cls}" type="sphere" size="{RADII[i]}"/>')
        depth += 1
    # hand: rotated -45 deg about the flange z axis, like the real one
    lines.append(f'<body name="{prefix}hand" pos="0 0 {FLANGE[1]}" quat="{_f(_quat_z(-math.pi / 4))}" gravcomp="1">')
    lines.append('<geom class="panda_link" type="box" size="0.025 0.095 0.03" pos="0 0 0.035"/>')
    lines.append('<geom class="panda_link" type="cylinder" size="0.035 0.01" pos="0 0 0.005"/>')
    # the EE site: between the pads; its frame is the protocol's EE frame (identity = pointing down,
    # fingers along world y), i.e. the hand frame turned 180 degrees about its x axis
    lines.append(f'<site name="{prefix}ee" pos="0 0 {HAND_OFFSET}" quat="0 1 0 0" size="0.005"/>')
    top, bottom = 0.062, HAND_OFFSET + PAD_HALF_HEIGHT
    half_z, mid_z = (bottom - top) / 2, (bottom + top) / 2
    for name, sign in (("finger_left", 1), ("finger_right", -1)):
        lines.append(f'<body name="{prefix}{name}" gravcomp="1">')
        lines.append(f'<joint name="{prefix}{name}" type="slide" axis="0 {sign} 0" range="0 {MAX_WIDTH / 2}" '
                     'armature="0.05" damping="5"/>')
        lines.append(f'<geom name="{prefix}{name}_pad" class="panda_pad" type="box" '
                     f'size="0.011 {FINGER_HALF_THICK} {half_z:.4f}" pos="0 {sign * FINGER_HALF_THICK} {mid_z:.4f}"/>')
        lines.append('</body>')
    lines.append('</body>')
    lines.extend(['</body>'] * depth)
    return "\n".join(lines)


def _quat_z(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def defaults_xml() -> str:
    """<default> classes the arm uses. Arm links collide with the world but not with each other
    (contype 2 / conaffinity 1 against the world's 1 / 1); the base links do not collide at all."""
    return """
<default class="panda">
  <joint armature="0.1" damping="1"/>
  <default class="panda_link"><geom contype="2" conaffinity="1" rgba="0.92 0.92 0.95 1" density="600"/></default>
  <default class="panda_nocoll"><geom contype="0" conaffinity="0" rgba="0.92 0.92 0.95 1" density="600"/></default>
  <default class="panda_pad"><geom contype="2" conaffinity="1" rgba="0.2 0.2 0.2 1" friction="1.5 0.02 0.002"
     condim="4" density="800" solref="0.004 1" solimp="0.95 0.99 0.001"/></default>
</default>"""


def actuators_xml(prefix: str = "", grip_force: float = 70.0) -> str:
    """Joint position servos (with velocity damping) and the two finger servos."""
    out = []
    for i, j in enumerate(JOINTS):
        out.append(f'<general name="{prefix}act{i + 1}" joint="{prefix}{j}" gainprm="{KP[i]}" '
                   f'biastype="affine" biasprm="0 {-KP[i]} {-KV[i]}" ctrlrange="{Q_MIN[i]} {Q_MAX[i]}" '
                   f'forcerange="{-TAU_MAX[i]} {TAU_MAX[i]}"/>')
    for f in FINGERS:
        out.append(f'<general name="{prefix}{f}" joint="{prefix}{f}" gainprm="2000" biastype="affine" '
                   f'biasprm="0 -2000 -60" ctrlrange="0 {MAX_WIDTH / 2}" forcerange="{-grip_force} {grip_force}"/>')
    return "\n".join(out)


def arm_only_xml() -> str:
    """A model with just the arm (for inverse kinematics)."""
    return f"""<mujoco model="panda_ik">
<compiler angle="radian" autolimits="true"/>
<default>{defaults_xml()}</default>
<worldbody>{arm_xml()}</worldbody>
</mujoco>"""
