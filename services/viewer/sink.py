"""Draw records -> rerun-sdk: one RecordingStream, an .rrd file and/or a gRPC data server with the
offline web viewer in front of it, the operator's layout as a blueprint."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Iterable, Optional

from .draw import CALIBRATION_PANEL, KINDS, Draw

WALL_CLOCK_EPOCH = 1e8  # stamps above this are seconds since 1970 (wall clock), below: sim time


def blueprint(calibrating: bool = False):
    """3D scene left; camera image (when a camera is the source) and gesture probabilities,
    sentence and plan (``calibrating``: the calibration's prompt instead) and event log right;
    timeline below."""
    import rerun.blueprint as rrb

    middle = (rrb.TextDocumentView(origin=CALIBRATION_PANEL, name="calibration") if calibrating else
              rrb.Horizontal(rrb.TextDocumentView(origin="sentence", name="sentence"),
                             rrb.TextDocumentView(origin="plan", name="plan")))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="scene",
                              eye_controls=rrb.EyeControls3D(position=(1.45, -0.75, 0.75), look_target=(0.6, 0.0, 0.1),
                                                             eye_up=(0.0, 0.0, 1.0))),
            rrb.Vertical(
                rrb.Horizontal(rrb.Spatial2DView(origin="camera", name="camera"),
                               rrb.TimeSeriesView(origin="gestures/static", name="static gestures")),
                middle,
                rrb.TextLogView(origin="/", contents=["feedback", "intent", "gestures/dynamic", "calibration/log"],
                                name="events"),
                row_shares=[2, 2, 1.5],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=True,
    )


@dataclass
class Lag:
    """Wall clock at drawing minus the drawn message's stamp (live runs, wall-clock stamps)."""

    last: float = 0.0
    max: float = 0.0
    n: int = 0

    def add(self, stamp: float) -> None:
        self.last = time.time() - stamp
        self.max = max(self.max, self.last)
        self.n += 1


def archetype(d: Draw):
    import rerun as rr

    if d.kind not in KINDS:
        raise ValueError(f"unknown draw kind {d.kind!r}")
    return getattr(rr, d.kind)(**d.data)


class RerunSink:
    """``log(stamp, draws)`` from one thread. ``save`` writes an .rrd; ``web`` serves the data over
    gRPC (buffered up to ``memory_limit`` so a browser opened later sees the whole session) and the
    offline web viewer on ``web_port``. The first calibration prompt drawn makes the calibrating
    layout the active one (``blueprint(calibrating=True)``)."""

    def __init__(self, save: Optional[str] = None, web: bool = False, web_port: int = 9090,
                 grpc_port: int = 9876, bind: str = "127.0.0.1", memory_limit: str = "25%",
                 timeline: str = "sim_time", app_id: str = "gesturebot",
                 recording_id: Optional[str] = None) -> None:
        import rerun as rr

        if not save and not web:
            raise ValueError("RerunSink needs an .rrd path to save to, or web=True")
        self.timeline = timeline
        self.rec = rr.RecordingStream(app_id, recording_id=recording_id)
        sinks = []
        if save:
            sinks.append(rr.FileSink(str(save)))
        if web:
            sinks.append(rr.GrpcServerSink(bind_ip=bind, port=grpc_port, server_memory_limit=memory_limit))
        self.rec.set_sinks(*sinks, default_blueprint=blueprint())
        self.rec.send_blueprint(blueprint(), make_active=True)
        self.web = None
        if web:
            from .web import OfflineWebViewer

            self.web = OfflineWebViewer(port=web_port, grpc_port=grpc_port, bind=bind)
        self.logged = 0
        self.lag: Optional[Lag] = Lag() if web else None
        self.calibrating = False

    @property
    def url(self) -> Optional[str]:
        return self.web.url() if self.web is not None else None

    def set_time(self, stamp: float) -> None:
        if stamp >= WALL_CLOCK_EPOCH:
            self.rec.set_time(self.timeline, timestamp=stamp)
        else:
            self.rec.set_time(self.timeline, duration=stamp)

    def log(self, stamp: float, draws: Iterable[Draw]) -> None:
        self.set_time(stamp)
        if self.lag is not None and stamp >= WALL_CLOCK_EPOCH:
            self.lag.add(stamp)
        for d in draws:
            if d.path == CALIBRATION_PANEL and not self.calibrating:
                self.calibrating = True
                self.rec.send_blueprint(blueprint(calibrating=True), make_active=True)
            self.rec.log(d.path, archetype(d), static=d.static)
            self.logged += 1

    def flush(self) -> None:
        self.rec.flush()

    def close(self) -> None:
        self.rec.flush()
        if self.web is not None:
            self.web.close()
        self.rec.disconnect()
