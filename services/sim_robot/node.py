"""sim_robot: the robot command protocol's server over a world backend (MuJoCo or kinematic).

The server (this class) owns the protocol: validation, ids, preemption, the command life cycle,
limits, stop, the teleop dead man, what robot/state says and when, snapshots. The world is a
backend (backend.py: ``backend: mujoco`` the physics, ``kinematic`` exact joint motion with
attached objects); a real driver implements the same interface and passes
tests/test_robot_conformance.py.

In: robot/cmd (RobotCommand), robot/teleop (RobotTeleop), robot/stop (StopRequest, from any
authorised station). Out: robot/state (RobotState),
sim/state (SimState, also the run's clock: its stamp is sim time), sim/links (SimLinks: the arm
links' poses, at ``links_hz``) and sim/geometry (SimGeometry: every body's geoms, at the first tick
and every ``geometry_period_s``), which viewers draw the world from.

The node is its own clock. ``tick(now)`` advances the physics by the time elapsed since the last
tick times ``speed`` (``speed: max`` advances a fixed ``max_chunk_s`` per tick, as fast as the
caller ticks). Every output is stamped with sim time. A command is checked on arrival (values,
target in the workspace; refused at once with a reason, NaN included) and accepted; the 100 Hz
controller plans it at its first cycle (IK over the whole path, the path checked against the
workspace box and joint limits; refused before moving if it leaves them), so a burst of commands
that preempt one another costs no planning. A new command preempts the running one. Stop is never
queued: it halts the arm in its handler and preempts whatever is running or accepted, whatever its
id (a repeated stop is still a stop); under the Zenoh adapter it overtakes the inbox
(``urgent``, runtime/inbox.py) and planning gives way to it. While a motion runs the controller
watches the measured arm and stops it, failed, if the EE leaves the workspace box or a joint nears
its limit. Checks and limits: protocol.py. Under the Zenoh adapter a stop guard, a process of its
own, hears robot/stop too and pulls the ``brake_line`` (an injected interface, as ``urgent_waiting``
is; brake_line.py), which the node reads before every control cycle, after every physics step and
before every message, and stops under the stop's id (stop_guard.py).
In tests drive it in-process: ``node.handle("robot/cmd", cmd)``, ``node.advance(seconds)``, or
``node.execute(op)`` which sends one command and steps until it ends.

Restarts: a real arm's world does not jump back when its driver restarts, so neither does this
one's. Every ``snapshot_period_s`` of sim time the node writes its world (the backend's snapshot:
for MuJoCo its integration state, grasp welds, gripper; plus the command ids it has seen and the
last command status) to ``snapshot`` (under the runner: one file per run, runtime/run_state.py);
a node started where a snapshot exists carries on from it: same sim time, objects, arm pose and
grasp, the arm holding still. A command that was running is reported ``failed`` ("robot restarted
during <id>: interrupted"), so the executor's tree re-plans from the restored world; a command id
seen before the restart is still refused.
"""
from __future__ import annotations

import itertools
import json
import math
import os
import time
from pathlib import Path
from typing import Callable, Literal, Optional, Union

import msgspec
import numpy as np

from runtime.node import Node, on
from runtime.run_state import run_state_path
from schemas.base import Pose
from schemas.domain import COMMAND_ENDED
from schemas.robot import (CommandStatus, Grasp, Home, MoveJoints, MoveTo, Operation, Push, Release,
                           RobotCommand, RobotState, RobotTeleop, RotateWrist, SetGripper, Stop, StopRequest,
                           Tilt)
from schemas.scene import SimGeometry, SimState

from . import panda, primitives as prim
from .backend import Backend, make_backend
from .protocol import Limits, check_op, peek
from .ik import axis_angle, mat_to_quat, quat_to_mat



class SimRobotConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Settings of sim_robot (all have working defaults)."""

    scene: str = "default"  # data/scenes/<scene>.yaml, or a path to a scene file
    backend: Literal["mujoco", "kinematic"] = "mujoco"  # the world behind the protocol (backend.py)
    seed: int = 0  # placement jitter of the scene; same seed, same run
    speed: Union[float, Literal["max"]] = 1.0  # sim seconds per clock second, or "max"
    max_chunk_s: float = 0.05  # sim time per tick with speed max; also the cap per tick
    control_hz: float = 100.0
    robot_state_hz: float = 100.0
    sim_state_hz: float = 100.0
    links_hz: float = 25.0  # sim/links: arm link poses for viewers (a divisor of control_hz: exact)
    geometry_period_s: float = 2.0  # sim/geometry is repeated this often (sim s), for viewers opened later
    vel_scale: float = 0.8  # fraction of the joint velocity limits trajectories may use
    grip_force: float = 70.0  # N, finger force for SetGripper / Release
    teleop_speed: float = 0.5  # m/s, EE speed limit under teleoperation
    max_ee_speed: float = 1.0  # m/s: faster Cartesian moves and pushes are refused
    max_tilt_speed: float = 3.0  # rad/s
    teleop_yaw_rate: float = 3.0  # rad/s
    teleop_timeout_s: float = 0.5  # no teleop message for this long: hold position (dead man)
    workspace_min: tuple[float, float, float] = (0.15, -0.55, 0.012)  # EE box (m), world frame
    workspace_max: tuple[float, float, float] = (0.90, 0.55, 0.60)
    path_joint_margin: float = 0.01  # rad: a planned path keeps this far inside every joint's range
    path_box_tolerance: float = 0.01  # m: a planned (joint-space: curved) path may graze the box by this much
    watch_box_margin: float = 0.02  # m: the measured EE this far outside the box stops the motion
    watch_joint_margin: float = 0.004  # rad: a measured joint this near its limit stops the motion
    stop_decel_scale: float = 2.0  # a stop brakes at this x the Panda's joint accelerations (still in < 0.2 s)
    brake_torque_scale: float = 4.0  # then holds with up to this x the joint torque limits (brakes engaged)
    command_queue: int = 32  # robot/cmd messages waiting in the adapter's inbox; one more is refused at once
    video: str = ""  # record the run to this .mp4 / .gif (offscreen rendering)
    video_camera: str = "front"
    video_fps: float = 25.0
    video_size: tuple[int, int] = (640, 480)
    snapshot: str = "auto"  # world snapshot to restart from: a path, "" (none), auto (the run's, under the runner)
    snapshot_period_s: float = 0.1  # sim s between snapshots (each ~0.5 ms: ~2% of a core at speed 3)
    stop_guard: bool = True  # the Zenoh adapter runs a stop guard beside the node (stop_guard.py); without
    #                          one a robot/stop waits for this process's interpreter among the command stream
    stop_guard_priority: int = 10  # the guard's SCHED_FIFO priority (1-99; 0: normal scheduling; refused: normal)

    def __post_init__(self) -> None:
        if isinstance(self.speed, (int, float)) and not self.speed > 0:
            raise ValueError(f"speed must be > 0 or 'max', got {self.speed}")
        if min(self.control_hz, self.robot_state_hz, self.sim_state_hz, self.links_hz, self.geometry_period_s) <= 0:
            raise ValueError("rates must be > 0")
        if any(a >= b for a, b in zip(self.workspace_min, self.workspace_max)):
            raise ValueError(f"workspace_min {self.workspace_min} must be below workspace_max {self.workspace_max}")
        if not 0 <= self.watch_joint_margin < self.path_joint_margin or not 0 <= self.path_box_tolerance < self.watch_box_margin:
            raise ValueError("the watch's margins must exceed the path's (watch_joint_margin < path_joint_margin, "
                             "path_box_tolerance < watch_box_margin): a planned path must not trip the watch")
        if not self.stop_decel_scale > 0:
            raise ValueError(f"stop_decel_scale must be > 0, got {self.stop_decel_scale}")
        if not self.brake_torque_scale >= 1:
            raise ValueError(f"brake_torque_scale must be >= 1 (brakes hold at least the motors' torque), "
                             f"got {self.brake_torque_scale}")
        if self.command_queue < 1:
            raise ValueError(f"command_queue must be >= 1, got {self.command_queue}")
        if not 0 <= self.stop_guard_priority <= 99:
            raise ValueError(f"stop_guard_priority must be 0..99, got {self.stop_guard_priority}")
        if self.video and self.backend != "mujoco":
            raise ValueError(f"video needs backend mujoco (the {self.backend} backend renders nothing)")


class NoBrakeLine:
    """The brake line of a node without a stop guard (in-process runs, the lock-step harness):
    never pulled. The Zenoh adapter sets the real one (brake_line.py)."""

    @staticmethod
    def pulled(now: float) -> Optional[str]:
        return None

    @staticmethod
    def waiting() -> bool:
        return False

    @staticmethod
    def show(state: RobotState) -> None:
        pass

    @staticmethod
    def stats() -> dict:
        return {}


class SimRobotNode(Node):
    name = "sim_robot"
    publishes = ("robot/state", "sim/state", "sim/geometry", "sim/links")
    default_clock = "wall"  # the simulator is the clock: it must not wait for sim/state

    def __init__(self, config: Optional[SimRobotConfig] = None) -> None:
        self.cfg = cfg = config or SimRobotConfig()
        self.backend: Backend = make_backend(cfg.backend, cfg)
        self.control_dt = self.backend.control_dt
        self.arm = self.backend.arm
        self.limits = Limits(cfg.workspace_min, cfg.workspace_max, self.arm.ik.fk, cfg.path_joint_margin,
                             cfg.path_box_tolerance, cfg.watch_box_margin, cfg.watch_joint_margin)
        self.arm.path_check = self.limits.path_reason
        self.arm.stop_bound = self._stoppable
        self.arm.interrupted = lambda: self.urgent_waiting() or self.brake_line.waiting()
        self.inbox_bounds = {"robot/cmd": cfg.command_queue}
        # command state
        self.motion: Optional[prim.Motion] = None
        self.status: Optional[CommandStatus] = None
        self.mode: str = "idle"
        self.seen_ids: set[str] = set()
        self.faults: list[str] = []
        self.teleop: Optional[RobotTeleop] = None
        self.teleop_t = -1.0
        self.teleop_goal: Optional[np.ndarray] = None
        self.teleop_q = np.zeros(7)  # joint target the last teleop cycle ends at
        self.teleop_yaw = 0.0
        self.teleop_blocked = ""  # why teleop messages are ignored until released (after a stop)
        self.braking: Optional[prim.Brake] = None  # a stop's controlled deceleration, then hold
        self.dead_man = False  # teleop went silent for teleop_timeout_s: braked, waiting for the next message
        self.state_seq = itertools.count(1)  # RobotState.seq: readers keep the newest (runtime/ordering.py)
        self.brake_line = NoBrakeLine()  # the stop guard's (set by the adapter: adapter.py)
        self.stops_pulled: dict[str, float] = {}  # stops the guard pulled, not heard here yet: sim time pulled
        self.stops_heard: dict[str, float] = {}  # robot/stop heard here before the guard's pull of it: sim time
        # clock
        self._last_now: Optional[float] = None
        self.rtf = 0.0
        self.wall_s = 0.0  # wall seconds spent advancing the world (control, backend, states): benchmarks
        self.world_wall_s = 0.0  # of wall_s, the backend's steps alone
        self._next_robot = 0.0
        self._next_sim = 0.0
        self._next_links = 0.0
        self._next_geometry = 0.0
        self._geometry: Optional[SimGeometry] = None  # the backend's, read once: it never changes
        self.snapshot_path = run_state_path("sim_robot.snapshot.json", cfg.snapshot)
        self._next_snapshot = 0.0
        self.restored_from: Optional[float] = None  # sim time of the snapshot this node carried on from
        if self.snapshot_path is not None and self.snapshot_path.exists():
            self._restore(self.snapshot_path)

    # the MuJoCo backend's insides, for tests and tools that reach into the physics
    model = property(lambda self: self.backend.model)
    data = property(lambda self: self.backend.data)
    recorder = property(lambda self: self.backend.recorder)
    step_count = property(lambda self: self.backend.step_count)

    # --- time ----------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.backend.time

    def tick(self, now: float) -> list:
        """Advance the physics by the clock time since the last tick x speed (or a fixed chunk)."""
        if self._last_now is None:
            self._last_now = now
            return self._brake_line_check() + self._states(force=True)
        elapsed = now - self._last_now
        self._last_now = now
        if self.cfg.speed == "max":
            dt = self.cfg.max_chunk_s
        else:
            dt = min(max(elapsed, 0.0) * float(self.cfg.speed), self.cfg.max_chunk_s)
        if elapsed > 0:
            inst = dt / elapsed
            self.rtf = inst if self.rtf == 0 else 0.9 * self.rtf + 0.1 * inst
        target = self.time + dt
        out = self.advance_to(target)
        if self.cfg.speed != "max" and self.time < target - 0.5 * self.control_dt:
            self._last_now -= (target - self.time) / float(self.cfg.speed)  # cut short: the next tick has the rest
        return out

    def advance(self, seconds: float) -> list:
        """Step the world ``seconds`` of sim time (in control cycles); return the states due."""
        return self.advance_to(self.time + seconds)

    def advance_to(self, t: float) -> list:
        """Step the world to sim time ``t``, or less when a stop is waiting: the adapter then hands
        it over at once instead of after up to ``max_chunk_s`` of physics."""
        out: list = []
        wall0 = time.perf_counter()
        while self.time + 0.5 * self.control_dt <= t:
            out += self._brake_line_check()
            self._control()
            step0 = time.perf_counter()
            self.backend.step()
            self.world_wall_s += time.perf_counter() - step0
            out += self._brake_line_check()
            out += self._states()
            if self.snapshot_path is not None and self.time + 1e-9 >= self._next_snapshot:
                self._save(self.snapshot_path)
            if self.urgent_waiting():
                break
        self.wall_s += time.perf_counter() - wall0
        return out

    # --- restarts ------------------------------------------------------------------------------
    def _save(self, path) -> None:
        """Write the world atomically (a kill mid-write leaves the previous snapshot)."""
        snap = dict(self.backend.snapshot(), mode=self.mode, seen_ids=sorted(self.seen_ids),
                    status=None if self.status is None else msgspec.to_builtins(self.status))
        tmp = f"{path}.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(json.dumps(snap))   # floats round-trip exactly
        os.replace(tmp, path)
        self._next_snapshot = self.time + self.cfg.snapshot_period_s

    def _restore(self, path) -> None:
        meta = json.loads(Path(path).read_text(encoding="utf-8"))
        self.backend.restore(meta)
        self.seen_ids = set(meta["seen_ids"])
        status = None if meta["status"] is None else msgspec.convert(meta["status"], CommandStatus)
        if status is not None and status.state in ("accepted", "running"):
            status = CommandStatus(id=status.id, state="failed", progress=status.progress,
                                   reason=f"robot restarted during {status.id}: interrupted")
        self.status = status
        self.mode = "stopped" if meta["mode"] == "stopped" else "idle"
        self.restored_from = self.time
        self._next_snapshot = self.time

    def _states(self, force: bool = False) -> list:
        out = []
        t = self.time
        if force or t + 1e-9 >= self._next_robot:
            state = self.robot_state()
            self.brake_line.show(state)
            out.append(("robot/state", state))
            self._next_robot = t + 1.0 / self.cfg.robot_state_hz - 1e-9
        if force or t + 1e-9 >= self._next_sim:
            out.append(("sim/state", self.sim_state()))
            self._next_sim = t + 1.0 / self.cfg.sim_state_hz - 1e-9
        if force or t + 1e-9 >= self._next_links:
            out.append(("sim/links", self.backend.links()))
            self._next_links = t + 1.0 / self.cfg.links_hz - 1e-9
        if force or t + 1e-9 >= self._next_geometry:
            self._geometry = self._geometry or self.backend.geometry()
            out.append(("sim/geometry", msgspec.structs.replace(self._geometry, stamp=t)))
            self._next_geometry = t + self.cfg.geometry_period_s - 1e-9
        return out

    # --- commands ------------------------------------------------------------------------------
    def handle(self, topic: str, msg: msgspec.Struct) -> list:
        return self._brake_line_check() + super().handle(topic, msg)

    @on("robot/cmd")
    def on_cmd(self, cmd: RobotCommand) -> list:
        if isinstance(cmd.op, Stop):
            return self.stop(cmd.id)
        reason = self._overtaken_by_pull() or self._validate(cmd)
        if reason:
            return [self._refusal(cmd.id, reason)]
        self.seen_ids.add(cmd.id)
        out = self._end_current("preempted", f"preempted by {cmd.id}")
        self.teleop = None
        self.braking = None
        self.status = CommandStatus(id=cmd.id, state="accepted")
        self.mode = "busy"
        self.motion = self._motion_for(cmd.op)
        self.motion.start(self.arm, self.time)  # cheap: a trajectory is planned at its first control cycle
        self.limits.started(self.arm.ee()[0], self.arm.q())
        return out + [("robot/state", self.robot_state())]

    @on("robot/stop")
    def on_stop_request(self, req: StopRequest) -> list:
        """A stop from any station the deployment authorises: the same halt as a Stop command,
        reported under an id naming the station. With a stop guard this is the robot's own copy of
        a stop the guard may have pulled the brake line for already: stopped again all the same."""
        if self.stops_pulled.pop(req.command_id, None) is None:
            self._forget_old(self.stops_heard)
            self.stops_heard[req.command_id] = self.time  # its pull, when it comes, is this stop
        return self.stop(req.command_id)

    STOP_COPY_WAIT_S = 1.0  # sim s: a pulled stop's own copy not heard by then holds commands off no more

    def _brake_line_check(self) -> list:
        """The stop guard's brake line (brake_line.py), read at every point where the node is about
        to build states (they are stamped ``self.time`` until the next check): a stop pulled and not
        heard here yet is handled now, under its id."""
        stop_id = self.brake_line.pulled(self.time)
        if stop_id is None:
            return []
        self._forget_old(self.stops_heard)
        if self.stops_heard.pop(stop_id, None) is not None:
            return []  # the pull of a stop already heard and done here
        self.stops_pulled[stop_id] = self.time
        return self.stop(stop_id)

    def _forget_old(self, stops: dict[str, float]) -> None:
        """Drop the stops whose other copy is overdue: a pull and the robot's own copy of one stop
        come within ms; a same-id stop later than STOP_COPY_WAIT_S is another stop (a station
        that stamps every stop alike)."""
        for stop_id, at in list(stops.items()):
            if self.time - at > self.STOP_COPY_WAIT_S:
                del stops[stop_id]

    def _overtaken_by_pull(self) -> str:
        """Why a command is refused while a stop the guard pulled has not reached this process yet:
        on this process's session the command came before that stop (a stop preempts everything
        sent before it, as the inbox's overtaking does for a stop heard here)."""
        self._forget_old(self.stops_pulled)
        if not self.stops_pulled:
            return ""
        return (f"overtaken by {next(iter(self.stops_pulled))}: the stop guard heard it first, and this "
                f"command came before it")

    def stop(self, cmd_id: str) -> list:
        """Halt now and hold: whatever runs or was accepted is preempted; teleoperation stays off
        until it is released (``active=False``) or paused for ``teleop_timeout_s``."""
        self.mode = "stopped"  # first: the end of what it preempts says so too (a guard's answer may be older)
        if self.teleop is not None:
            self.teleop = None
            self.teleop_blocked = f"stopped by {cmd_id}"
        out = self._end_current("preempted", f"preempted by stop {cmd_id}")
        self.seen_ids.add(cmd_id)
        self.motion = None
        self._brake()
        self.arm.set_gripper(self.arm.width() if self.arm.held is None else self.arm.grip_target)
        self.status = CommandStatus(id=cmd_id, state="succeeded", progress=1.0)
        return out + [("robot/state", self.robot_state())]

    def _brake(self) -> None:
        self.braking = prim.Brake(self.cfg.stop_decel_scale)
        self.braking.start(self.arm, self.time)

    def _end_current(self, state: str, reason: str) -> list:
        """End the accepted or running command (if any) with ``state``; its RobotState."""
        st = self.status
        if st is None or st.state not in ("accepted", "running"):
            return []
        self.status = CommandStatus(id=st.id, state=state, progress=st.progress, reason=reason)
        self.motion = self.braking = None
        return [("robot/state", self.robot_state())]

    def _refusal(self, cmd_id: str, reason: str):
        return "robot/state", self.robot_state(CommandStatus(id=cmd_id, state="rejected", reason=reason))

    def _validate(self, cmd: RobotCommand) -> str:
        op, cfg = cmd.op, self.cfg
        if cmd.id in self.seen_ids:
            return f"duplicate command id {cmd.id!r}"
        if self._teleop_live():
            return "teleoperation is active (send RobotTeleop active=false first)"
        reason = check_op(op, cfg.max_ee_speed, cfg.max_tilt_speed)
        if reason:
            return reason
        if isinstance(op, MoveTo):
            return self.limits.target_reason(op.position)
        if isinstance(op, Push):  # where it ends is known now: refuse at once, not after closing the gripper
            d = np.array([op.direction[0], op.direction[1], 0.0])
            end = self.arm.ik.fk(self.arm.q_des)[0] + d / np.linalg.norm(d) * op.distance
            return self.limits.target_reason(end)
        return ""

    # --- the adapter's view (runtime/inbox.py) ----------------------------------------------------
    urgent_waiting: Callable[[], bool] = staticmethod(lambda: False)  # set by the adapter

    urgent_overtakes = ("robot/cmd",)  # a stop from any station preempts the queued commands

    @staticmethod
    def urgent(topic: str, payload: bytes) -> bool:
        """A stop goes ahead of everything queued (called on the bus's thread: no node state)."""
        if topic == "robot/stop":
            return True
        if topic != "robot/cmd":
            return False
        seen = peek(payload)
        return seen is not None and seen.op.type == "stop"

    def refuse(self, topic: str, payload: bytes, reason: str) -> list:
        """Answer a command the adapter refused (queue full, overtaken by a stop) or could not decode
        (NaN, a bad field): rejected with its id, when the id can be read."""
        seen = peek(payload) if topic == "robot/cmd" else None
        out = self._brake_line_check()
        if seen is None or not seen.id:
            return out
        return out + [self._refusal(seen.id, reason)]

    def _motion_for(self, op: Operation) -> prim.Motion:
        if isinstance(op, MoveTo):
            R = None if op.orientation is None else quat_to_mat(op.orientation)
            return prim.move_to(op.position, R, op.speed)
        if isinstance(op, MoveJoints):
            return prim.move_joints(op.q, op.speed_scale)
        if isinstance(op, Home):
            return prim.move_joints(panda.READY, 0.5)
        if isinstance(op, SetGripper):
            return prim.GripperMove(op.width)
        if isinstance(op, Release):
            return prim.GripperMove(op.width, release=True)
        if isinstance(op, Grasp):
            return prim.GraspMotion(op.object_id, op.force)
        if isinstance(op, Tilt):
            return prim.tilt(op.axis, op.angle, op.speed)
        if isinstance(op, RotateWrist):
            return prim.rotate_wrist(op.angle, op.relative)
        if isinstance(op, Push):
            return prim.push(op.direction, op.distance, op.speed, close=self.arm.held is None)
        raise ValueError(f"unsupported operation {type(op).__name__}")

    def _finish(self, state: str, reason: str, progress: float) -> None:
        self.status = CommandStatus(id=self.status.id, state=state, progress=progress, reason=reason)
        self.motion = None
        self.mode = "idle"

    def _control(self) -> None:
        t = self.time
        if self.braking is not None and self.braking.step(self.arm, t) is not None:
            self.braking = None
        if self.teleop is not None:
            self._teleop_step(t)
            return
        if self.motion is None:
            return
        try:
            res = self.motion.step(self.arm, t)
        except prim.Interrupted:
            self.arm.hold()
            return
        except prim.PlanError as exc:  # planned at the first step (a Push's line after closing the gripper)
            res = ("rejected" if isinstance(exc, prim.Refused) else "failed", str(exc))
        if res is None:
            why = self.limits.watch_reason(self.arm.ee()[0], self.arm.q())
            if not why:
                self.status = CommandStatus(id=self.status.id, state="running",
                                            progress=round(self.motion.progress, 4))
                return
            self.arm.hold()
            res = ("failed", f"stopped: {why}")
        state, reason = res
        self._finish(state, reason, 1.0 if state == "succeeded" else round(self.motion.progress, 4))

    # --- teleoperation -------------------------------------------------------------------------
    def _teleop_live(self) -> bool:
        return self.teleop is not None and self.time - self.teleop_t <= self.cfg.teleop_timeout_s

    @on("robot/teleop")
    def on_teleop(self, msg: RobotTeleop) -> list:
        if self._overtaken_by_pull():  # sent before the stop the guard pulled: not even a release
            return []
        paused = self.time - self.teleop_t > self.cfg.teleop_timeout_s
        if not msg.active or (self.teleop_blocked and paused):
            self.teleop_blocked = ""  # released: the next active message takes the arm again
            self.faults = []
            if self.teleop is not None:
                self.teleop = None
                self.arm.hold()
                self.mode = "idle"
            if not msg.active:
                return []
        if self.teleop_blocked:
            self.teleop_t = self.time
            self.faults = [f"teleop ignored: {self.teleop_blocked}; release it (active=false) or pause "
                           f"{self.cfg.teleop_timeout_s} s to take the arm again"]
            return []
        out = []
        if self.teleop is None:
            out = self._end_current("preempted", "preempted by teleoperation")
            pos, R = self.arm.ik.fk(self.arm.q_des)
            self.teleop_goal = pos
            self.teleop_yaw = math.atan2(R[1, 0], R[0, 0])
            self.limits.started(self.arm.ee()[0], self.arm.q())
        if self.teleop is None or self.dead_man:
            self.teleop_q = self.arm.q_des.copy()
        self.braking, self.dead_man = None, False  # a message again after the dead man braked: on from here
        self.teleop, self.teleop_t = msg, self.time
        self.mode = "teleop"
        return out

    def _teleop_step(self, t: float) -> None:
        cfg, arm, msg = self.cfg, self.arm, self.teleop
        if t - self.teleop_t > cfg.teleop_timeout_s:  # dead man: no target for too long, brake as a stop does
            if not self.dead_man:
                self.dead_man = True
                self._brake()
                self.faults = [f"teleop timed out: no RobotTeleop for {cfg.teleop_timeout_s} s"]
            return
        why = self.limits.watch_reason(arm.ee()[0], arm.q())
        if why:
            self.teleop = None
            arm.hold()
            self.mode = "stopped"
            self.teleop_blocked = f"stopped: {why}"
            self.faults = [self.teleop_blocked]
            return
        target = np.clip(np.asarray(msg.ee_target, float), cfg.workspace_min, cfg.workspace_max)
        q_from = self.teleop_q  # the last cycle's target: where the arm is commanded to be now
        base = arm.ik.fk(q_from)[0]  # from where the arm is commanded, so lag never turns into speed
        step = target - base
        dist = float(np.linalg.norm(step))
        max_step = cfg.teleop_speed * self.control_dt
        if dist > max_step:
            step *= max_step / dist
        dyaw = (msg.yaw - self.teleop_yaw + math.pi) % (2 * math.pi) - math.pi
        yaw = self.teleop_yaw + float(np.clip(dyaw, -cfg.teleop_yaw_rate * self.control_dt,
                                              cfg.teleop_yaw_rate * self.control_dt))
        goal = base + step
        q, ok, ep, er = arm.ik.solve(goal, axis_angle((0, 0, 1), yaw), q_from, iters=12)
        if ep > 0.003 or er > 0.03:  # out of reach from here: stay at the last reachable target
            self.faults = ["teleop target out of reach"]
            arm.set_arm(q_from)
            return
        self.faults = []
        self.teleop_goal, self.teleop_yaw = goal, yaw
        vmax = panda.V_MAX * cfg.vel_scale * self.control_dt
        dq = q - q_from
        q = q_from + dq * min(1.0, float(np.min(vmax / np.maximum(np.abs(dq), 1e-12))))  # one scale: same path
        q = self._inside_when_braked(q_from, q, self.limits.box_excess(base))
        if q is None:
            self.faults = ["teleop target outside the workspace"]  # never a step further out of the box
            arm.set_arm(q_from)
            return
        # commanded as a trajectory is (where the arm should be now, its velocity): at q when the
        # cycle ends. Commanding q itself with that velocity put an exact servo (the kinematic
        # world) one cycle ahead, at twice the speed limit and 3x when the target flips
        arm.set_arm(q_from, (q - q_from) / self.control_dt)
        self.teleop_q = q
        if msg.gripper is not None:
            w = float(np.clip(msg.gripper, 0.0, panda.MAX_WIDTH))
            fully_open = w >= panda.MAX_WIDTH - 0.003
            # an open hand always lets go, and never grips: fingers pushed apart by an object the
            # gripper came down on are not a grasp (they once welded it at 88 mm, beyond release)
            if w > arm.width() + 0.003 or fully_open:
                arm.unweld()
            arm.set_gripper(w)
            if arm.held is None and not fully_open and w < arm.width() - 0.003:
                both = set.intersection(*arm.pad_contacts())
                if both:
                    arm.weld(sorted(both)[0])

    def _inside_when_braked(self, q_from: np.ndarray, q: np.ndarray, excess: float) -> Optional[np.ndarray]:
        """The teleop step ``q_from -> q``, slowed until the arm would still be inside the box (no
        further out than ``excess``) where a stop's braking ramp ends; None if no step is."""
        for _ in range(4):
            braked = prim.Brake.stopped_at(q, (q - q_from) / self.control_dt, self.cfg.stop_decel_scale)
            if max(self.limits.box_excess(self.arm.ik.fk(p)[0]) for p in (q, braked)) <= max(excess, 0.0) + 1e-4:
                return q
            q = q_from + (q - q_from) / 2
        return None

    STOP_BOUND_SAMPLES = 40  # points along a trajectory where a stop is tried

    def _stoppable(self, traj: prim.Trajectory) -> None:
        """Slow ``traj`` (longer duration: braking distance goes with 1/duration^2) until a stop at
        any point along it ends no further out of the box than the path may go (its start's excess
        plus ``path_box_tolerance``), as teleop's steps are: the brake ramps down along the joint
        velocity, off a curved path and past a goal near the edge."""
        fk = self.arm.ik.fk
        allowed = self.limits.box_excess(fk(traj.qs[0])[0]) + self.cfg.path_box_tolerance
        for _ in range(6):
            ends = (prim.Brake.stopped_at(*traj.at(t), self.cfg.stop_decel_scale)
                    for t in np.linspace(0.0, traj.duration, self.STOP_BOUND_SAMPLES))
            if all(self.limits.box_excess(fk(q)[0]) <= allowed for q in ends):
                return
            traj.duration *= 1.5

    # --- outputs -------------------------------------------------------------------------------
    def robot_state(self, status: Optional[CommandStatus] = None) -> RobotState:
        pos, R = self.arm.ee()
        return RobotState(
            stamp=self.time, q=self.arm.q().tolist(), dq=self.arm.dq().tolist(),
            ee_pose=Pose(position=tuple(pos.tolist()), orientation=mat_to_quat(R)),
            gripper_width=self.arm.width(), holding=self.arm.held,
            mode="teleop" if self.teleop is not None else self.mode,
            command=status or self.status, faults=list(self.faults), seq=next(self.state_seq))

    def service_status(self) -> dict:
        return self.brake_line.stats()  # the stop guard's answers

    def body_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(position, 3x3 rotation) of an object body in the world."""
        return self.backend.body_pose(name)

    def sim_state(self) -> SimState:
        return SimState(stamp=self.time, step=self.backend.step_count, bodies=self.backend.bodies(),
                        joints=self.backend.joints(), grasped=self.arm.held, real_time_factor=round(self.rtf, 3),
                        seed=self.cfg.seed)

    # --- in-process driving (tests, benchmarks, demos) -----------------------------------------
    _ids = itertools.count(1)

    def send(self, op: Operation, cmd_id: Optional[str] = None) -> tuple[str, list]:
        """Hand one command to the node as the bus would; (its id, the handler's outputs)."""
        cmd_id = cmd_id or f"c{next(self._ids)}"
        return cmd_id, self.handle("robot/cmd", RobotCommand(stamp=self.time, id=cmd_id, op=op))

    def run_until(self, done: Callable[[], bool], timeout: float) -> bool:
        """Step until ``done()`` is true or ``timeout`` sim seconds pass; whether it came true."""
        end = self.time + timeout
        while not done():
            if self.time >= end:
                return False
            self.advance(self.control_dt)
        return True

    def execute(self, op: Operation, timeout: float = 20.0) -> CommandStatus:
        """Send ``op`` and step until its status is terminal (or ``timeout`` sim seconds)."""
        cid, out = self.send(op)
        for _, msg in out:  # a rejection never becomes the current command
            if isinstance(msg, RobotState) and msg.command and msg.command.id == cid \
                    and msg.command.state == "rejected":
                return msg.command
        self.run_until(lambda: self.status is None or self.status.id != cid or self.status.state in COMMAND_ENDED,
                       timeout)
        if self.status is not None and self.status.id == cid and self.status.state in COMMAND_ENDED:
            return self.status
        return CommandStatus(id=cid, state="failed", reason=f"no result after {timeout} s (harness timeout)")

    def close(self) -> None:
        self.backend.close()


NODE = SimRobotNode
CONFIG = SimRobotConfig
