"""The participant's and the operator's pages, served over HTTP with server-sent events.

``/`` is the participant's page (``web/participant.html``): a full-screen canvas that draws
the chain, the hand and the target, or a rest screen with a countdown. ``/operator`` is
the operator's page (``web/operator.html``): the session's status and its buttons. The
pages receive the session as server-sent events (``/events``, ``/operator/events``) and
send back what they measure (``POST /report``) and the operator's commands (``POST
/command``).

**No queue anywhere.** The loop puts its newest state in a one-slot mailbox
(:meth:`Display.publish_state`); each page's connection has a thread that sends the
newest state whenever it is newer than the one it sent last, so a slow page skips states
instead of falling behind, and the loop never waits for a page. The page keeps only the
newest state it received and draws it at the display's refresh rate
(``requestAnimationFrame``).

Server-sent events and not WebSocket: the session flows one way at the loop's rate, the
pages' few messages back are plain POSTs, the browser reconnects an event stream by
itself (a tab closed and opened again, a reload), and the standard library serves it
(``http.server``), so the study needs no web framework.
"""

from __future__ import annotations

import errno
import json
import socket
import threading
import time
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any
from urllib.parse import urlsplit

from ..errors import PinfollowError

#: The participant's page's default port (``--display 127.0.0.1:8765``).
DEFAULT_PORT = 8765
DEFAULT_HOST = "127.0.0.1"
#: Largest body of a POST the pages send [bytes].
MAX_BODY = 64 * 1024
#: A page's event stream sends a comment after this much silence [s] (keeps it open).
KEEPALIVE_S = 2.0


class Mailbox:
    """The newest value of a stream, and a sequence number that grows with each new one."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self.value: bytes | None = None
        self.seq = 0

    def put(self, value: bytes) -> None:
        """Replace the value (never blocks for long: no reader holds the lock while sending)."""
        with self._cond:
            self.value = value
            self.seq += 1
            self._cond.notify_all()

    def wait_newer(self, seen: int, timeout: float) -> tuple[int, bytes | None]:
        """The value once its sequence number is above ``seen`` (or after ``timeout`` [s])."""
        with self._cond:
            if self.seq <= seen:
                self._cond.wait(timeout)
            return self.seq, (self.value if self.seq > seen else None)


def parse_display(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (or ``PORT``) of ``--display``.

    Raises:
        PinfollowError: Not an address with a port in 0…65535.
    """
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = DEFAULT_HOST, text
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not 0 <= number <= 65535 or not host:
        raise PinfollowError(
            f"--display expects HOST:PORT (e.g. {DEFAULT_HOST}:{DEFAULT_PORT}; port 0: a free "
            f"one), got {text!r}"
        )
    return host, number


def page_text(name: str) -> bytes:
    """The bytes of one of the study's web files (``participant.html``, ``operator.html``)."""
    return (resources.files("pinfollow.study") / "web" / name).read_bytes()


class Display:
    """The HTTP server of the two pages.

    Args:
        host: Address to bind (``127.0.0.1`` unless told otherwise).
        port: Port (0: a free one).
        on_report: Called with each report (a dict) the participant's page posts.
        on_command: Called with each operator action (``start``, ``pause``, ``resume``,
            ``repeat``, ``abort``); returns an error text or ``None``.

    Raises:
        PinfollowError: The port is in use or the address cannot be bound.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        on_report: Callable[[dict[str, Any]], None] | None = None,
        on_command: Callable[[str], str | None] | None = None,
    ):
        self.state = Mailbox()
        self.status = Mailbox()
        self.scene: bytes = b"{}"
        self.on_report = on_report
        self.on_command = on_command
        self.stopping = threading.Event()
        self.pages_connected = 0
        self.page_connections = 0
        self.operator_connections = 0
        self._lock = threading.Lock()
        self._pages = {name: page_text(name) for name in ("participant.html", "operator.html")}
        handler = _handler_class(self)
        try:
            self.server = _Server((host, port), handler)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise PinfollowError(
                    f"--display {host}:{port}: the port is in use (another study, or another "
                    f"program); choose another port, or port 0 for a free one"
                ) from None
            raise PinfollowError(f"--display {host}:{port}: cannot listen there ({exc})") from None
        address = self.server.server_address
        self.host: str = str(address[0])
        self.port: int = int(address[1])
        self._thread = threading.Thread(
            target=self.server.serve_forever, kwargs={"poll_interval": 0.1},
            name="study-display", daemon=True,
        )  # fmt: skip
        self._thread.start()

    @property
    def url(self) -> str:
        """The participant's page."""
        return f"http://{self.host}:{self.port}/"

    @property
    def operator_url(self) -> str:
        """The operator's page."""
        return f"http://{self.host}:{self.port}/operator"

    def set_scene(self, scene: dict[str, Any]) -> None:
        """What the participant's page needs to draw (sent first on every connection)."""
        self.scene = json.dumps(scene, allow_nan=False).encode()

    def publish_state(self, state: dict[str, Any]) -> None:
        """The newest state of the participant's page (replaces the one before)."""
        self.state.put(json.dumps(state, allow_nan=False).encode())

    def publish_status(self, status: dict[str, Any]) -> None:
        """The newest status of the operator's page."""
        self.status.put(json.dumps(status, allow_nan=False, default=str).encode())

    def close(self) -> None:
        """Stop serving; the pages' event streams end (a page then tries to reconnect)."""
        self.stopping.set()
        for box in (self.state, self.status):
            with box._cond:
                box._cond.notify_all()
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(timeout=2.0)

    def _connected(self, delta: int) -> None:
        with self._lock:
            self.pages_connected += delta
            if delta > 0:
                self.page_connections += 1


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = False  # a second study on the same port must fail, not share it


def _handler_class(display: Display) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "pinfollow-study"

        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
            pass  # the pages poll and stream: no log line per request

        # -- helpers --------------------------------------------------------------
        def _send(self, code: int, body: bytes, kind: str = "application/json") -> None:
            self.send_response(code)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _same_origin(self) -> bool:
            """A POST from one of our pages (or a program), not from another site's page."""
            origin = self.headers.get("Origin")
            if origin is None:
                return True
            parts = urlsplit(origin)
            return parts.port == display.port and parts.hostname in (
                display.host, "127.0.0.1", "localhost",
            )  # fmt: skip

        def _body(self) -> dict[str, Any] | None:
            try:
                n = int(self.headers.get("Content-Length", "0"))
            except ValueError:
                return None
            if not 0 < n <= MAX_BODY:
                return None
            try:
                value = json.loads(self.rfile.read(n))
            except (ValueError, UnicodeDecodeError):
                return None
            return value if isinstance(value, dict) else None

        def _stream(self, box: Mailbox, first: bytes | None, participant: bool) -> None:
            self.send_response(200)
            self.send_header("Content-Type", "text/event-stream")
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            if participant:
                display._connected(+1)
            else:
                with display._lock:
                    display.operator_connections += 1
            try:
                if first is not None:
                    self.wfile.write(b"event: scene\ndata: " + first + b"\n\n")
                    self.wfile.flush()
                seen, last = 0, time.monotonic()
                event = b"event: state\ndata: " if participant else b"event: status\ndata: "
                while not display.stopping.is_set():
                    seq, value = box.wait_newer(seen, KEEPALIVE_S)
                    if value is not None:
                        seen = seq
                        self.wfile.write(event + value + b"\n\n")
                        self.wfile.flush()
                        last = time.monotonic()
                    elif time.monotonic() - last >= KEEPALIVE_S:
                        self.wfile.write(b": keep-alive\n\n")
                        self.wfile.flush()
                        last = time.monotonic()
            except (BrokenPipeError, ConnectionResetError, OSError):
                pass  # the page went away (a closed tab); it reconnects when it comes back
            finally:
                if participant:
                    display._connected(-1)

        # -- routes ---------------------------------------------------------------
        def do_GET(self) -> None:  # noqa: N802 (http.server's name)
            path = urlsplit(self.path).path
            if path in ("/", "/index.html"):
                self._send(200, display._pages["participant.html"], "text/html; charset=utf-8")
            elif path == "/operator":
                self._send(200, display._pages["operator.html"], "text/html; charset=utf-8")
            elif path == "/events":
                self._stream(display.state, display.scene, participant=True)
            elif path == "/operator/events":
                self._stream(display.status, None, participant=False)
            elif path == "/clock":
                self._send(200, json.dumps({"t": time.time()}).encode())
            else:
                self._send(404, b'{"error": "not found"}')

        def do_POST(self) -> None:  # noqa: N802
            path = urlsplit(self.path).path
            if not self._same_origin():
                self._send(403, b'{"error": "cross-origin request refused"}')
                return
            body = self._body()
            if body is None:
                self._send(400, b'{"error": "expected a JSON object of at most 64 kB"}')
                return
            if path == "/report":
                if display.on_report is not None:
                    display.on_report(body)
                self._send(200, b"{}")
            elif path == "/command":
                action = body.get("action")
                if not isinstance(action, str) or display.on_command is None:
                    self._send(400, b'{"error": "expected {\\"action\\": NAME}"}')
                    return
                problem = display.on_command(action)
                if problem:
                    self._send(409, json.dumps({"error": problem}).encode())
                else:
                    self._send(200, b"{}")
            else:
                self._send(404, b'{"error": "not found"}')

    return Handler
