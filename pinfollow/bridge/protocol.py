"""The bridge's UDP wire format (docs/bridge.md): pack, unpack and validate datagrams.

Every datagram is a 32-byte little-endian header followed by a payload::

    offset size type  field
     0      4  char  magic "PFBR"
     4      1  u8    version (1)
     5      1  u8    message type (:class:`MessageType`)
     6      2  u16   flags (per type)
     8      4  u32   session id (chosen by the device in its HELLO)
    12      2  u16   payload size [bytes]
    14      2  u16   reserved (0)
    16      8  u64   sequence number
    24      8  i64   device timestamp [ns] (the device's own clock)

Payloads are fixed by the model's :class:`Layout`: a MEASUREMENT carries ``q`` (nq
float64) and, with flag :data:`HAS_QDOT`, ``q̇`` (nv float64); a COMMAND carries the
follower's velocities (``n_fv`` float64), the positions they lead to after one tick
(``n_fq`` float64) and the intent estimate ``v_F`` (m float64). :func:`decode` turns any
byte string into a message or raises :class:`PacketError` naming what is wrong; it never
trusts a size field it has not checked.
"""

from __future__ import annotations

import enum
import hashlib
import struct
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import PacketError, PinfollowError

MAGIC = b"PFBR"
#: Version of the wire format; a datagram of another version is refused.
VERSION = 1
#: ``<4sBBHIHHQq``: magic, version, type, flags, session, payload size, reserved, seq, stamp.
HEADER = struct.Struct("<4sBBHIHHQq")
HEADER_SIZE = HEADER.size  # 32
#: The largest datagram either side sends or accepts [bytes] (one Ethernet frame: no IP
#: fragmentation); it bounds a model to (1472 − 32) / 16 = 90 coordinates with ``q̇``.
MAX_PACKET = 1472
#: HELLO payload ``<HHId8s``: nq, nv, reserved, rate [Hz], layout hash.
HELLO = struct.Struct("<HHId8s")
#: WELCOME payload ``<HHHHHHId8sd``: nq, nv, n_fv, n_fq, m, reserved ×2, rate [Hz],
#: layout hash, watchdog [s].
WELCOME = struct.Struct("<HHHHHHId8sd")
#: REJECT payload head ``<HH``: reason code, text length; the UTF-8 text follows.
REJECT = struct.Struct("<HH")
#: Longest REJECT text [bytes].
MAX_REASON_TEXT = 512

#: MEASUREMENT flag: ``q̇`` (nv float64) follows ``q``.
HAS_QDOT = 0x0001

#: COMMAND flags (the status of the answer).
HOLD = 0x0001  #: zero velocity: the measurement could not be used (see docs/bridge.md)
FAULT = 0x0002  #: the guard found a measurement fault on this tick
RESET = 0x0004  #: the follower's estimate was reset before this tick (new session, link loss)
SATURATED = 0x0008  #: the command was limited (joint velocity or position limits)
STALE = 0x0010  #: the measurement was not newer than the last one used (duplicate, out of order)
COMMAND_FLAGS = {
    HOLD: "hold",
    FAULT: "fault",
    RESET: "reset",
    SATURATED: "saturated",
    STALE: "stale",
}


class MessageType(enum.IntEnum):
    """Message types (header byte 5)."""

    HELLO = 1  #: device → serve: start a session (layout and rate)
    WELCOME = 2  #: serve → device: session accepted
    REJECT = 3  #: serve → device: refused (reason code and text)
    MEASUREMENT = 4  #: device → serve: one tick's measured configuration
    COMMAND = 5  #: serve → device: the follower's answer to one measurement
    BYE = 6  #: either way: the session ends


class RejectReason(enum.IntEnum):
    """Reason codes of a REJECT."""

    VERSION = 1  #: the datagram's version is not :data:`VERSION`
    LAYOUT = 2  #: nq, nv or the layout hash differ from serve's model
    RATE = 3  #: the rate is out of range
    BUSY = 4  #: another session is live
    NO_SESSION = 5  #: a measurement without a session (send HELLO first)


#: Kinds of :class:`PacketError` (the counters of serve's timing.json ``rejected``).
PACKET_FAULTS = ("truncated", "oversized", "bad_magic", "version", "unknown_type", "wrong_size")


@dataclass(frozen=True)
class Header:
    """A decoded header.

    Attributes:
        type: The message type.
        flags: Its flags.
        session: Session id.
        seq: Sequence number.
        stamp_ns: Device timestamp [ns].
        version: Format version.
    """

    type: MessageType
    flags: int
    session: int
    seq: int
    stamp_ns: int
    version: int = VERSION


@dataclass(frozen=True)
class Hello:
    """HELLO: the device's model layout and rate.

    Attributes:
        header: Its header (``session`` is the new session's id).
        nq: Configuration size.
        nv: Tangent size.
        rate_hz: The device's tick rate [Hz].
        layout_hash: :attr:`Layout.hash` of the device's model.
    """

    header: Header
    nq: int
    nv: int
    rate_hz: float
    layout_hash: bytes


@dataclass(frozen=True)
class Welcome:
    """WELCOME: the session is open; sizes of the commands that will follow.

    Attributes:
        header: Its header.
        nq: Configuration size.
        nv: Tangent size.
        n_fv: Follower velocity coordinates of a command.
        n_fq: Follower position coordinates of a command.
        m: Task dimension (``v_F``).
        rate_hz: The accepted rate [Hz].
        layout_hash: Serve's layout hash.
        watchdog_s: Silence after which serve resets the follower [s].
    """

    header: Header
    nq: int
    nv: int
    n_fv: int
    n_fq: int
    m: int
    rate_hz: float
    layout_hash: bytes
    watchdog_s: float


@dataclass(frozen=True)
class Reject:
    """REJECT: serve refused a HELLO or a measurement.

    Attributes:
        header: Its header.
        reason: Why.
        text: A one-line explanation.
    """

    header: Header
    reason: int
    text: str


@dataclass(frozen=True)
class Measurement:
    """MEASUREMENT: one tick of the device.

    Attributes:
        header: Its header (``seq``: the tick, ``stamp_ns``: when ``q`` was measured).
        q: Configuration (nq,) [rad or m].
        qdot: Measured tangent velocity (nv,) [rad/s or m/s], or ``None``.
    """

    header: Header
    q: np.ndarray
    qdot: np.ndarray | None


@dataclass(frozen=True)
class Command:
    """COMMAND: the follower's answer to one measurement (``seq`` and ``stamp_ns`` echoed).

    Attributes:
        header: Its header (flags: :data:`HOLD`, :data:`FAULT`, …).
        qdot_F: Follower tangent velocities (n_fv,) [rad/s or m/s].
        q_F: Follower configuration after one tick at ``qdot_F`` (n_fq,) [rad or m].
        v_F: The follower's intent estimate (m,) [m/s].
    """

    header: Header
    qdot_F: np.ndarray
    q_F: np.ndarray
    v_F: np.ndarray


@dataclass(frozen=True)
class Bye:
    """BYE: the sender ends the session.

    Attributes:
        header: Its header.
    """

    header: Header


Message = Hello | Welcome | Reject | Measurement | Command | Bye


@dataclass(frozen=True)
class Layout:
    """What both sides must agree on: the model's coordinates and who moves them.

    Attributes:
        nq: Configuration size of the model.
        nv: Tangent size.
        m: Task dimension.
        follower_v: Tangent indices of the follower's coordinates (n_fv,).
        follower_q: Configuration indices of the follower's coordinates (n_fq,).
        joints: ``(name, nq, nv, role)`` per joint in model order; role ``L`` (leader),
            ``F`` (follower) or ``-``.
        hash: First 8 bytes of SHA-256 of :attr:`signature`.
    """

    nq: int
    nv: int
    m: int
    follower_v: np.ndarray
    follower_q: np.ndarray
    joints: tuple[tuple[str, int, int, str], ...]
    hash: bytes

    @property
    def n_fv(self) -> int:
        """Follower velocity coordinates of a command."""
        return int(self.follower_v.size)

    @property
    def n_fq(self) -> int:
        """Follower position coordinates of a command."""
        return int(self.follower_q.size)

    @property
    def signature(self) -> str:
        """The text hashed: one line ``name nq nv role`` per joint, newline-joined."""
        return signature_text(self.joints)

    @property
    def hash_hex(self) -> str:
        """:attr:`hash` as 16 hexadecimal digits."""
        return self.hash.hex()

    @classmethod
    def from_model(cls, model: pin.Model, leader: list[str], follower: list[str], m: int) -> Layout:
        """The layout of a model with its leader and follower joints and task dimension.

        Raises:
            PinfollowError: A model whose measurement or command does not fit in one
                datagram (:data:`MAX_PACKET`).
        """
        joints: list[tuple[str, int, int, str]] = []
        fv: list[int] = []
        fq: list[int] = []
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            name = str(model.names[jid])
            role = "L" if name in leader else "F" if name in follower else "-"
            joints.append((name, int(joint.nq), int(joint.nv), role))
            if role == "F":
                fv.extend(range(joint.idx_v, joint.idx_v + joint.nv))
                fq.extend(range(joint.idx_q, joint.idx_q + joint.nq))
        joints_t = tuple(joints)
        digest = hashlib.sha256(signature_text(joints_t).encode("utf-8")).digest()[:8]
        layout = cls(
            nq=int(model.nq),
            nv=int(model.nv),
            m=int(m),
            follower_v=np.array(fv, dtype=np.intp),
            follower_q=np.array(fq, dtype=np.intp),
            joints=joints_t,
            hash=digest,
        )
        biggest = max(layout.measurement_size(True), layout.command_size())
        if biggest > MAX_PACKET:
            raise PinfollowError(
                f"the model's messages need {biggest} bytes, more than one datagram of "
                f"{MAX_PACKET} bytes (nq = {layout.nq}, nv = {layout.nv}); the bridge "
                "carries models of up to 90 coordinates"
            )
        return layout

    def measurement_size(self, with_qdot: bool) -> int:
        """Bytes of a MEASUREMENT datagram."""
        return HEADER_SIZE + 8 * (self.nq + (self.nv if with_qdot else 0))

    def command_size(self) -> int:
        """Bytes of a COMMAND datagram."""
        return HEADER_SIZE + 8 * (self.n_fv + self.n_fq + self.m)


def signature_text(joints: tuple[tuple[str, int, int, str], ...]) -> str:
    """One line ``name nq nv role`` per joint, joined by newlines (none at the end)."""
    return "\n".join(f"{name} {nq} {nv} {role}" for name, nq, nv, role in joints)


# -- encoding -------------------------------------------------------------------------


def _header(
    kind: MessageType, flags: int, session: int, seq: int, stamp_ns: int, size: int
) -> bytes:
    return HEADER.pack(MAGIC, VERSION, int(kind), flags, session, size, 0, seq, stamp_ns)


def _floats(*arrays: np.ndarray) -> bytes:
    return b"".join(np.ascontiguousarray(a, dtype="<f8").tobytes() for a in arrays)


def encode_hello(session: int, stamp_ns: int, layout: Layout, rate_hz: float, qdot: bool) -> bytes:
    """A HELLO datagram (flag :data:`HAS_QDOT` when measurements will carry ``q̇``)."""
    body = HELLO.pack(layout.nq, layout.nv, 0, float(rate_hz), layout.hash)
    flags = HAS_QDOT if qdot else 0
    return _header(MessageType.HELLO, flags, session, 0, stamp_ns, len(body)) + body


def encode_welcome(
    session: int, stamp_ns: int, layout: Layout, rate_hz: float, watchdog_s: float
) -> bytes:
    """A WELCOME datagram (``stamp_ns`` echoes the HELLO's)."""
    body = WELCOME.pack(
        layout.nq, layout.nv, layout.n_fv, layout.n_fq, layout.m, 0, 0,
        float(rate_hz), layout.hash, float(watchdog_s),
    )  # fmt: skip
    return _header(MessageType.WELCOME, 0, session, 0, stamp_ns, len(body)) + body


def encode_reject(session: int, seq: int, stamp_ns: int, reason: int, text: str) -> bytes:
    """A REJECT datagram; ``text`` is cut to :data:`MAX_REASON_TEXT` bytes."""
    raw = text.encode("utf-8")[:MAX_REASON_TEXT].decode("utf-8", "ignore").encode("utf-8")
    body = REJECT.pack(int(reason), len(raw)) + raw
    return _header(MessageType.REJECT, 0, session, seq, stamp_ns, len(body)) + body


def encode_measurement(
    session: int, seq: int, stamp_ns: int, q: np.ndarray, qdot: np.ndarray | None = None
) -> bytes:
    """A MEASUREMENT datagram of ``q`` (and ``q̇``)."""
    body = _floats(q) if qdot is None else _floats(q, qdot)
    flags = 0 if qdot is None else HAS_QDOT
    return _header(MessageType.MEASUREMENT, flags, session, seq, stamp_ns, len(body)) + body


def encode_command(
    session: int,
    seq: int,
    stamp_ns: int,
    flags: int,
    qdot_F: np.ndarray,
    q_F: np.ndarray,
    v_F: np.ndarray,
) -> bytes:
    """A COMMAND datagram answering measurement ``seq`` (``stamp_ns`` echoed)."""
    body = _floats(qdot_F, q_F, v_F)
    return _header(MessageType.COMMAND, flags, session, seq, stamp_ns, len(body)) + body


def encode_bye(session: int, seq: int, stamp_ns: int) -> bytes:
    """A BYE datagram."""
    return _header(MessageType.BYE, 0, session, seq, stamp_ns, 0)


# -- decoding -------------------------------------------------------------------------


def decode_header(data: bytes | bytearray | memoryview) -> Header:
    """Check a datagram's header and size (not its payload's meaning).

    Raises:
        PacketError: Too short or too long, wrong magic or version, unknown type, or a
            payload size field that does not match the datagram.
    """
    n = len(data)
    if n > MAX_PACKET:
        raise PacketError("oversized", f"datagram of {n} bytes, at most {MAX_PACKET}")
    if n < HEADER_SIZE:
        raise PacketError("truncated", f"datagram of {n} bytes, shorter than the header")
    magic, version, kind, flags, session, size, _, seq, stamp = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise PacketError("bad_magic", f"magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise PacketError("version", f"format version {version}, this side speaks {VERSION}")
    if size != n - HEADER_SIZE:
        kind_ = "truncated" if size > n - HEADER_SIZE else "wrong_size"
        raise PacketError(kind_, f"payload size field {size}, datagram carries {n - HEADER_SIZE}")
    try:
        mtype = MessageType(kind)
    except ValueError:
        raise PacketError("unknown_type", f"message type {kind}") from None
    return Header(mtype, flags, session, seq, stamp)


def _expect(header: Header, size: int, expected: int, what: str) -> None:
    if size != expected:
        raise PacketError(
            "wrong_size",
            f"{header.type.name} payload of {size} bytes, expected {expected} ({what})",
        )


def decode(data: bytes | bytearray | memoryview, layout: Layout | None = None) -> Message:
    """Decode a datagram into its message.

    Args:
        data: The datagram.
        layout: The model's layout; needed for MEASUREMENT and COMMAND payloads (their
            sizes follow from it).

    Raises:
        PacketError: Anything that is not a valid message of this layout.
    """
    h = decode_header(data)
    size = len(data) - HEADER_SIZE
    t = h.type
    if t is MessageType.MEASUREMENT:
        if layout is None:
            raise PacketError("wrong_size", "a measurement before the layout is known")
        with_qdot = bool(h.flags & HAS_QDOT)
        n = layout.nq + (layout.nv if with_qdot else 0)
        _expect(h, size, 8 * n, f"{layout.nq} q" + (f" + {layout.nv} qdot" if with_qdot else ""))
        values = np.frombuffer(data, dtype="<f8", count=n, offset=HEADER_SIZE).astype(float)
        return Measurement(h, values[: layout.nq], values[layout.nq :] if with_qdot else None)
    if t is MessageType.COMMAND:
        if layout is None:
            raise PacketError("wrong_size", "a command before the layout is known")
        a, b = layout.n_fv, layout.n_fv + layout.n_fq
        n = b + layout.m
        _expect(h, size, 8 * n, f"{layout.n_fv} qdot_F + {layout.n_fq} q_F + {layout.m} v_F")
        values = np.frombuffer(data, dtype="<f8", count=n, offset=HEADER_SIZE).astype(float)
        return Command(h, values[:a], values[a:b], values[b:])
    if t is MessageType.HELLO:
        _expect(h, size, HELLO.size, "nq, nv, reserved, rate, layout hash")
        nq, nv, _, rate, digest = HELLO.unpack_from(data, HEADER_SIZE)
        return Hello(h, nq, nv, rate, digest)
    if t is MessageType.WELCOME:
        _expect(h, size, WELCOME.size, "sizes, rate, layout hash, watchdog")
        nq, nv, n_fv, n_fq, m, _, _, rate, digest, watchdog = WELCOME.unpack_from(data, HEADER_SIZE)
        return Welcome(h, nq, nv, n_fv, n_fq, m, rate, digest, watchdog)
    if t is MessageType.REJECT:
        if size < REJECT.size:
            _expect(h, size, REJECT.size, "reason code and text length")
        reason, length = REJECT.unpack_from(data, HEADER_SIZE)
        _expect(h, size, REJECT.size + length, f"a text of {length} bytes")
        raw = bytes(data[HEADER_SIZE + REJECT.size :])
        return Reject(h, reason, raw.decode("utf-8", "replace"))
    _expect(h, size, 0, "BYE has no payload")
    return Bye(h)
