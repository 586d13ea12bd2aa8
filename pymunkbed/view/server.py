"""The live view's HTTP server (the standard library's ``http.server``).

It binds to 127.0.0.1 only, answers only requests whose Host header names the
loopback at its own port (a page on another site that rebinds its DNS name to
127.0.0.1 is refused), and serves nothing but:

- ``/``, ``/view.js``, ``/view.css``: the page, from this package's ``static/``;
- ``/scenario``: the text of the one scenario file it was started on;
- ``/events``: the frames, as Server-Sent Events (``scene`` when the particles
  change, ``frame`` at the display rate);
- ``POST /control``: one control as JSON, ``{"action": …, "value": …}``, from the
  page's own origin only.
"""

from __future__ import annotations

import json
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources

from .live import LiveRun

LOOPBACK = "127.0.0.1"
#: The page's files: URL path → (file in static/, content type). Nothing else is read.
STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/view.js": ("view.js", "text/javascript; charset=utf-8"),
    "/view.css": ("view.css", "text/css; charset=utf-8"),
}
MAX_CONTROL_BYTES = 4096


class ViewServer(ThreadingHTTPServer):
    """A threading server on the loopback that knows its :class:`LiveRun`."""

    daemon_threads = True  # an open event stream never holds up the stop

    def __init__(self, live: LiveRun, port: int = 0):
        self.live = live
        super().__init__((LOOPBACK, port), _Handler)
        self.port = self.server_address[1]
        self.allowed_hosts = {f"{LOOPBACK}:{self.port}", f"localhost:{self.port}"}
        self.origins = {f"http://{h}" for h in self.allowed_hosts}

    @property
    def url(self) -> str:
        return f"http://{LOOPBACK}:{self.port}/"


class _Handler(BaseHTTPRequestHandler):
    server: ViewServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format, *args):  # noqa: A002 - the base class's name
        pass  # a request per control and frame stream: no log lines on the terminal

    def _refuse(self, status: HTTPStatus, why: str) -> None:
        body = (why + "\n").encode()
        self.send_response(status)
        self.send_header("Content-Type", "text/plain; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def _host_ok(self) -> bool:
        if self.headers.get("Host", "") in self.server.allowed_hosts:
            return True
        self._refuse(HTTPStatus.FORBIDDEN, "Host header is not this server's loopback address")
        return False

    def _send(self, body: bytes, content_type: str) -> None:
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self):  # noqa: N802 - http.server's name
        if not self._host_ok():
            return
        path = self.path.split("?", 1)[0]
        if path in STATIC:
            name, kind = STATIC[path]
            self._send(resources.files(__package__).joinpath("static", name).read_bytes(), kind)
        elif path == "/scenario":
            try:
                text = self.server.live.path.read_bytes()
            except OSError as err:
                text = f"# cannot read {self.server.live.path}: {err.strerror}\n".encode()
            self._send(text, "text/plain; charset=utf-8")
        elif path == "/events":
            self._events()
        else:
            self._refuse(HTTPStatus.NOT_FOUND, "not found")

    def do_POST(self):  # noqa: N802
        if not self._host_ok():
            return
        if self.path != "/control":
            return self._refuse(HTTPStatus.NOT_FOUND, "not found")
        origin = self.headers.get("Origin")
        if origin is not None and origin not in self.server.origins:
            return self._refuse(HTTPStatus.FORBIDDEN, "control from another origin")
        # JSON only: a form on another site cannot send it without a preflight, which is not answered.
        if self.headers.get("Content-Type", "").split(";")[0].strip() != "application/json":
            return self._refuse(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, "send the control as application/json")
        try:
            length = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            length = -1
        if not 0 < length <= MAX_CONTROL_BYTES:
            return self._refuse(HTTPStatus.BAD_REQUEST, f"a control is 1 to {MAX_CONTROL_BYTES} bytes of JSON")
        try:
            msg = json.loads(self.rfile.read(length))
            self.server.live.command(str(msg["action"]), msg.get("value"))
        except (ValueError, KeyError, TypeError) as err:
            return self._refuse(HTTPStatus.BAD_REQUEST, f"bad control: {err}")
        self._send(b'{"ok": true}', "application/json")

    def _events(self) -> None:
        live = self.server.live
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.send_header("Connection", "close")
        self.end_headers()
        self.close_connection = True
        seen, scene = -1, None
        try:
            while not live.stopping:
                with live.changed:
                    live.changed.wait_for(lambda: live.seq != seen or live.stopping, timeout=1.0)
                    frame, info, seq = live.frame, live.scene_info, live.seq
                if live.stopping:
                    break
                if seq == seen or frame is None:
                    self.wfile.write(b": still here\n\n")  # finds a closed page
                else:
                    if info is not None and info["id"] != scene:
                        self.wfile.write(b"event: scene\ndata: " + json.dumps(info).encode() + b"\n\n")
                        scene = info["id"]
                    self.wfile.write(b"event: frame\ndata: " + json.dumps(frame).encode() + b"\n\n")
                    seen = seq
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            pass  # the page was closed


def serve(live: LiveRun, port: int = 0) -> tuple[ViewServer, threading.Thread]:
    """Start ``live`` stepping and its server on 127.0.0.1:``port`` (0: a free port),
    serving in a thread. Stop with :func:`shutdown`."""
    server = ViewServer(live, port)
    live.start()
    # A short poll: shutdown() waits for it (0.5 s by default), so Ctrl-C stops at once.
    thread = threading.Thread(
        target=server.serve_forever, kwargs={"poll_interval": 0.05}, name="pymunkbed-view-http", daemon=True
    )
    thread.start()
    return server, thread


def shutdown(server: ViewServer) -> None:
    """Stop the stepping, the event streams and the server, and free the port."""
    server.live.stop()
    server.shutdown()
    server.server_close()
