"""The brake line: the few words sim_robot and its stop guard (stop_guard.py) share in memory.

The guard, a process of its own with its own Zenoh session, hears ``robot/stop`` and *pulls* the
line: it writes the stop's id and counts it (``pulls``). The robot reads the line at every check
point of its control loop (node.py ``_brake_line_check``: before each control cycle, after each
physics step, before each message) and stops with that id; planning gives way to a pulled line as
it does to a waiting stop. The other way the robot *shows* the guard its newest robot/state (the
bytes, under a seqlock) and, before each check, the sim time of the states it builds until the next
check (``horizon``), so the guard can answer the stop on robot/state at once: that state, stamped
just after the horizon, mode ``stopped``, the stop ``succeeded``.

Why the answer is in order (readers keep the newest by (stamp, seq): runtime/ordering.py): the
robot writes the horizon, then reads ``pulls``; the guard writes ``pulls``, then reads the horizon,
each with a full fence between (Dekker's pattern). So either the robot's check sees the pull (and
every state it builds from then on says stopped, the end of the command it preempts included), or
the guard reads a horizon at least the stamp of every state the robot builds before its next
check. The answer, stamped ``ACK_AFTER_S`` after that horizon, is newer than every state built
without the pull, and older than the robot's next control cycle's (a whole cycle later): a reader
never takes a "running" after it, nor drops it for one built before. The robot's own states at
the horizon's stamp that follow it are dropped by readers as stale; they say the same (and the
executor still logs the commands they end).

Memory is an anonymous file (``os.memfd_create``) the guard inherits by its descriptor: nothing is
named, nothing outlives the two processes. Words are aligned 8-byte fields (single stores on
x86-64 and aarch64); strings go under a seqlock (odd while written), the robot's state in two slots
written in turn, so the guard never waits for a write the robot's thread is in the middle of (that
thread waits for its process's interpreter, which is what the guard must not wait for).
"""
from __future__ import annotations

import ctypes
import mmap
import os
import threading
from typing import Optional

from runtime.codec import encode
from schemas.keys import MAX_PAYLOAD_BYTES

ACK_AFTER_S = 1e-6  # the guard's answer is stamped this much sim time after the robot's horizon
MAX_ID_BYTES = 256  # a stop id is "stop:<station>@<stamp>"; a longer station name is cut
MAX_STATE_BYTES = MAX_PAYLOAD_BYTES["robot/state"]
SERVED_KEPT = 1000  # the guard's latest answer times kept for the robot's stats


class _State(ctypes.Structure):
    _fields_ = [
        ("version", ctypes.c_uint64),        # robot: seqlock (odd while written)
        ("length", ctypes.c_uint64),
        ("wire", ctypes.c_ubyte * MAX_STATE_BYTES),  # robot: a periodic robot/state (wire bytes)
    ]


class _Layout(ctypes.Structure):
    _fields_ = [
        ("guard_ready", ctypes.c_uint64),    # guard: 1 once it hears robot/stop and may publish robot/state
        ("pulls", ctypes.c_uint64),          # guard: stops heard so far
        ("id_version", ctypes.c_uint64),     # guard: seqlock of stop_id
        ("id_len", ctypes.c_uint64),
        ("stop_id", ctypes.c_ubyte * MAX_ID_BYTES),  # guard: the newest stop's id
        ("horizon", ctypes.c_double),        # robot: sim time of the states it builds until its next check
        ("served", ctypes.c_uint64),         # guard: stops answered (the times of the latest: served_ms)
        ("served_ms", ctypes.c_double * SERVED_KEPT),  # guard: its callback -> the answer published
        ("state_slot", ctypes.c_uint64),     # robot: which of the two states is the newest
        ("states", _State * 2),
    ]


_fence_lock = threading.Lock()


def _fence() -> None:
    """A full memory barrier: an uncontended lock's atomic read-modify-write (x86 ``lock cmpxchg``)."""
    with _fence_lock:
        pass


class BrakeLine:
    """One end of the line over a shared mapping (``BrakeLine.create()`` makes it, ``open(fd)``
    attaches to it in the guard). Each field has one writer: methods say whose they are."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self._map = mmap.mmap(fd, ctypes.sizeof(_Layout))
        self._words = _Layout.from_buffer(self._map)
        self.handled = self._words.pulls  # robot: the pulls it has answered

    @classmethod
    def create(cls) -> "BrakeLine":
        fd = os.memfd_create("gesturebot-brake-line", 0)  # inheritable only where passed (pass_fds)
        os.ftruncate(fd, ctypes.sizeof(_Layout))
        return cls(fd)

    def close(self) -> None:
        del self._words
        self._map.close()
        os.close(self.fd)

    # --- the robot's end ----------------------------------------------------------------------
    def waiting(self) -> bool:
        """A pull not answered yet (cheap: planning asks it between iterations)."""
        return self._words.pulls != self.handled

    def pulled(self, now: float) -> Optional[str]:
        """Check the line: ``now`` is the sim time of every state the robot builds until its next
        check. The id of the newest stop pulled since the last check, or None."""
        words = self._words
        words.horizon = now
        _fence()
        pulls = words.pulls
        if pulls == self.handled:
            return None
        self.handled = pulls
        raw = _read_locked(words, "id_version", lambda: ctypes.string_at(ctypes.addressof(words.stop_id), words.id_len),
                           spin=True)
        return raw.decode(errors="replace")

    def show(self, state) -> None:
        """The robot's newest periodic RobotState, for the guard's answer."""
        words = self._words
        wire = encode(state)
        if len(wire) > MAX_STATE_BYTES:
            return
        slot = 1 - words.state_slot  # the one the guard is not reading: it never waits for this write
        state = words.states[slot]
        state.version += 1
        ctypes.memmove(ctypes.addressof(state.wire), wire, len(wire))
        state.length = len(wire)
        state.version += 1
        words.state_slot = slot

    @property
    def guard_ready(self) -> bool:
        return bool(self._words.guard_ready)

    def stats(self) -> dict:
        """The guard's answers: how many, and of the latest SERVED_KEPT its callback -> the answer
        published (p50 / max, ms), for ``gesturebot ps``."""
        words = self._words
        n = words.served
        if not n:
            return {}
        ms = sorted(words.served_ms[:min(n, SERVED_KEPT)])
        return {"stop_guard": {"answered": n, "p50": round(ms[len(ms) // 2], 3), "max": round(ms[-1], 3)}}

    # --- the guard's end ----------------------------------------------------------------------
    def ready(self) -> None:
        self._words.guard_ready = 1

    def answered(self, ms: float) -> None:
        """A stop answered ``ms`` after its callback began."""
        words = self._words
        words.served_ms[words.served % SERVED_KEPT] = ms
        words.served += 1

    def pull(self, stop_id: str) -> tuple[float, bytes]:
        """Engage the line for ``stop_id``; (the robot's horizon then, its newest state's bytes:
        b"" before it showed one)."""
        words = self._words
        raw = stop_id.encode()[:MAX_ID_BYTES]
        words.id_version += 1
        ctypes.memmove(ctypes.addressof(words.stop_id), raw, len(raw))
        words.id_len = len(raw)
        words.id_version += 1
        words.pulls += 1
        _fence()
        horizon = words.horizon
        newest = words.state_slot
        while True:  # the newest state, else the one before: never a wait for the robot's write
            for slot in (newest, 1 - newest):
                state = words.states[slot]
                wire = _read_locked(state, "version", lambda: ctypes.string_at(ctypes.addressof(state.wire), state.length))
                if wire is not None:
                    return horizon, wire


def _read_locked(words, version: str, read, spin: bool = False) -> Optional[bytes]:
    """``read()`` under the seqlock ``version``; None when its writer wrote meanwhile (with
    ``spin``: again until it has not)."""
    while True:
        before = getattr(words, version)
        if before % 2 == 0:
            data = read()
            if getattr(words, version) == before:
                return data
        if not spin:
            return None
