"""The camera source: hands from a webcam, a video file or a stream URL, frame by frame.

A grabber thread reads each frame and stamps it with its capture time (the wall clock when the
grab returned; a file's frames are paced to their own rate from the first frame on, or read as
fast as possible with ``realtime: false``); a tracker thread runs MediaPipe's HandLandmarker
(mediapipe_source.py) on the newest frame, puts each hand in metres in front of the camera
(camera_geometry.py) and hands the result to the node through a short queue; ``poll()`` takes what
is ready. A tracker slower than the source skips frames (the frame counter still advances, so
hand/frame ``seq`` gaps show them) instead of queueing latency: a stream's decoder buffers
whatever is not read, so the grabber always reads. The end of a file and a camera or stream that stops delivering are *states* (``ended``,
``lost``) the node reports and acts on; nothing ends silently.
"""
from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np

from schemas.camera import ImageHand
from schemas.hand import Hand

from .camera_geometry import Intrinsics, locate, to_sensor
from .importers import landmarks_to_hand

log = logging.getLogger("gesturebot.hand_source")

Target = Union[int, str]


@dataclass(frozen=True)
class CameraSettings:
    target: Target                     # webcam index, video file or stream URL
    hfov_deg: float = 60.0             # horizontal field of view, for intrinsics from the image size
    intrinsics: Optional[tuple[float, float, float, float]] = None   # fx, fy, cx, cy (px)
    mirrored: bool = False             # images already flipped like a selfie preview (undone here)
    realtime: bool = True              # files: pace to their frame rate (False: as fast as possible)
    loop: bool = False                 # files: start again at the end
    image_hz: float = 10.0             # camera/image rate for the viewer's panel (0: none)
    image_width: int = 480             # camera/image width (px), aspect kept
    track_width: int = 640             # frames wider than this are scaled down for the tracker
    model: Optional[str] = None        # HandLandmarker .task bundle (default: the packaged one)
    max_hands: int = 2
    search_every: int = 10             # tracking fewer than max_hands: look for more every N frames
    min_confidence: float = 0.5
    fold_hidden_thumb: bool = True     # a straight thumb hidden behind its fist is folded (fist, not thumbs up)


@dataclass
class Captured:
    """What one frame gave: capture stamp (s), frame index, hands, and maybe the image for the panel."""

    stamp: float
    index: int
    device_t: float
    hands: list[Hand]
    image: Optional[tuple[bytes, int, int, list[ImageHand]]] = None


@dataclass
class CameraStatus:
    state: str = "streaming"           # streaming | ended | lost
    frames: int = 0                    # frames read from the device
    processed: int = 0                 # frames run through the tracker
    skipped: int = 0                   # frames skipped to keep up with a live source
    with_hands: int = 0
    fps: float = 0.0                   # the device's nominal rate
    process_ms: float = 0.0            # mean tracker + geometry time per frame
    detail: str = ""


def open_capture(target: Target):
    """A cv2.VideoCapture on ``target``, or ValueError saying what could not be opened."""
    import cv2

    if isinstance(target, str) and "://" not in target and not Path(target).is_file():
        raise ValueError(f"camera source: no video file {target!r} (a webcam is an index: --set device=0)")
    cap = cv2.VideoCapture(target)
    if not cap.isOpened():
        what = f"webcam {target}" if isinstance(target, int) else f"{target!r}"
        raise ValueError(f"camera source: cannot open {what}")
    if isinstance(target, int):
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)      # the newest frame, not a backlog
    return cap


class CameraSource:
    def __init__(self, settings: CameraSettings, clock: Callable[[], float] = time.time) -> None:
        import cv2

        from .mediapipe_source import LandmarkDetector

        self.settings = s = settings
        self.clock = clock
        self.is_file = isinstance(s.target, str) and "://" not in s.target
        self._cap = open_capture(s.target)
        self._detector = LandmarkDetector(s.model, max_hands=s.max_hands, min_confidence=s.min_confidence,
                                          search_every=s.search_every)
        self.status = CameraStatus(fps=float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0) or 30.0)
        self._K: Optional[Intrinsics] = None
        self._frame: queue.Queue = queue.Queue(maxsize=1)     # grabber -> tracker: the newest frame
        self._queue: queue.Queue = queue.Queue(maxsize=8)     # tracker -> node
        self._stop = threading.Event()
        self._last_palm: dict[str, tuple[float, np.ndarray]] = {}
        self._last_image = -np.inf
        # started by the first poll: a file plays, and a camera's frames count, from when the run's
        # clock first ticks (under a simulator the source starts before the clock does)
        self._threads = [threading.Thread(target=self._guarded, args=(self._grab_loop,), name="camera-grab", daemon=True),
                         threading.Thread(target=self._guarded, args=(self._track_loop,), name="camera-track",
                                          daemon=True)]

    # ---------------------------------------------------------------- node side
    def poll(self) -> tuple[float, list[Captured]]:
        """(the wall clock now, the frames captured since the last poll): the node moves capture
        times onto the run's clock (sim time when a simulator is the clock) by that offset."""
        if self._threads[0].ident is None:
            for thread in self._threads:
                thread.start()
        out = []
        while True:
            try:
                out.append(self._queue.get_nowait())
            except queue.Empty:
                return self.clock(), out

    @property
    def finished(self) -> bool:
        """The stream stopped (ended or lost) and everything it produced was polled."""
        return all(t.ident is not None and not t.is_alive() for t in self._threads) and self._queue.empty()

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            if thread.ident is not None:
                thread.join(timeout=5.0)
        self._cap.release()
        self._detector.close()

    # ---------------------------------------------------------------- threads
    def _guarded(self, loop: Callable[[], None]) -> None:
        try:
            loop()
        except Exception as exc:  # a decoder or tracker crash ends the stream, reported like a lost camera
            log.exception("camera source: %s failed", loop.__name__)
            self.status.state, self.status.detail = "lost", f"{loop.__name__} failed: {exc}"
            self._stop.set()
        finally:
            if loop == self._grab_loop:
                self._hand_over(None, newest_only=False)     # tells the tracker the stream is over

    def _hand_over(self, item, newest_only: bool) -> None:
        """Give the tracker ``item``: a live source replaces a frame not yet taken (it is stale);
        a file read as fast as possible waits until the tracker is ready."""
        if newest_only:
            try:
                self._frame.get_nowait()
                self.status.skipped += 1
            except queue.Empty:
                pass
            self._frame.put_nowait(item)
            return
        while not self._stop.is_set() or item is None:
            try:
                self._frame.put(item, timeout=0.1)
                return
            except queue.Full:
                if item is None and self._stop.is_set():
                    return

    def _grab_loop(self) -> None:
        import cv2

        s, st = self.settings, self.status
        period = 1.0 / st.fps
        t0: Optional[float] = None           # wall time of the stream's start
        offset = pos = 0.0                   # files: stream time of earlier loops, of this frame
        while not self._stop.is_set():
            if not self._cap.grab():
                if self.is_file and s.loop and st.frames:
                    offset += pos + period
                    self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                    continue
                if st.state == "streaming":
                    st.state = "ended" if self.is_file else "lost"
                    st.detail = (f"end of {s.target} after {st.frames} frames" if self.is_file
                                 else f"{'webcam ' if isinstance(s.target, int) else ''}{s.target} stopped "
                                      f"delivering frames after {st.frames}")
                return
            now = self.clock()
            st.frames += 1
            if self.is_file:
                pos = float(self._cap.get(cv2.CAP_PROP_POS_MSEC)) / 1000.0
                t0 = now - (offset + pos) if t0 is None else t0
                t = offset + pos
                if s.realtime:
                    self._stop.wait(max(0.0, t0 + t - self.clock()))
            else:
                t0 = now if t0 is None else t0
                t = now - t0
            ok, bgr = self._cap.retrieve()
            if not ok:
                st.skipped += 1
                continue
            self._hand_over((t0 + t, st.frames - 1, t, bgr), newest_only=s.realtime or not self.is_file)

    def _track_loop(self) -> None:
        while not self._stop.is_set():
            try:
                item = self._frame.get(timeout=0.1)
            except queue.Empty:
                continue
            if item is None:
                return
            captured = self._process(item[3], *item[:3])
            while not self._stop.is_set():
                try:
                    self._queue.put(captured, timeout=0.1)
                    break
                except queue.Full:
                    continue

    def _process(self, bgr: np.ndarray, stamp: float, index: int, t: float) -> Captured:
        """Tracker and geometry for one frame (the tracker thread)."""
        import cv2

        s, st = self.settings, self.status
        started = time.perf_counter()
        h, w = bgr.shape[:2]
        if self._K is None:
            self._K = Intrinsics(*s.intrinsics) if s.intrinsics else Intrinsics.from_fov(w, h, s.hfov_deg)
        scale = min(1.0, s.track_width / w)      # the tracker's own input is 192-224 px: a big frame only costs
        small = cv2.resize(bgr, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA) if scale < 1 else bgr
        detections = self._detector.detect(cv2.cvtColor(small, cv2.COLOR_BGR2RGB), int(round(t * 1000)))
        for det in detections:
            det.image = det.image / scale                     # landmarks in the full frame's pixels
        hands, image_hands = [], []
        for det in detections:
            side, uv, world = _unmirrored(det, w) if s.mirrored else (_side(det.label), det.image, det.world)
            try:
                points = to_sensor(locate(uv, world, self._K, fold_hidden_thumb=s.fold_hidden_thumb))
            except ValueError:
                continue                                     # a fit behind the camera: not a hand
            hand = landmarks_to_hand(points, side, confidence=det.score)
            hand.palm_velocity = self._velocity(side, stamp, np.asarray(hand.palm_position))
            hands.append(hand)
            image_hands.append((side, det.image, det.score))
        for side in set(self._last_palm) - {h.side for h in hands}:
            del self._last_palm[side]
        image = None
        if s.image_hz > 0 and stamp - self._last_image >= 1.0 / s.image_hz - 1e-6:
            self._last_image = stamp
            image = _panel_image(bgr, image_hands, s.image_width)
        st.processed += 1
        st.with_hands += bool(hands)
        st.process_ms += ((time.perf_counter() - started) * 1000.0 - st.process_ms) / st.processed
        return Captured(stamp=stamp, index=index, device_t=t, hands=hands, image=image)

    def _velocity(self, side: str, stamp: float, palm: np.ndarray) -> tuple[float, float, float]:
        last = self._last_palm.get(side)
        self._last_palm[side] = (stamp, palm)
        if last is None or stamp <= last[0]:
            return (0.0, 0.0, 0.0)
        return tuple(float(x) for x in (palm - last[1]) / (stamp - last[0]))


def _side(label: str) -> str:
    """MediaPipe's handedness is the chirality of the hand as it appears in the image (measured on
    the sample footage: its label agrees with the world landmarks' geometry every time)."""
    return "left" if label.lower().startswith("l") else "right"


def _unmirrored(det, width: int):
    """A detection in a mirrored (selfie) image as the camera really saw it: u and world x flipped,
    the other hand."""
    uv = det.image * np.array([-1.0, 1.0]) + np.array([width, 0.0])
    return ("right" if _side(det.label) == "left" else "left"), uv, det.world * np.array([-1.0, 1.0, 1.0])


def _panel_image(bgr: np.ndarray, hands, width: int) -> tuple[bytes, int, int, list[ImageHand]]:
    import cv2

    h, w = bgr.shape[:2]
    scale = min(1.0, width / w)
    small = cv2.resize(bgr, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA) \
        if scale < 1.0 else bgr
    ok, jpeg = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 75])
    if not ok:
        raise ValueError("camera source: JPEG encoding failed")
    marks = [ImageHand(side=side, landmarks=[(float(x), float(y)) for x, y in uv * scale], score=score)
             for side, uv, score in hands]
    return jpeg.tobytes(), small.shape[1], small.shape[0], marks
