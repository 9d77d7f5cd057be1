"""Waiting on conditions, not on time: what the tests use instead of sleeps."""
from __future__ import annotations

import socket
import time


def wait_for(cond, timeout: float, step: float = 0.01):
    """Poll ``cond`` until it returns something truthy (returned) or ``timeout`` s pass (then the
    last value: falsy)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(step)
    return cond()


def free_port() -> int:
    """A loopback TCP port the operating system says is free now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
