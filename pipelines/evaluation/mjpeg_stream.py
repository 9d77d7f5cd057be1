"""A never-ending camera on loopback: an MJPEG-over-HTTP stream (what IP cameras and phone webcam
apps serve) of a video's frames, looped, or of generated frames, at a fixed rate, for tests and the
camera benchmark. ``stop()`` ends the stream as a camera that is unplugged would."""
from __future__ import annotations

import http.server
import socketserver
import threading
import time
from typing import Optional

import numpy as np


def _frames(video: Optional[str], width: int, height: int) -> list[bytes]:
    import cv2

    images = []
    if video:
        cap = cv2.VideoCapture(video)
        while True:
            ok, img = cap.read()
            if not ok:
                break
            images.append(img)
        cap.release()
        if not images:
            raise ValueError(f"no frames in {video!r}")
    else:   # a moving gradient: a stream with no hands in it
        x = np.linspace(0, 255, width, dtype=np.float32)
        images = [np.repeat(((x + 8 * k) % 256).astype(np.uint8)[None, :, None], height, 0).repeat(3, 2)
                  for k in range(32)]
    return [cv2.imencode(".jpg", img)[1].tobytes() for img in images]


class MjpegStream:
    def __init__(self, video: Optional[str] = None, fps: float = 30.0, width: int = 320, height: int = 240) -> None:
        self._jpegs = _frames(video, width, height)
        self._period = 1.0 / fps
        self._stopped = threading.Event()
        stream = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:
                pass

            def do_GET(self) -> None:
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.end_headers()
                k, next_t = 0, time.monotonic()
                try:
                    while not stream._stopped.is_set():
                        jpeg = stream._jpegs[k % len(stream._jpegs)]
                        self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n"
                                         % len(jpeg) + jpeg + b"\r\n")
                        k += 1
                        next_t += stream._period
                        stream._stopped.wait(max(0.0, next_t - time.monotonic()))
                except (BrokenPipeError, ConnectionResetError):
                    pass

        self._server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()
        self.url = f"http://127.0.0.1:{self._server.server_address[1]}/stream.mjpg"

    def stop(self) -> None:
        self._stopped.set()
        self._server.shutdown()
        self._server.server_close()

    def __enter__(self) -> "MjpegStream":
        return self

    def __exit__(self, *exc) -> None:
        if not self._stopped.is_set():
            self.stop()
