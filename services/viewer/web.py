"""Rerun's bundled web viewer, served so that it works offline and talks to nobody but us.

rerun-sdk's wheel carries the web viewer (index.html, re_viewer.js, re_viewer_bg.wasm) and
``rr.serve_web_viewer`` serves it. As shipped, the page still reaches out: a Google Fonts
stylesheet, a GitHub "latest release" check and usage analytics (tel.rerun.io), none of which a
robot cell wants (and offline they only fail). So the bundled server runs on a private loopback
port and this small front serves its files with a patched index.html: the font link removed and a
guard, run before the viewer starts, that refuses any fetch/XHR/beacon to a host other than the
page's own or the data server's. Opening ``http://HOST:PORT/`` with no query redirects to the
viewer already connected to this host's data server.
"""
from __future__ import annotations

import re
import socket
import threading
import urllib.parse
import urllib.request
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Optional

# Runs first in <head>: only the page's host, loopback and the hosts named in ?url= may be fetched.
GUARD = """<script>
(function () {
  var allowed = new Set([location.hostname, "localhost", "127.0.0.1", "[::1]", "::1"]);
  new URLSearchParams(location.search).getAll("url").forEach(function (u) {
    try { allowed.add(new URL(u.replace(/^rerun\\+/, "")).hostname); } catch (e) {}
  });
  function ok(u) {
    try { return allowed.has(new URL(String(u), location.href).hostname); } catch (e) { return true; }
  }
  var realFetch = window.fetch.bind(window);
  window.fetch = function (input, init) {
    var u = (input && input.url) ? input.url : input;
    if (!ok(u)) { return Promise.reject(new TypeError("gesturebot viewer is offline: " + u)); }
    return realFetch(input, init);
  };
  var realOpen = XMLHttpRequest.prototype.open;
  XMLHttpRequest.prototype.open = function (method, u) {
    if (!ok(u)) { throw new TypeError("gesturebot viewer is offline: " + u); }
    return realOpen.apply(this, arguments);
  };
  if (navigator.sendBeacon) { navigator.sendBeacon = function () { return false; }; }
})();
</script>
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def patch_index(html: str) -> str:
    """The bundled index.html without external links and with the network guard first in <head>."""
    html = re.sub(r'<link[^>]+fonts\.(googleapis|gstatic)\.com[^>]*/?>\s*', "", html, flags=re.S)
    return html.replace("<head>", "<head>\n" + GUARD, 1)


def viewer_query(grpc_url: str) -> str:
    return "url=" + urllib.parse.quote(grpc_url, safe=":/") + "&hide_welcome_screen&persist=0"


class OfflineWebViewer:
    """Serve the bundled viewer on ``bind:port``; ``grpc_port`` is the data server to connect to."""

    def __init__(self, port: int = 9090, grpc_port: int = 9876, bind: str = "127.0.0.1",
                 upstream_port: Optional[int] = None) -> None:
        import rerun as rr

        self.grpc_port = grpc_port
        self.upstream_port = upstream_port or free_port()
        rr.serve_web_viewer(web_port=self.upstream_port, open_browser=False)
        self._cache: dict[str, tuple[bytes, str]] = {}
        self._lock = threading.Lock()
        front = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 (http.server API)
                front._get(self)

            def log_message(self, *args) -> None:
                pass

        self.server = ThreadingHTTPServer((bind, port), Handler)
        self.server.daemon_threads = True
        self.port = self.server.server_address[1]
        self._thread = threading.Thread(target=self.server.serve_forever, name="viewer-web", daemon=True)
        self._thread.start()

    def url(self, host: str = "127.0.0.1") -> str:
        """The viewer page, connected to this host's data server."""
        return f"http://{host}:{self.port}/?" + viewer_query(f"rerun+http://{host}:{self.grpc_port}/proxy")

    def _upstream(self, path: str) -> tuple[bytes, str]:
        with self._lock:
            hit = self._cache.get(path)
        if hit is not None:
            return hit
        with urllib.request.urlopen(f"http://127.0.0.1:{self.upstream_port}{path}", timeout=30) as r:
            body, ctype = r.read(), r.headers.get("Content-Type", "application/octet-stream")
        if path in ("/", "/index.html"):
            body = patch_index(body.decode()).encode()
        with self._lock:
            self._cache[path] = (body, ctype)
        return body, ctype

    def _get(self, req: BaseHTTPRequestHandler) -> None:
        parts = urllib.parse.urlsplit(req.path)
        path = parts.path or "/"
        if path in ("/", "/index.html") and "url" not in urllib.parse.parse_qs(parts.query):
            host = (req.headers.get("Host") or "127.0.0.1").rsplit(":", 1)[0]
            req.send_response(302)
            req.send_header("Location", "/?" + viewer_query(f"rerun+http://{host}:{self.grpc_port}/proxy"))
            req.end_headers()
            return
        try:
            body, ctype = self._upstream(path)
        except Exception as exc:  # missing asset (404) or upstream not up yet
            code = getattr(exc, "code", 502)
            req.send_response(code if isinstance(code, int) else 502)
            req.end_headers()
            return
        req.send_response(200)
        req.send_header("Content-Type", ctype)
        req.send_header("Content-Length", str(len(body)))
        req.send_header("Cache-Control", "no-cache")
        req.end_headers()
        try:
            req.wfile.write(body)
        except (BrokenPipeError, ConnectionResetError):
            pass

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()
