"""Headless Chromium driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``):
open a page, wait until it has drawn something, take a PNG screenshot, and list every URL the page
requested. No extra Python package: the protocol is NUL-separated JSON on file descriptors 3/4.

Used by the viewer's screenshot test and by ``gesturebot view --screenshot``. Chromium's own
``--screenshot`` flag fires at the load event, before a WebAssembly app has compiled and drawn a
frame, so it only ever catches the viewer's loading screen.
"""
from __future__ import annotations

import base64
import io
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from typing import Optional

# The flags every run uses: headless, no sandbox (containers), no GPU, and nothing that phones home.
BASE_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
              "--disable-component-update", "--disable-sync", "--no-first-run",
              "--disable-default-apps", "--metrics-recording-only", "--mute-audio")
# WebGL without a GPU: ANGLE on SwiftShader (software Vulkan). Without these the canvas stays black.
WEBGL_FLAGS = ("--use-angle=swiftshader", "--enable-unsafe-swiftshader")


def find_chromium() -> Optional[str]:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return None


def distinct_colours(png: bytes, size: tuple[int, int] = (320, 200)) -> int:
    """Number of distinct RGB colours in a downscaled copy of the image (a blank page has ~1-5)."""
    from PIL import Image

    img = Image.open(io.BytesIO(png)).convert("RGB").resize(size)
    return len(set(img.tobytes()[i:i + 3] for i in range(0, size[0] * size[1] * 3, 3)))


@dataclass
class Shot:
    png: bytes
    colours: int
    seconds: float
    requested: list[str] = field(default_factory=list)


class Browser:
    """One headless Chromium; ``with Browser() as b: shot = b.screenshot(url)``."""

    def __init__(self, size: tuple[int, int] = (1280, 800), binary: Optional[str] = None,
                 extra_flags: tuple[str, ...] = WEBGL_FLAGS) -> None:
        binary = binary or find_chromium()
        if binary is None:
            raise FileNotFoundError("no chromium on PATH (Debian: apt-get install chromium)")
        self.profile = tempfile.mkdtemp(prefix="gb-chromium-")
        to_child_r, self._w = os.pipe()
        self._r, from_child_w = os.pipe()

        def wire_fds() -> None:  # in the child: our pipe ends become its fds 3 (in) and 4 (out)
            os.dup2(to_child_r, 200)
            os.dup2(from_child_w, 201)
            os.dup2(200, 3)
            os.dup2(201, 4)

        args = [binary, *BASE_FLAGS, *extra_flags, f"--user-data-dir={self.profile}",
                f"--window-size={size[0]},{size[1]}", "--remote-debugging-pipe", "about:blank"]
        self.proc = subprocess.Popen(args, preexec_fn=wire_fds, close_fds=False,
                                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
        os.close(to_child_r)
        os.close(from_child_w)
        self._buf = b""
        self._id = 0
        self.events: list[dict] = []

    def __enter__(self) -> "Browser":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def call(self, method: str, params: Optional[dict] = None, session: Optional[str] = None,
             timeout: float = 30.0) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            while b"\0" in self._buf:
                raw, self._buf = self._buf.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply.get("result", {})
                if "method" in reply:
                    self.events.append(reply)
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"chromium did not answer {method} in {timeout} s")
            ready, _, _ = select.select([self._r], [], [], left)
            if ready:
                chunk = os.read(self._r, 1 << 20)
                if not chunk:
                    raise EOFError("chromium closed the DevTools pipe (crashed or exited)")
                self._buf += chunk

    def screenshot(self, url: str, timeout: float = 60.0, min_colours: int = 200, settle: float = 2.0,
                   poll: float = 1.0) -> Shot:
        """Open ``url``; poll screenshots until one has ``min_colours`` distinct colours, then wait
        ``settle`` s (data still streaming in) and take the final one. Returns the last screenshot
        either way; the caller judges it."""
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        self.call("Network.enable", session=session)
        self.call("Page.enable", session=session)
        t0 = time.monotonic()
        self.call("Page.navigate", {"url": url}, session=session)
        png, colours = b"", 0
        while time.monotonic() - t0 < timeout:
            time.sleep(poll)
            png = self._capture(session)
            colours = distinct_colours(png)
            if colours >= min_colours:
                time.sleep(settle)
                png = self._capture(session)
                colours = distinct_colours(png)
                break
        requested = [e["params"]["request"]["url"] for e in self.events
                     if e.get("method") == "Network.requestWillBeSent"]
        return Shot(png, colours, time.monotonic() - t0, requested)

    def _capture(self, session: str) -> bytes:
        data = self.call("Page.captureScreenshot", {"format": "png"}, session=session)["data"]
        return base64.b64decode(data)

    def close(self) -> None:
        try:
            os.write(self._w, json.dumps({"id": 0, "method": "Browser.close"}).encode() + b"\0")
        except OSError:
            pass
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for fd in (self._w, self._r):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(self.profile, ignore_errors=True)
