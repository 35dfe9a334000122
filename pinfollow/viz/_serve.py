"""Entry point of the viewer server process: meshcat's ZMQ/WebSocket bridge on loopback.

Run by :class:`pinfollow.viz.server.ViewerServer` as
``python -m pinfollow.viz._serve --ready FILE --parent PID [--folder DIR]``. Unlike
meshcat's own launcher it binds both the ZMQ socket and the HTTP server to 127.0.0.1 only,
on ports the operating system picks, reports its URLs through the ``--ready`` file (never
through a pipe), and exits on SIGTERM, SIGINT or when its parent process is gone — then
removing the parent's temporary ``--folder`` (its log and ready file), which the parent,
killed, could not remove itself.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
from pathlib import Path
from typing import Any

import tornado.httpserver
import tornado.ioloop
import tornado.netutil
import tornado.web
import zmq
from meshcat.servers import zmqserver

from ..files.atomic import write_text

HOST = "127.0.0.1"
#: How often the server checks that its parent process is still alive [ms].
PARENT_POLL_MS = 500


class LoopbackApplication(tornado.web.Application):
    """A tornado application whose ``listen`` binds 127.0.0.1 whatever it is asked."""

    bound_port: int | None = None

    def listen(  # noqa: D102
        self, port: int, address: str | None = None, **kwargs: Any
    ) -> tornado.httpserver.HTTPServer:
        sockets = tornado.netutil.bind_sockets(port, address=HOST)
        server = tornado.httpserver.HTTPServer(self, **kwargs)
        server.add_sockets(sockets)
        self.bound_port = int(sockets[0].getsockname()[1])
        return server


class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
    """meshcat's bridge with its web server on loopback and OS-chosen ports."""

    def __init__(self) -> None:
        super().__init__(zmq_url=f"tcp://{HOST}:*", host=HOST, port=0)
        self.zmq_url = self.zmq_socket.getsockopt(zmq.LAST_ENDPOINT).decode()
        self.fileserver_port = self.app.bound_port
        self.web_url = f"http://{HOST}:{self.fileserver_port}/static/"

    def make_app(self) -> LoopbackApplication:  # noqa: D102
        return LoopbackApplication(
            [
                (
                    r"/static/(.*)",
                    zmqserver.StaticFileHandlerNoCache,
                    {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML},
                ),
                (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
            ]
        )


def _write_ready(path: Path, info: dict[str, Any]) -> None:
    write_text(path, json.dumps(info))


def main(argv: list[str] | None = None) -> int:
    """Serve until told to stop; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ready", required=True, type=Path, help="file to write the URLs to")
    parser.add_argument("--parent", type=int, default=os.getppid(), help="exit when it dies")
    parser.add_argument(
        "--folder",
        type=Path,
        default=None,
        help="the parent's temporary folder, removed if it dies",
    )
    args = parser.parse_args(argv)
    orphaned = False

    bridge = LoopbackBridge()
    loop = tornado.ioloop.IOLoop.current()

    def stop(*_: object) -> None:
        loop.add_callback_from_signal(loop.stop)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)

    def check_parent() -> None:
        nonlocal orphaned
        if os.getppid() != args.parent:
            orphaned = True
            loop.stop()

    tornado.ioloop.PeriodicCallback(check_parent, PARENT_POLL_MS).start()
    _write_ready(
        args.ready, {"zmq_url": bridge.zmq_url, "web_url": bridge.web_url, "pid": os.getpid()}
    )
    print(f"zmq_url={bridge.zmq_url}\nweb_url={bridge.web_url}", flush=True)
    try:
        loop.start()
    finally:
        bridge.zmq_stream.close()
        bridge.zmq_socket.close(linger=0)
        if orphaned and args.folder is not None:
            shutil.rmtree(args.folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
