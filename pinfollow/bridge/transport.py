"""What a transport is: its two ends, as serve and the device use them, and its class.

A transport carries the messages of :mod:`pinfollow.bridge.protocol`; how they travel
(datagrams, LSL samples) is its own business. Serve's end receives HELLO, MEASUREMENT
and BYE messages (or the :class:`~pinfollow.bridge.protocol.PacketError` of something
that was not one) with the peer they came from, and answers that peer; the device's end
sends and receives the other way.

A transport is one :class:`Transport` subclass in one module of
:mod:`pinfollow.bridge.transports` that sets its own ``name``: :func:`transports` finds
it (as the agents' registry finds a follower type), and ``pinfollow serve`` and
``pinfollow device`` take ``--transport NAME`` and the options it declares
(CONTRIBUTING.md, "A new transport").
"""

from __future__ import annotations

import importlib
import pkgutil
from abc import ABC, abstractmethod
from collections.abc import Hashable, Mapping
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from ..errors import PacketError, PinfollowError, suggest
from .protocol import Layout, Message

#: Who sent a message: a UDP (host, port), or an LSL stream's uid.
Peer = Hashable
#: What serve's end receives: a message or the error of a bad packet, and its sender.
Incoming = tuple[Message | PacketError, Peer]


class ServeEnd(Protocol):
    """Serve's end of a transport."""

    @property
    def where(self) -> str:
        """Where devices reach it (``127.0.0.1:47800``, ``LSL streams …``)."""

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

    @property
    def where(self) -> str:
        """Where it reaches serve."""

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


@dataclass(frozen=True)
class Option:
    """A command-line option a transport declares (``--bind HOST:PORT``).

    Attributes:
        flag: The option (``--bind``).
        metavar: Its value's name in ``--help`` (``HOST:PORT``).
        help: One line for ``--help``.
        side: ``"serve"``, ``"device"`` or ``"both"``: the commands that take it.
        default: Its value when not given (``None``: the transport decides).
    """

    flag: str
    metavar: str
    help: str
    side: str = "both"
    default: str | None = None

    @property
    def dest(self) -> str:
        """Its key in the options a transport's ends are made from (``bind``)."""
        return self.flag.lstrip("-").replace("-", "_")


#: The values of a transport's options by :attr:`Option.dest` (a default when not given).
Options = Mapping[str, str | None]


class Transport(ABC):
    """A way for measurements and commands to travel between serve and a device.

    A subclass in a module of :mod:`pinfollow.bridge.transports` that sets ``name`` is a
    transport of ``--transport NAME``.
    """

    #: ``--transport NAME``.
    name: ClassVar[str] = ""
    #: One line for the docs and ``--help``.
    summary: ClassVar[str] = ""
    #: Its command-line options (their values reach :meth:`serve_end` and :meth:`device_end`).
    options: ClassVar[tuple[Option, ...]] = ()

    @classmethod
    @abstractmethod
    def serve_end(cls, options: Options, layout: Layout) -> ServeEnd:
        """Serve's end for ``layout``.

        Raises:
            PinfollowError: An option it cannot use (named), or the end cannot be opened.
        """

    @classmethod
    @abstractmethod
    def device_end(cls, options: Options, layout: Layout, rate_hz: float, qdot: bool) -> DeviceEnd:
        """The device's end for ``layout`` at ``rate_hz`` [Hz] (``qdot``: measurements carry q̇).

        Raises:
            PinfollowError: An option it cannot use (named), or the end cannot be opened.
        """

    @classmethod
    def listening(cls, end: ServeEnd) -> str:
        """Where serve listens, for its first line (``udp 127.0.0.1:47800``)."""
        return f"{cls.name} {end.where}"


#: The package whose modules hold the transports.
PACKAGE = "pinfollow.bridge.transports"
_found: dict[str, type[Transport]] | None = None


def transports() -> dict[str, type[Transport]]:
    """Every transport by name: the :class:`Transport` subclasses the modules of :data:`PACKAGE` define.

    Raises:
        PinfollowError: Two classes declare the same name.
    """
    global _found
    if _found is None:
        found: dict[str, type[Transport]] = {}
        package = importlib.import_module(PACKAGE)
        for info in pkgutil.iter_modules(package.__path__):
            module = importlib.import_module(f"{PACKAGE}.{info.name}")
            for obj in vars(module).values():
                if (
                    isinstance(obj, type)
                    and issubclass(obj, Transport)
                    and obj.__module__ == module.__name__
                    and obj.__dict__.get("name")
                ):
                    if obj.name in found:
                        raise PinfollowError(
                            f"transport {obj.name!r} is declared twice: by "
                            f"{found[obj.name].__module__} and {module.__name__}"
                        )
                    found[obj.name] = obj
        _found = dict(sorted(found.items()))
    return _found


def transport(name: str) -> type[Transport]:
    """The transport named ``name``.

    Raises:
        PinfollowError: No transport has that name (the names, and the closest one).
    """
    known = transports()
    if name not in known:
        raise PinfollowError(
            f"--transport: expected one of {', '.join(known)}, got {name!r}.{suggest(name, known)}"
        )
    return known[name]
