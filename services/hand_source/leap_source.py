"""Leap Motion / Ultraleap devices through the Ultraleap Python bindings (optional).

Install the Ultraleap Gemini tracking service and its Python bindings
(github.com/ultraleap/leapc-python-bindings: ``pip install -e leapc-python-api``), then run
``gesturebot service hand_source --set source=leap --clock wall``. Leap millimetres are
converted to metres; the axes are already the sensor frame's (x right, y up, z toward the user).
Without the bindings the service refuses to start with this explanation.
"""
from __future__ import annotations

import queue

import numpy as np

from schemas.hand import HandFrame

from people.skeleton import to_hand


class LeapSource:
    def __init__(self) -> None:
        try:
            import leap  # noqa: F401
        except ImportError as exc:
            raise ValueError("source 'leap' needs the Ultraleap Python bindings (module 'leap'); "
                             "see services/hand_source/leap_source.py") from exc
        import leap

        self._leap = leap
        self._frames: queue.SimpleQueue = queue.SimpleQueue()
        source = self

        class _Listener(leap.Listener):
            def on_tracking_event(self, event):
                source._frames.put(event)

        self._conn = leap.Connection()
        self._conn.add_listener(_Listener())
        self._ctx = self._conn.open()
        self._ctx.__enter__()
        self.seq = 0

    def poll(self, now: float, sensor_pose) -> list[HandFrame]:
        out = []
        while True:
            try:
                ev = self._frames.get_nowait()
            except queue.Empty:
                return out
            hands = [self._hand(h) for h in ev.hands]
            out.append(HandFrame(stamp=now, seq=int(ev.tracking_frame_id), device_stamp=ev.timestamp * 1e-6,
                                 hands=hands, sensor_pose=sensor_pose, source="leap"))

    def _hand(self, h):
        v = lambda p: np.array([p.x, p.y, p.z]) * 1e-3  # noqa: E731
        J = np.array([[v(d.bones[b].prev_joint) for b in range(4)] + [v(d.bones[3].next_joint)] for d in h.digits])
        side = "left" if str(h.type).lower().endswith("left") else "right"
        return to_hand(J, v(h.palm.position), v(h.arm.next_joint), np.array([h.palm.direction.x, h.palm.direction.y, h.palm.direction.z]),
                       np.array([h.palm.normal.x, h.palm.normal.y, h.palm.normal.z]), side)

    def close(self) -> None:
        self._ctx.__exit__(None, None, None)
