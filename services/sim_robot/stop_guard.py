"""sim_robot's stop guard: a process of its own that hears robot/stop and nothing else.

A robot/stop must be answered within 10 ms even while robot/cmd floods the robot with 60,000
messages a second; in the robot's process the stop's callback waits its turn for the interpreter
among the flood's. The guard shares no interpreter with the command stream: its own Zenoh session
(the robot's bus config and credentials: under the secure profile it is the ``sim_robot``
principal, which may publish robot/state and read robot/stop), subscribed to ``robot/stop`` only.
On each valid StopRequest it

1. pulls the brake line (brake_line.py), which the robot reads at every control cycle, physics step
   and message and then stops as for any stop (preempt, brake, hold, teleoperation blocked), under
   the stop's id; planning in progress gives way to it;
2. publishes the acknowledgement on robot/state at once: the robot's newest state stamped just after
   the sim time the robot was at (so it is in order: brake_line.py), mode ``stopped``, the stop
   ``succeeded``. It means the brake line is engaged; the arm is still within 200 ms (the robot's
   own states show it).

The robot still hears robot/stop itself and answers it too (its own copy stops it again, and
commands that reach it between the pull and that copy were sent before the stop: refused).

The adapter (adapter.py) starts the guard with the robot's process (the robot is up only once the
guard hears robot/stop, and refuses to start if it cannot), hands it the bus config on its stdin,
and ends it with itself: the guard exits when its stdin closes (the robot's end of the pipe goes
with the robot's process, however it ends) and asks the kernel to kill it if its parent dies
(PR_SET_PDEATHSIG); it ignores SIGINT and SIGTERM, which reach the robot's whole process group, so
the robot never runs a moment without it. If the guard dies the robot exits 1 (a robot without its
stop is not safe): the runner restarts it, with a fresh guard. Run alone: ``python -m
services.sim_robot.stop_guard FD PARENT_PID PRIORITY`` (FD: the brake line's descriptor, inherited;
PRIORITY: its SCHED_FIFO priority, 0 for normal scheduling), the bus config as JSON on stdin.
"""
from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

import msgspec

from runtime.codec import Rejected, decode, encode
from runtime.config import BusConfig
from schemas.keys import MAX_PAYLOAD_BYTES
from schemas.robot import CommandStatus, RobotState, StopRequest

from .brake_line import ACK_AFTER_S, BrakeLine

PR_SET_PDEATHSIG = 1


def acknowledgement(stop_id: str, horizon: float, newest: bytes) -> bytes:
    """The answer to ``stop_id`` on robot/state: the robot's newest state (wire bytes) as of the
    pull, stamped ``ACK_AFTER_S`` after the robot's horizon, stopped, the stop succeeded."""
    state = decode(newest, RobotState)
    return encode(msgspec.structs.replace(
        state, stamp=max(state.stamp, horizon) + ACK_AFTER_S, mode="stopped",
        command=CommandStatus(id=stop_id, state="succeeded", progress=1.0)))


def serve(line: BrakeLine, bus_cfg: BusConfig, until: threading.Event) -> None:
    """Hear robot/stop on a session of its own until ``until`` is set."""
    from runtime.bus import Bus

    cap = MAX_PAYLOAD_BYTES["robot/stop"]

    def on_stop(_topic: str, payload: bytes) -> None:
        heard = time.perf_counter()
        if len(payload) > cap:
            return
        try:
            req = decode(payload, StopRequest)
        except Rejected:  # not a stop: the robot's own subscription reports it
            return
        horizon, newest = line.pull(req.command_id)
        if newest:  # b"": the robot has shown no state yet; it answers the stop itself
            bus.put("robot/state", acknowledgement(req.command_id, horizon, newest), urgent=True)
            line.answered((time.perf_counter() - heard) * 1000)

    with Bus(bus_cfg) as bus:
        bus.wait_matched(["robot/state"], bus.match_timeout)  # a stop's answer never waits for a reader
        bus.publisher("robot/state", urgent=True)
        bus.subscribe_topic("robot/stop", on_stop)
        line.ready()
        until.wait()


def main(argv: list[str]) -> int:
    fd, parent, priority = int(argv[0]), int(argv[1]), int(argv[2])
    for sig in (signal.SIGINT, signal.SIGTERM):  # they reach the robot's whole group: follow the robot
        signal.signal(sig, signal.SIG_IGN)
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the robot died before the kernel watched it
        return 1
    if priority:  # before the session opens: its threads inherit it
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            print(f"stop guard: real-time priority {priority} refused ({exc}): normal scheduling", file=sys.stderr)
    bus_cfg = msgspec.json.decode(sys.stdin.buffer.readline(), type=BusConfig)
    line = BrakeLine(fd)
    robot_gone = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.buffer.read(), robot_gone.set()), daemon=True).start()
    serve(line, bus_cfg, robot_gone)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
