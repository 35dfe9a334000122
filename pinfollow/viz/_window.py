"""A meshcat window connected to our server, whose commands cannot hang forever."""

from __future__ import annotations

from typing import Any

import umsgpack
import zmq
from meshcat.visualizer import ViewerWindow

from ..errors import ViewerError


class ServerWindow(ViewerWindow):
    """meshcat's ``ViewerWindow`` on a known server, with timeouts and without prints.

    ``wait()`` (blocks until a browser connects) and image capture (blocks until a browser
    answers) are refused: the viewer must never stall a headless run.
    """

    def __init__(self, zmq_url: str, web_url: str, timeout_ms: int) -> None:
        self.server_proc = None
        self.zmq_url = zmq_url
        self.web_url = web_url
        self.timeout_ms = timeout_ms
        self.zmq_socket: zmq.Socket | None = None
        self.connect_zmq()

    def connect_zmq(self) -> None:  # noqa: D102
        sock = self.context.socket(zmq.REQ)
        sock.setsockopt(zmq.RCVTIMEO, self.timeout_ms)
        sock.setsockopt(zmq.SNDTIMEO, self.timeout_ms)
        sock.setsockopt(zmq.LINGER, 0)
        sock.connect(self.zmq_url)
        self.zmq_socket = sock

    def _request(self, frames: list[bytes]) -> bytes:
        if self.zmq_socket is None:
            raise ViewerError("the viewer connection is closed")
        try:
            self.zmq_socket.send_multipart(frames)
            return self.zmq_socket.recv()
        except zmq.Again as exc:
            self.close()
            raise ViewerError(
                f"the viewer server at {self.zmq_url} did not answer within "
                f"{self.timeout_ms / 1000:.0f} s"
            ) from exc

    def send(self, command: Any) -> None:  # noqa: D102
        data = command.lower()
        self._request([data["type"].encode(), data["path"].encode(), umsgpack.packb(data)])

    def get_scene(self) -> str:  # noqa: D102
        return self._request([b"get_scene"]).decode("utf-8")

    def request_web_url(self) -> str:  # noqa: D102
        return self.web_url

    def wait(self) -> str:  # noqa: D102
        raise ViewerError("waiting for a browser is not supported: it could block forever")

    def get_image(self, *args: Any, **kwargs: Any) -> Any:  # noqa: D102
        raise ViewerError("image capture is not supported: it blocks until a browser answers")

    def close(self) -> None:
        """Close the connection."""
        if self.zmq_socket is not None:
            self.zmq_socket.close(linger=0)
            self.zmq_socket = None
