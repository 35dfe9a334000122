"""The MeshCat server, run as a child process we own from start to stop.

meshcat 0.3.2's launcher pipes the server's output and never reads it (the server stalls
once the pipe is full) and its web server listens on every interface. :class:`ViewerServer`
starts :mod:`pinfollow.viz._serve` instead: output goes to a log file, both sockets are
bound to 127.0.0.1 on free ports, and the process is stopped when the context exits, at
interpreter exit, on SIGTERM/SIGHUP, and by itself when its parent dies.

The log and the ready file live in a temporary folder ``pinfollow-viewer-<pid>-<random>``
(``<pid>``: the owner's process; ``<random>``: :mod:`tempfile`'s suffix). It is removed
when the server is closed; when the owner is killed outright (SIGKILL) the server
removes it as it exits, and when both were killed, the next :meth:`ViewerServer.start`
removes folders of owners and servers that are gone (:func:`sweep_stale_folders`).
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import weakref
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

from ..errors import ViewerError
from ..files.pids import pid_alive
from ._deps import require_meshcat

#: Seconds to wait for the server to report its URLs.
STARTUP_TIMEOUT = 30.0
#: Milliseconds a viewer command may take before the server counts as gone.
COMMAND_TIMEOUT_MS = 10_000

#: Name prefix of the servers' temporary folders (followed by the owner's pid).
FOLDER_PREFIX = "pinfollow-viewer-"

_RUNNING: weakref.WeakSet[ViewerServer] = weakref.WeakSet()
_HANDLERS_INSTALLED = False


def _close_all() -> None:
    for server in list(_RUNNING):
        server.close()


def _exit_on_signal(signum: int, frame: FrameType | None) -> None:
    # Unwind like Ctrl-C does, so context managers and atexit stop the servers.
    raise SystemExit(128 + signum)


def _install_signal_handlers() -> None:
    global _HANDLERS_INSTALLED
    if _HANDLERS_INSTALLED or threading.current_thread() is not threading.main_thread():
        return
    for name in ("SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is not None and signal.getsignal(sig) is signal.SIG_DFL:
            signal.signal(sig, _exit_on_signal)
    atexit.register(_close_all)
    _HANDLERS_INSTALLED = True


def sweep_stale_folders(root: str | os.PathLike[str] | None = None) -> list[Path]:
    """Remove viewer folders whose owner and server processes are both gone.

    Only this user's folders named ``pinfollow-viewer-<pid>-<random>`` are considered; the
    server's pid is read from the folder's ready file (a folder without one is removed
    once its owner is gone).

    Args:
        root: The folder holding them (default: the system's temporary folder).

    Returns:
        The folders removed.
    """
    base = Path(root) if root is not None else Path(tempfile.gettempdir())
    removed: list[Path] = []
    try:
        entries = list(base.iterdir())
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith(FOLDER_PREFIX) or entry.is_symlink():
            continue
        owner, _, _ = entry.name[len(FOLDER_PREFIX) :].partition("-")
        try:
            mine = entry.is_dir() and entry.stat().st_uid == os.getuid()
        except OSError:
            continue
        if not (mine and owner.isdigit()) or pid_alive(int(owner)):
            continue
        server = None
        try:
            server = int(json.loads((entry / "ready.json").read_text()).get("pid"))
        except (OSError, ValueError, TypeError, AttributeError):
            pass
        if server is not None and pid_alive(server):
            continue
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    return removed


class ViewerServer:
    """A MeshCat ZMQ/WebSocket server on 127.0.0.1, as a context manager.

    Example:
        >>> with ViewerServer() as server:          # doctest: +SKIP
        ...     vis = server.visualizer()
        ...     print(server.web_url)

    Attributes:
        zmq_url: Where viewer commands are sent (``tcp://127.0.0.1:PORT``).
        web_url: The page to open in a browser (``http://127.0.0.1:PORT/static/``).
        log_path: The server's log file (stdout and stderr); removed on close.
    """

    def __init__(self, *, startup_timeout: float = STARTUP_TIMEOUT) -> None:
        self.startup_timeout = startup_timeout
        self.zmq_url: str = ""
        self.web_url: str = ""
        self.log_path: Path | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self._tmpdir: Path | None = None
        self._windows: list[Any] = []

    @property
    def pid(self) -> int | None:
        """Process id of the server, or ``None`` when not started."""
        return self._proc.pid if self._proc is not None else None

    @property
    def running(self) -> bool:
        """Whether the server process is alive."""
        return self._proc is not None and self._proc.poll() is None

    def start(self) -> ViewerServer:
        """Start the server and wait until it listens.

        Raises:
            ViewerUnavailableError: meshcat is not installed.
            ViewerError: The server exited or did not report its URLs in time.
        """
        if self._proc is not None:
            return self
        require_meshcat()
        _install_signal_handlers()
        sweep_stale_folders()
        self._tmpdir = Path(tempfile.mkdtemp(prefix=f"{FOLDER_PREFIX}{os.getpid()}-"))
        ready = self._tmpdir / "ready.json"
        self.log_path = self._tmpdir / "server.log"
        env = dict(os.environ)
        # The child must import this very package, also from a source checkout.
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        with self.log_path.open("wb") as log:
            self._proc = subprocess.Popen(
                [
                    sys.executable,
                    "-u",
                    "-m",
                    "pinfollow.viz._serve",
                    "--ready",
                    str(ready),
                    "--parent",
                    str(os.getpid()),
                    "--folder",
                    str(self._tmpdir),
                ],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                close_fds=True,
            )
        _RUNNING.add(self)
        try:
            info = self._wait_ready(ready)
        except BaseException:
            self.close()
            raise
        self.zmq_url, self.web_url = info["zmq_url"], info["web_url"]
        return self

    def _wait_ready(self, ready: Path) -> dict[str, str]:
        assert self._proc is not None
        deadline = time.monotonic() + self.startup_timeout
        while time.monotonic() < deadline:
            if ready.is_file():
                return json.loads(ready.read_text())
            if self._proc.poll() is not None:
                raise ViewerError(
                    f"the viewer server exited with status {self._proc.returncode}: "
                    f"{self._log_tail()}"
                )
            time.sleep(0.02)
        raise ViewerError(
            f"the viewer server did not start within {self.startup_timeout:.0f} s: "
            f"{self._log_tail()}"
        )

    def _log_tail(self, n: int = 5) -> str:
        if self.log_path is None or not self.log_path.is_file():
            return "(no log)"
        lines = self.log_path.read_text(errors="replace").strip().splitlines()
        return " | ".join(lines[-n:]) or "(empty log)"

    def visualizer(self) -> Any:
        """A ``meshcat.Visualizer`` connected to this server (commands time out)."""
        if not self.running:
            raise ViewerError("the viewer server is not running")
        meshcat = require_meshcat()
        from ._window import ServerWindow

        window = ServerWindow(self.zmq_url, self.web_url, COMMAND_TIMEOUT_MS)
        self._windows.append(window)
        return meshcat.Visualizer(window=window)

    def close(self, timeout: float = 3.0) -> None:
        """Stop the server (SIGTERM, then SIGKILL after ``timeout`` s) and clean up."""
        for window in self._windows:
            window.close()
        self._windows.clear()
        proc, self._proc = self._proc, None
        if proc is not None:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        _RUNNING.discard(self)
        if self._tmpdir is not None:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
            self._tmpdir = None

    def __enter__(self) -> ViewerServer:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __del__(self) -> None:
        proc = getattr(self, "_proc", None)
        if proc is not None and proc.poll() is None:
            proc.kill()
