"""sim_robot's Zenoh adapter: what runs beside the node in its process (``python -m
services.sim_robot``, ``gesturebot service sim_robot``), that is its stop guard (stop_guard.py).

In-process runs (the closed loop, the lock-step harness, tests that call ``runtime.service.run``)
have no guard: the node's brake line is never pulled there (node.py ``NoBrakeLine``).
"""
from __future__ import annotations

import contextlib
import logging
import os
import subprocess
import sys
import threading
import time
from typing import Iterator

import msgspec

from runtime.config import BusConfig

from .brake_line import BrakeLine

log = logging.getLogger("gesturebot.sim_robot")
GUARD_START_S = 30.0  # the guard hears robot/stop within this long or the robot refuses to start


class GuardError(RuntimeError):
    """The stop guard could not start: the robot must not run without it."""


@contextlib.contextmanager
def attach(node, bus_cfg: BusConfig) -> Iterator[None]:
    """sim_robot's adapter: run ``node`` with its stop guard (unless ``stop_guard: false``), the
    brake line attached; the guard gone, the node exits 1. Raises GuardError when it cannot start."""
    if not node.cfg.stop_guard:
        yield
        return
    line = BrakeLine.create()
    closing = threading.Event()
    guard = subprocess.Popen([sys.executable, "-m", "services.sim_robot.stop_guard", str(line.fd), str(os.getpid()),
                              str(node.cfg.stop_guard_priority)],
                             stdin=subprocess.PIPE, pass_fds=(line.fd,))
    try:
        with contextlib.suppress(BrokenPipeError):   # a guard that died at once: said below, with its exit code
            guard.stdin.write(msgspec.json.encode(bus_cfg) + b"\n")
            guard.stdin.flush()
        deadline = time.monotonic() + GUARD_START_S
        while not line.guard_ready:
            if guard.poll() is not None or time.monotonic() > deadline:
                raise GuardError(f"the stop guard did not come up (exit code {guard.poll()}): a robot without "
                                 f"its stop is not safe; set stop_guard: false to run without one")
            time.sleep(0.01)
        node.brake_line = line

        def watch() -> None:
            code = guard.wait()
            if node.exit_code is None and not closing.is_set():
                log.error("sim_robot: the stop guard exited (code %s): stopping (a robot without its stop "
                          "is not safe; the runner restarts it with a new one)", code)
                node.exit_code = 1

        threading.Thread(target=watch, daemon=True).start()
        yield
    finally:
        closing.set()
        with contextlib.suppress(OSError):
            guard.stdin.close()
        try:
            guard.wait(10)
        except subprocess.TimeoutExpired:
            guard.kill()
            guard.wait()
        line.close()
