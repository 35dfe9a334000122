"""UDP transport (standard library): datagrams of :mod:`pinfollow.bridge.protocol`.

Both ends speak to the other through the same small interface as the LSL transport
(:mod:`pinfollow.bridge.transport`): the serve end binds an address and answers whoever
sent a datagram; the device end sends to serve's address and reads its answers. Every
received datagram is decoded and validated here; a datagram that is not a valid message
comes back as a :class:`~pinfollow.bridge.protocol.PacketError`, never raised.
"""

from __future__ import annotations

import socket

import numpy as np

from ..errors import PinfollowError
from . import protocol as p
from .transport import Incoming, Peer

#: Receive buffer asked of the kernel [bytes]: a burst of datagrams waits there, bounded.
RECV_BUFFER = 1 << 20


def parse_address(text: str, what: str, default_host: str = "127.0.0.1") -> tuple[str, int]:
    """``HOST:PORT`` (or ``:PORT``, ``PORT``) → (host, port).

    Raises:
        PinfollowError: Not an address with a port in 0…65535 (0: any free port, to bind).
    """
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = "", text
    host = host.strip("[]") or default_host
    try:
        port = int(port_text)
    except ValueError:
        raise PinfollowError(f"{what}: expected HOST:PORT, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise PinfollowError(f"{what}: port must be 0-65535, got {port}")
    return host, port


def _socket(host: str) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECV_BUFFER)
    return sock


def _receive(sock: socket.socket, timeout: float) -> tuple[bytes, Peer] | None:
    sock.settimeout(max(timeout, 0.0))
    try:
        data, addr = sock.recvfrom(p.MAX_PACKET + 1)  # one more: an oversized one shows
    except (TimeoutError, BlockingIOError):
        return None
    except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
        return None
    return data, addr


class UdpServe:
    """Serve's end: bound to ``host:port`` (127.0.0.1 unless told otherwise).

    Args:
        host: Address to bind.
        port: Port (0: a free one; see :attr:`address`).
        layout: The model's layout (sizes of measurements).

    Raises:
        PinfollowError: The address cannot be bound.
    """

    def __init__(self, host: str, port: int, layout: p.Layout):
        self.layout = layout
        self._sock = _socket(host)
        try:
            self._sock.bind((host, port))
        except OSError as exc:
            self._sock.close()
            raise PinfollowError(f"cannot bind UDP {host}:{port}: {exc.strerror or exc}") from None
        self.address = self._sock.getsockname()[:2]

    @property
    def where(self) -> str:
        """Where devices connect, as ``HOST:PORT``."""
        return f"{self.address[0]}:{self.address[1]}"

    def receive(self, timeout: float) -> Incoming | None:
        """The next datagram, decoded (or its :class:`PacketError`), or ``None`` after ``timeout`` [s]."""
        got = _receive(self._sock, timeout)
        if got is None:
            return None
        data, peer = got
        try:
            return p.decode(data, self.layout), peer
        except p.PacketError as exc:
            return exc, peer

    def _send(self, data: bytes, peer: Peer) -> None:
        try:
            self._sock.sendto(data, peer)
        except OSError:  # the device's port is gone or the buffer is full: it will time out
            pass

    def welcome(
        self, peer: Peer, session: int, stamp_ns: int, rate_hz: float, watchdog_s: float
    ) -> None:
        """Send a WELCOME."""
        self._send(p.encode_welcome(session, stamp_ns, self.layout, rate_hz, watchdog_s), peer)

    def reject(
        self, peer: Peer, session: int, seq: int, stamp_ns: int, reason: int, text: str
    ) -> None:
        """Send a REJECT."""
        self._send(p.encode_reject(session, seq, stamp_ns, reason, text), peer)

    def command(
        self,
        peer: Peer,
        session: int,
        seq: int,
        stamp_ns: int,
        flags: int,
        qdot_F: np.ndarray,
        q_F: np.ndarray,
        v_F: np.ndarray,
    ) -> None:
        """Send a COMMAND."""
        self._send(p.encode_command(session, seq, stamp_ns, flags, qdot_F, q_F, v_F), peer)

    def bye(self, peer: Peer, session: int, seq: int, stamp_ns: int) -> None:
        """Send a BYE."""
        self._send(p.encode_bye(session, seq, stamp_ns), peer)

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()


class UdpDevice:
    """The device's end: sends to serve at ``host:port`` from a free local port.

    Args:
        host: Serve's address.
        port: Serve's port.
        layout: The model's layout (sizes of commands).
    """

    def __init__(self, host: str, port: int, layout: p.Layout):
        self.layout = layout
        self.peer = (host, port)
        self._sock = _socket(host)
        try:
            self._sock.connect(self.peer)  # only serve's datagrams are received
        except OSError as exc:
            self._sock.close()
            raise PinfollowError(f"cannot reach UDP {host}:{port}: {exc.strerror or exc}") from None

    @property
    def where(self) -> str:
        """Serve's address, as ``HOST:PORT``."""
        return f"{self.peer[0]}:{self.peer[1]}"

    def _send(self, data: bytes) -> None:
        try:
            self._sock.send(data)
        except OSError:  # nobody listens yet (port unreachable): the tick goes unanswered
            pass

    def hello(self, session: int, stamp_ns: int, rate_hz: float, qdot: bool) -> None:
        """Send a HELLO."""
        self._send(p.encode_hello(session, stamp_ns, self.layout, rate_hz, qdot))

    def measurement(
        self, session: int, seq: int, stamp_ns: int, q: np.ndarray, qdot: np.ndarray | None
    ) -> None:
        """Send a MEASUREMENT."""
        self._send(p.encode_measurement(session, seq, stamp_ns, q, qdot))

    def receive(self, timeout: float) -> p.Message | p.PacketError | None:
        """The next datagram from serve, decoded, or ``None`` after ``timeout`` [s]."""
        got = _receive(self._sock, timeout)
        if got is None:
            return None
        try:
            return p.decode(got[0], self.layout)
        except p.PacketError as exc:
            return exc

    def bye(self, session: int, seq: int, stamp_ns: int) -> None:
        """Send a BYE."""
        self._send(p.encode_bye(session, seq, stamp_ns))

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()
