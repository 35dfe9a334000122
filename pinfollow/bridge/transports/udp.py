"""``--transport udp`` (the default): datagrams of the wire format, standard library only."""

from __future__ import annotations

from ...errors import PinfollowError
from ..defaults import DEFAULT_PORT
from ..protocol import Layout
from ..transport import DeviceEnd, Option, Options, ServeEnd, Transport
from ..udp import UdpDevice, UdpServe, parse_address


class UdpTransport(Transport):
    """UDP datagrams (:mod:`pinfollow.bridge.udp`); serve listens on 127.0.0.1 unless told."""

    name = "udp"
    summary = "UDP datagrams of the wire format (the default)"
    options = (
        Option(
            "--bind",
            "HOST:PORT",
            f"UDP address to listen on (default 127.0.0.1:{DEFAULT_PORT}; port 0: a free one)",
            side="serve",
        ),
        Option(
            "--connect",
            "HOST:PORT",
            f"serve's UDP address (default 127.0.0.1:{DEFAULT_PORT})",
            side="device",
        ),
    )

    @classmethod
    def serve_end(cls, options: Options, layout: Layout) -> ServeEnd:
        """A :class:`~pinfollow.bridge.udp.UdpServe` bound to ``--bind``."""
        host, port = parse_address(options.get("bind") or f"127.0.0.1:{DEFAULT_PORT}", "--bind")
        return UdpServe(host, port, layout)

    @classmethod
    def device_end(cls, options: Options, layout: Layout, rate_hz: float, qdot: bool) -> DeviceEnd:
        """A :class:`~pinfollow.bridge.udp.UdpDevice` sending to ``--connect``."""
        text = options.get("connect") or f"127.0.0.1:{DEFAULT_PORT}"
        host, port = parse_address(text, "--connect")
        if port == 0:
            raise PinfollowError("--connect: expected serve's port, got 0")
        return UdpDevice(host, port, layout)
