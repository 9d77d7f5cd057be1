"""sim_robot's stop guard (services/sim_robot/stop_guard.py, brake_line.py): a robot/stop is
acknowledged by a process that shares no interpreter with the command stream.

Over Zenoh with sim_robot as its own process: the guard answers a stop while the robot's process is
frozen (SIGSTOP: nothing in it runs), and the arm ends still once it runs again; a reader keeping
the newest state never sees the motion running after the acknowledgement; the guard dies with a
SIGKILLed robot, and a restarted robot stops with a fresh guard. In-process (no Zenoh): the brake
line's order and what the node does with a pull."""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Iterator

import msgspec
import pytest
import yaml

from runtime.bus import Bus
from runtime.codec import decode, encode
from runtime.ordering import InOrder
from schemas.robot import MoveTo, RobotCommand, RobotState, StopRequest
from services.sim_robot.brake_line import BrakeLine
from services.sim_robot.node import SimRobotConfig, SimRobotNode
from services.sim_robot.stop_guard import acknowledgement
from tests.waits import wait_for

ROOT = Path(__file__).resolve().parent.parent
STILL = 0.01  # rad/s

pytestmark = pytest.mark.reliability


def write_bus(cfg, path: Path) -> Path:
    path.write_text(yaml.safe_dump(msgspec.to_builtins(cfg)))
    return path


@contextlib.contextmanager
def robot(bus_file: Path, probe: Bus) -> Iterator[subprocess.Popen]:
    """sim_robot (kinematic, no snapshot) in its own process, up once this yields."""
    proc = subprocess.Popen([sys.executable, "-m", "services.sim_robot", "--bus", str(bus_file), "--set",
                             "backend=kinematic", "--set", "snapshot=''"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(lambda: proc.poll() is not None or "sim_robot" in probe.alive(timeout=0.3), 60.0)
        assert proc.poll() is None, proc.stderr.read()
        yield proc
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(proc.pid, signal.SIGCONT)
        proc.terminate()
        proc.wait(30)


def children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError):
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                if int(fields[1]) == pid and fields[0] != "Z":
                    found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


class StateLog:
    """Every robot/state this client receives, in arrival order."""

    def __init__(self, bus: Bus) -> None:
        self.states: list[RobotState] = []
        self.lock = threading.Lock()
        bus.subscribe_topic("robot/state", self._on)

    def _on(self, _topic: str, payload: bytes) -> None:
        with self.lock:
            self.states.append(decode(payload, RobotState))

    def snapshot(self) -> list[RobotState]:
        with self.lock:
            return list(self.states)

    def first(self, pred):
        return next((s for s in self.snapshot() if pred(s)), None)


def stop_while_frozen(proc: subprocess.Popen, stations: Bus, executor: Bus, log: StateLog, tag: str) -> RobotState:
    """Move the arm, freeze the robot's process, stop on robot/stop; the acknowledgement received
    while it is frozen (from the guard: nothing in the robot's process runs). Thawed on return."""
    executor.put("robot/cmd", encode(RobotCommand(id=f"{tag}/move", op=MoveTo(position=(0.6, 0.3, 0.3), speed=0.5))))
    assert wait_for(lambda: log.first(lambda s: s.command and s.command.id == f"{tag}/move"
                                      and s.command.state == "running" and max(map(abs, s.dq)) > 0.05), 20.0)
    req = StopRequest(stamp=float(len(tag)), station=f"test {tag}")
    os.kill(proc.pid, signal.SIGSTOP)
    try:
        stations.put("robot/stop", encode(req))
        ack = wait_for(lambda: log.first(lambda s: s.command and s.command.id == req.command_id), 5.0)
    finally:
        os.kill(proc.pid, signal.SIGCONT)
    assert ack is not None, "no acknowledgement while the robot's process was frozen: no stop guard answered"
    assert ack.command.state == "succeeded" and ack.mode == "stopped"
    return ack


def ends_still_in_order(log: StateLog, ack: RobotState) -> None:
    """The robot's own states after the acknowledgement: still, stopped under the stop's id; and a
    reader keeping the newest (runtime/ordering.py) never takes a state saying otherwise after it."""
    def settled():
        later = [s for s in log.snapshot() if s.stamp > ack.stamp + 0.3]
        return later and all(abs(v) < STILL for v in later[-1].dq) and later[-1]
    last = wait_for(settled, 20.0)
    assert last, "the arm never ended still after the stop"
    assert last.mode == "stopped" and last.command.id == ack.command.id
    order, after_ack = InOrder(), False
    for s in log.snapshot():
        if order.fresh(s):
            after_ack = after_ack or s is ack
            if after_ack:
                assert says_stopped(s, ack.command.id), (s.mode, s.command)


def says_stopped(state: RobotState, stop_id: str) -> bool:
    """Stopped, under the stop or ending a command it preempted (nothing running)."""
    command = state.command
    return state.mode == "stopped" and (command.id == stop_id or (command.state == "preempted" and stop_id in command.reason))


@pytest.mark.timeout(180)
def test_the_guard_acknowledges_a_stop_the_frozen_robot_cannot_and_the_arm_ends_still(bus_config, tmp_path):
    cfg = msgspec.structs.replace(bus_config, lease_ms=20000)  # a frozen peer keeps its links
    with Bus(cfg) as probe:
        log = StateLog(probe)
        with robot(write_bus(cfg, tmp_path / "bus.yaml"), probe) as proc:
            probe.wait_matched(["robot/cmd", "robot/stop"], 5.0)
            ack = stop_while_frozen(proc, probe, probe, log, "a")
            ends_still_in_order(log, ack)


@pytest.mark.timeout(240)
def test_the_guard_dies_with_a_killed_robot_and_a_restarted_robot_stops_with_a_new_one(bus_config, tmp_path):
    cfg = msgspec.structs.replace(bus_config, lease_ms=20000)
    bus_file = write_bus(cfg, tmp_path / "bus.yaml")
    with Bus(cfg) as probe:
        log = StateLog(probe)
        with robot(bus_file, probe) as first:
            guards = children(first.pid)
            assert len(guards) == 1 and b"stop_guard" in Path(f"/proc/{guards[0]}/cmdline").read_bytes()
            os.kill(first.pid, signal.SIGKILL)  # the robot alone, not its group: the guard must follow
            assert wait_for(lambda: not alive(guards[0]), 10.0), "the stop guard outlived its robot"
            assert wait_for(lambda: "sim_robot" not in probe.alive(timeout=0.3), 30.0)  # its token gone
        with robot(bus_file, probe) as second:
            renewed = children(second.pid)
            assert len(renewed) == 1 and renewed != guards
            probe.wait_matched(["robot/cmd", "robot/stop"], 5.0)
            ends_still_in_order(log, stop_while_frozen(second, probe, probe, log, "restarted"))
        assert wait_for(lambda: not alive(renewed[0]), 10.0), "the stop guard outlived its robot's exit"


@pytest.mark.parametrize("gone_before_written_to", [False, True])
def test_a_robot_whose_guard_cannot_start_refuses_to_start(monkeypatch, capsys, gone_before_written_to):
    from runtime.service import main
    from services.sim_robot.adapter import attach

    monkeypatch.setattr(sys, "executable", "/bin/false")  # the guard's interpreter: exits at once
    if gone_before_written_to:  # as CI once found it: the robot's write to the guard breaks its pipe
        popen = subprocess.Popen

        def started_and_gone(*args, **kwargs):
            proc = popen(*args, **kwargs)
            proc.wait()
            return proc
        monkeypatch.setattr(subprocess, "Popen", started_and_gone)
    argv = ["--set", "backend=kinematic", "--set", "snapshot=''"]
    assert main(SimRobotNode, SimRobotConfig, argv, attach=attach) == 1
    assert "sim_robot: refusing to start: the stop guard did not come up" in capsys.readouterr().err


# ----------------------------------------------------------------------------- in-process: the brake line


@pytest.fixture
def lines():
    """A kinematic node with a brake line, and the guard's end of that line."""
    node = SimRobotNode(SimRobotConfig(backend="kinematic", snapshot=""))
    robot_end = BrakeLine.create()
    guard_end = BrakeLine(os.dup(robot_end.fd))
    node.brake_line = robot_end
    node.tick(0.0)
    yield node, guard_end
    guard_end.close()
    robot_end.close()


def states(out) -> list[RobotState]:
    return [m for t, m in out if t == "robot/state"]


def test_a_pulled_line_stops_the_arm_at_the_next_cycle_and_the_guards_answer_is_in_order(lines):
    node, guard = lines
    before = states(node.send(MoveTo(position=(0.6, 0.3, 0.3), speed=0.5), "m")[1]) + states(node.advance(0.3))
    assert node.status.state == "running"
    horizon, newest = guard.pull("stop:test@1.000")
    ack = decode(acknowledgement("stop:test@1.000", horizon, newest), RobotState)
    built_at_horizon = states(node.refuse("robot/cmd", encode(RobotCommand(id="late", op=MoveTo(position=(0.5, 0, 0.3)))),
                                          "queue full"))
    after = states(node.advance(0.3))
    assert built_at_horizon[0].command.id == "m" and built_at_horizon[0].command.state == "preempted"
    assert after and all(s.mode == "stopped" for s in after) and node.status.id == "stop:test@1.000"
    key = lambda s: (s.stamp, s.seq)  # noqa: E731 (readers' order: runtime/ordering.py)
    assert all(key(s) < key(ack) for s in before + built_at_horizon)  # dropped if they arrive after it
    assert all(key(s) > key(ack) for s in after[1:])  # the next control cycles' are taken


def test_a_line_pulled_during_a_physics_step_leaves_no_running_state_newer_than_the_answer(lines):
    """The robot frozen inside a step (as SIGSTOP may find it): the guard reads the horizon of the
    check before the step; the robot sees the pull after the step, at a later stamp. Every state
    built from then on, the preempted command's end included, is newer than the answer and must say
    stopped (CI once saw a "busy" there)."""
    node, guard = lines
    node.send(MoveTo(position=(0.6, 0.3, 0.3), speed=0.5), "m")
    node.advance(0.2)
    step, answers = node.backend.step, []

    def step_with_a_pull():
        if not answers:
            horizon, newest = guard.pull("stop:test@4.000")
            answers.append(decode(acknowledgement("stop:test@4.000", horizon, newest), RobotState))
        step()

    node.backend.step = step_with_a_pull
    built = states(node.advance(0.1))
    key = lambda s: (s.stamp, s.seq)  # noqa: E731 (readers' order: runtime/ordering.py)
    newer = [s for s in built if key(s) > key(answers[0])]
    assert any(s.command.id == "m" and s.command.state == "preempted" for s in newer)
    assert all(says_stopped(s, "stop:test@4.000") for s in newer), [(s.mode, s.command.id) for s in newer]


def test_commands_sent_before_a_pulled_stop_are_refused_until_its_own_copy_arrives(lines):
    node, guard = lines
    node.send(MoveTo(position=(0.6, 0.3, 0.3), speed=0.5), "m")
    node.advance(0.2)
    guard.pull(StopRequest(stamp=2.0, station="key").command_id)
    node.advance(0.02)
    refused = states(node.send(MoveTo(position=(0.5, 0.0, 0.3)), "in flight")[1])
    assert refused[-1].command.state == "rejected" and "stop guard" in refused[-1].command.reason
    own_copy = states(node.handle("robot/stop", StopRequest(stamp=2.0, station="key")))
    assert own_copy[-1].command.id == "stop:key@2.000" and own_copy[-1].mode == "stopped"
    accepted = states(node.send(MoveTo(position=(0.5, 0.0, 0.3)), "after")[1])
    assert accepted[-1].command.state == "accepted"


def test_a_stop_heard_first_by_the_robot_is_not_stopped_again_by_its_pull(lines):
    node, guard = lines
    node.handle("robot/stop", StopRequest(stamp=3.0, station="key"))
    node.send(MoveTo(position=(0.5, 0.0, 0.3)), "next")
    guard.pull("stop:key@3.000")
    node.advance(0.02)
    assert node.status.id == "next"  # the late pull of a stop already done preempts nothing


def test_a_stop_repeated_alike_is_stopped_by_its_pull_every_time(lines):
    """A station that stamps every stop alike (an external tool sending StopRequest() with its
    defaults): the same id again, later, is another stop, and its pull halts the arm at once; the
    guard's acknowledgement is never a stop the robot let pass."""
    node, guard = lines
    repeated = StopRequest(station="tool")
    guard.pull(repeated.command_id)
    node.advance(0.02)
    node.handle("robot/stop", repeated)  # its own copy: the pair is done
    for k in range(3):
        node.send(MoveTo(position=(0.6, 0.25 * (k - 1), 0.3), speed=0.1), f"move{k}")
        node.advance(1.1)  # later than the copy's wait: the next same-id stop is another stop
        assert node.status.state == "running"
        guard.pull(repeated.command_id)
        node.advance(0.02)
        assert node.mode == "stopped" and node.status.id == repeated.command_id, f"pull {k} let the arm run"
        node.handle("robot/stop", repeated)


def test_planning_gives_way_to_a_pulled_line(lines):
    node, guard = lines
    assert not node.arm.interrupted()
    guard.pull("stop:test@4.000")
    assert node.arm.interrupted()
    node.advance(0.02)
    assert not node.arm.interrupted() and node.mode == "stopped"
