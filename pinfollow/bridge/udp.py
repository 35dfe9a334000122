"""UDP transport (standard library): datagrams of :mod:`pinfollow.bridge.protocol`.

Both ends speak to the other through the same small interface as the LSL transport
(:mod:`pinfollow.bridge.transport`): the serve end binds an address and answers whoever
sent a datagram; the device end sends to serve's address and reads its answers. Every
received datagram is decoded and validated here; a datagram that is not a valid message
comes back as a :class:`~pinfollow.bridge.protocol.PacketError`, never raised.

Serve's end keeps the live session's device apart from everyone else (on Linux): a second
socket on serve's port, ``connect()``-ed to the device, to which the kernel delivers the
device's datagrams and nobody else's. :meth:`UdpServe.receive` reads that socket first,
and the shared one at most :data:`SHARED_BUDGET` datagrams per :data:`BUDGET_WINDOW`
while a session is live: a flood from another local process waits in (and overflows) the
shared socket's bounded buffer, where the kernel drops it, instead of standing in the
queue before the device's measurements.
"""

from __future__ import annotations

import select
import socket
import sys
import time
from typing import cast

import numpy as np

from ..errors import PinfollowError
from . import protocol as p
from .transport import Incoming, Peer

#: A UDP address as the socket module gives it: (host, port) or IPv6's 4-tuple.
Address = tuple[str, int] | tuple[str, int, int, int]
#: Receive buffer asked of the kernel [bytes]: a burst of datagrams waits there, bounded.
RECV_BUFFER = 1 << 20
#: Datagrams of the shared socket read per :data:`BUDGET_WINDOW` while a session is live.
SHARED_BUDGET = 20
#: [s]
BUDGET_WINDOW = 0.01
#: Whether the kernel gives a connected socket sharing a port (``SO_REUSEPORT``) the
#: datagrams of its peer: Linux does; elsewhere the shared socket carries everything.
SESSION_SOCKET = sys.platform.startswith("linux") and hasattr(socket, "SO_REUSEPORT")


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
            if SESSION_SOCKET:
                # the port must be free: a socket without SO_REUSEPORT binds it first, so
                # that a second serve on this port is refused, never given a share of it
                probe = _socket(host)
                try:
                    probe.bind((host, port))
                    port = probe.getsockname()[1]
                    self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
                finally:
                    probe.close()
            self._sock.bind((host, port))
        except OSError as exc:
            self._sock.close()
            raise PinfollowError(f"cannot bind UDP {host}:{port}: {exc.strerror or exc}") from None
        self.address = self._sock.getsockname()[:2]
        self._host = host
        self._session: socket.socket | None = None
        self._peer: Peer | None = None
        self._budget = SHARED_BUDGET
        self._window_end = 0.0
        self._backlog: list[tuple[bytes, Peer]] = []

    @property
    def where(self) -> str:
        """Where devices connect, as ``HOST:PORT``."""
        return f"{self.address[0]}:{self.address[1]}"

    def prefer(self, peer: Peer | None) -> None:
        """Give ``peer``'s datagrams a socket of their own (``None``: back to the shared one)."""
        if peer == self._peer:
            return
        if self._session is not None:  # what it holds still comes, before anything newer
            while True:
                try:
                    self._backlog.append((self._session.recv(p.MAX_PACKET + 1), self._peer))
                except OSError:
                    break
            self._session.close()
            self._session = None
        self._peer = peer
        if peer is None or not SESSION_SOCKET:
            return
        sock = _socket(self._host)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            sock.bind(self.address)
            sock.connect(cast(Address, peer))
        except OSError:  # the shared socket carries the session then
            sock.close()
            return
        sock.setblocking(False)
        self._session = sock

    def receive(self, timeout: float) -> Incoming | None:
        """The next datagram, decoded (or its :class:`PacketError`), or ``None`` after ``timeout`` [s].

        The live session's socket first; the shared one within its budget (module docstring).
        """
        if self._backlog:
            return self._decoded(*self._backlog.pop(0))
        session = self._session
        if session is None:
            got = _receive(self._sock, timeout)
            return None if got is None else self._decoded(*got)
        until = time.perf_counter() + max(timeout, 0.0)
        while True:
            try:
                return self._decoded(session.recv(p.MAX_PACKET + 1), self._peer)
            except (BlockingIOError, ConnectionRefusedError):
                pass
            now = time.perf_counter()
            if now >= self._window_end:
                self._window_end, self._budget = now + BUDGET_WINDOW, SHARED_BUDGET
            if self._budget > 0:
                got = _receive(self._sock, 0.0)
                if got is not None:
                    self._budget -= 1
                    return self._decoded(*got)
            if now >= until:
                return None
            wait = min(until, self._window_end) - now
            socks = [session, self._sock] if self._budget > 0 else [session]
            select.select(socks, [], [], max(wait, 0.0))

    def _decoded(self, data: bytes, peer: Peer) -> Incoming:
        try:
            return p.decode(data, self.layout), peer
        except p.PacketError as exc:
            return exc, peer

    def _send(self, data: bytes, peer: Peer) -> None:
        try:
            if self._session is not None and peer == self._peer:
                self._session.send(data)
            else:
                self._sock.sendto(data, cast(Address, peer))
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
        """Close the sockets."""
        self.prefer(None)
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
