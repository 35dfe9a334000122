"""The two ends of a transport, as serve and the device use them (UDP and LSL alike).

A transport carries the messages of :mod:`pinfollow.bridge.protocol`; how they travel
(datagrams, LSL samples) is its own business. Serve's end receives HELLO, MEASUREMENT
and BYE messages (or the :class:`~pinfollow.bridge.protocol.PacketError` of something
that was not one) with the peer they came from, and answers that peer; the device's end
sends and receives the other way.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from ..errors import PacketError
from .protocol import Message

#: Who sent a message: a UDP (host, port), or an LSL stream's uid.
Peer = Any
#: What serve's end receives: a message or the error of a bad packet, and its sender.
Incoming = tuple[Message | PacketError, Peer]


class ServeEnd(Protocol):
    """Serve's end of a transport."""

    where: str

    def receive(self, timeout: float) -> Incoming | None:
        """The next message, or ``None`` after ``timeout`` [s]."""

    def prefer(self, peer: Peer | None) -> None:
        """Read ``peer``'s messages first (the live session's device); ``None``: nobody's."""

    def welcome(
        self, peer: Peer, session: int, stamp_ns: int, rate_hz: float, watchdog_s: float
    ) -> None:
        """Accept a session."""

    def reject(
        self, peer: Peer, session: int, seq: int, stamp_ns: int, reason: int, text: str
    ) -> None:
        """Refuse a HELLO or a measurement."""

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
        """Answer a measurement."""

    def bye(self, peer: Peer, session: int, seq: int, stamp_ns: int) -> None:
        """End a session."""

    def close(self) -> None:
        """Release the transport."""


class DeviceEnd(Protocol):
    """The device's end of a transport."""

    where: str

    def hello(self, session: int, stamp_ns: int, rate_hz: float, qdot: bool) -> None:
        """Ask for a session."""

    def measurement(
        self, session: int, seq: int, stamp_ns: int, q: np.ndarray, qdot: np.ndarray | None
    ) -> None:
        """Send one tick's measurement."""

    def receive(self, timeout: float) -> Message | PacketError | None:
        """The next message from serve, or ``None`` after ``timeout`` [s]."""

    def bye(self, session: int, seq: int, stamp_ns: int) -> None:
        """End the session."""

    def close(self) -> None:
        """Release the transport."""
