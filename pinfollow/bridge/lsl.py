"""Lab Streaming Layer transport (``pylsl``, the optional extra ``lsl``).

Two streams of float64 channels carry the messages of :mod:`pinfollow.bridge.protocol`:

* the device's ``NAME-measurement`` (type ``pinfollow.measurement``, nominal rate = the
  device's): ``session, seq, kind, flags, q…[, q̇…]``; kind 1 = HELLO, 4 = MEASUREMENT,
  6 = BYE; the sample's LSL timestamp is the device timestamp [s];
* serve's ``NAME-command`` (type ``pinfollow.command``, irregular rate):
  ``session, seq, kind, flags, q̇_F…, q_F…, v_F…``; kind 2 = WELCOME, 3 = REJECT (flags:
  the reason code), 5 = COMMAND (flags: HOLD, FAULT, …), 6 = BYE; the timestamp echoes the
  measurement's.

Each stream's description (``<desc><pinfollow>``) holds ``version``, ``layout_hash``,
``nq``, ``nv`` (and serve's ``n_fv``, ``n_fq``, ``m``; the device's ``rate``,
``has_qdot``) — what a HELLO and a WELCOME carry over UDP — and ``<channels>`` one label
and unit per channel. Every device hears every command and keeps those of its session.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

import numpy as np

from ..errors import PinfollowError
from . import protocol as p
from .lsl_local import ensure_relay, lsl_library
from .transport import Incoming

MEASUREMENT_TYPE = "pinfollow.measurement"
COMMAND_TYPE = "pinfollow.command"
#: Channels before the payload: session, seq, kind, flags.
HEAD = 4
#: Buffer of an inlet [s of samples at the nominal rate; 100 samples for irregular streams].
INLET_BUFFER_S = 1
#: How often serve looks for new measurement streams [s].
DISCOVER_EVERY = 0.1


def load_pylsl(what: str = "--transport lsl") -> Any:
    """Pylsl with pinfollow's liblsl settings, or say how to install it.

    Every LSL user of the package (the bridge, the live marker source of
    :mod:`pinfollow.mocap.live`, the study) imports it here, so liblsl is configured once,
    before its first stream, and this process's discovery relay runs: the streams are
    found on this machine only, by every resolver there, LabRecorder's with liblsl's
    default settings included (:mod:`pinfollow.bridge.lsl_local`).

    Args:
        what: What needs it, for the message (``--transport lsl``).
    """
    try:
        lsl = lsl_library()
    except PinfollowError as exc:
        raise PinfollowError(f"{what}: {exc}") from None
    ensure_relay()
    return lsl


def _describe(info: Any, fields: dict[str, Any], labels: list[tuple[str, str]]) -> None:
    desc = info.desc()
    node = desc.append_child("pinfollow")
    for key, value in fields.items():
        node.append_child_value(key, str(value))
    channels = desc.append_child("channels")
    for label, unit in labels:
        ch = channels.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", unit)


def _field(info: Any, key: str) -> str:
    return str(info.desc().child("pinfollow").child_value(key))


def measurement_labels(layout: p.Layout, qdot: bool) -> list[tuple[str, str]]:
    """Channel labels and units of the measurement stream."""
    head = [("session", "id"), ("seq", "tick"), ("kind", "type"), ("flags", "bits")]
    q = [(f"q.{i}", "rad or m") for i in range(layout.nq)]
    v = [(f"qdot.{i}", "rad/s or m/s") for i in range(layout.nv)] if qdot else []
    return head + q + v


def command_labels(layout: p.Layout) -> list[tuple[str, str]]:
    """Channel labels and units of the command stream."""
    head = [("session", "id"), ("seq", "tick"), ("kind", "type"), ("flags", "bits")]
    u = [(f"qdot_F.{i}", "rad/s or m/s") for i in layout.follower_v]
    q = [(f"q_F.{i}", "rad or m") for i in layout.follower_q]
    v = [(f"vF.{i}", "m/s") for i in range(layout.m)]
    return head + u + q + v


def _header(sample: list[float], stamp: float) -> p.Header:
    return p.Header(
        p.MessageType(int(sample[2])),
        int(sample[3]),
        int(sample[0]),
        int(sample[1]),
        int(round(stamp * 1e9)),
    )


class LslServe:
    """Serve's end: publishes ``NAME-command``, follows every ``NAME-measurement`` stream.

    Args:
        name: Stream name prefix.
        layout: The model's layout.
    """

    def __init__(self, name: str, layout: p.Layout):
        lsl = load_pylsl()
        self._lsl = lsl
        self.layout = layout
        self.name = name
        self.where = f"LSL streams {name}-measurement / {name}-command"
        n = HEAD + layout.n_fv + layout.n_fq + layout.m
        info = lsl.StreamInfo(
            f"{name}-command", COMMAND_TYPE, n, lsl.IRREGULAR_RATE, lsl.cf_double64,
            f"{name}-command-{layout.hash_hex}",
        )  # fmt: skip
        fields = {
            "version": p.VERSION, "layout_hash": layout.hash_hex, "nq": layout.nq,
            "nv": layout.nv, "n_fv": layout.n_fv, "n_fq": layout.n_fq, "m": layout.m,
        }  # fmt: skip
        _describe(info, fields, command_labels(layout))
        self._outlet = lsl.StreamOutlet(info)
        self._out = np.zeros(n)
        self._resolver = lsl.ContinuousResolver(prop="name", value=f"{name}-measurement")
        self._inlets: dict[str, tuple[Any, int, bool]] = {}  # uid → (inlet, nq, has_qdot)
        self._refused: set[str] = set()
        self._known: set[str] = set()  # every stream uid seen
        self._meta: dict[str, Any] = {}  # uid → the stream's full description
        self._current: str | None = None
        self._next_discovery = 0.0
        self._queue: list[Incoming] = []

    def prefer(self, peer: Any) -> None:
        """Read ``peer``'s stream first (the live session's device)."""
        self._current = peer

    def _discover(self) -> None:
        lsl = self._lsl
        for info in self._resolver.results():
            uid = info.uid()
            if uid in self._known or info.type() != MEASUREMENT_TYPE:
                continue
            self._known.add(uid)  # a stream is opened once: a lost one is not waited for again
            inlet = lsl.StreamInlet(info, max_buflen=INLET_BUFFER_S, recover=False)
            try:
                full = inlet.info(1.0)
            except Exception:  # noqa: BLE001 (the stream went away while we looked)
                continue
            version = _field(full, "version")
            if version != str(p.VERSION):
                self._refused.add(uid)
                self._queue.append((p.PacketError("version", f"stream version {version!r}"), uid))
                continue
            has_qdot = _field(full, "has_qdot") == "1"
            expected = HEAD + self.layout.nq + (self.layout.nv if has_qdot else 0)
            if full.channel_count() != expected:
                self._refused.add(uid)
                self._queue.append(
                    (
                        p.PacketError(
                            "wrong_size", f"{full.channel_count()} channels, expected {expected}"
                        ),
                        uid,
                    )
                )
                continue
            inlet.open_stream(1.0)
            self._inlets[uid] = (inlet, self.layout.nq, has_qdot)
            self._meta[uid] = full

    def hello_of(self, uid: str, header: p.Header) -> p.Hello:
        """The HELLO a stream's description stands for."""
        full = self._meta[uid]
        try:
            digest = bytes.fromhex(_field(full, "layout_hash"))
            nq, nv = int(_field(full, "nq")), int(_field(full, "nv"))
            rate = float(_field(full, "rate"))
        except ValueError:
            digest, nq, nv, rate = b"", -1, -1, math.nan
        return p.Hello(header, nq, nv, rate, digest)

    def receive(self, timeout: float) -> Incoming | None:
        """The next message of any measurement stream, or ``None`` after ``timeout`` [s]."""
        now = time.perf_counter()
        if now >= self._next_discovery:
            self._next_discovery = now + DISCOVER_EVERY
            self._discover()
        if self._queue:
            return self._queue.pop(0)
        until = now + timeout
        first = True
        while first or time.perf_counter() < until:
            first = False
            order = list(self._inlets)
            if self._current in self._inlets:  # the live stream first, with the wait
                order.remove(self._current)
                order.insert(0, self._current)
            for j, uid in enumerate(order):
                wait = max(until - time.perf_counter(), 0.0) if j == 0 and len(order) == 1 else 0.0
                got = self._pull(uid, wait)
                if got is not None:
                    return got
            if len(order) != 1:
                time.sleep(min(2e-4, max(until - time.perf_counter(), 0.0)))
        return None

    def _pull(self, uid: str, wait: float) -> Incoming | None:
        inlet, nq, has_qdot = self._inlets[uid]
        try:
            sample, stamp = inlet.pull_sample(timeout=wait)
        except RuntimeError:  # pylsl's LostError: the device's stream is gone
            del self._inlets[uid]
            return None
        if sample is None:
            return None
        try:
            header = _header(sample, stamp)
        except (ValueError, OverflowError):
            return p.PacketError("unknown_type", f"kind {sample[2]!r}"), uid
        if header.type is p.MessageType.HELLO:
            return self.hello_of(uid, header), uid
        if header.type is p.MessageType.BYE:
            return p.Bye(header), uid
        if header.type is not p.MessageType.MEASUREMENT:
            return p.PacketError("unknown_type", f"kind {header.type.name} from a device"), uid
        values = np.asarray(sample[HEAD:], dtype=float)
        qdot = values[nq:] if has_qdot else None
        return p.Measurement(header, values[:nq], qdot), uid

    def _push(
        self, session: int, seq: int, kind: int, flags: int, stamp_ns: int, payload: Any = ()
    ) -> None:
        out = self._out
        out[:HEAD] = (session, seq, kind, flags)
        out[HEAD:] = 0.0
        if len(payload):
            out[HEAD : HEAD + len(payload)] = payload
        self._outlet.push_sample(out, stamp_ns * 1e-9, True)

    def welcome(
        self, peer: Any, session: int, stamp_ns: int, rate_hz: float, watchdog_s: float
    ) -> None:
        """WELCOME as a command-stream sample (kind 2)."""
        self._push(session, 0, p.MessageType.WELCOME, 0, stamp_ns)

    def reject(
        self, peer: Any, session: int, seq: int, stamp_ns: int, reason: int, text: str
    ) -> None:
        """REJECT as a sample (kind 3, flags = the reason code)."""
        self._push(session, seq, p.MessageType.REJECT, int(reason), stamp_ns)

    def command(
        self, peer: Any, session: int, seq: int, stamp_ns: int, flags: int,
        qdot_F: np.ndarray, q_F: np.ndarray, v_F: np.ndarray,
    ) -> None:  # fmt: skip
        """COMMAND as a sample (kind 5)."""
        self._push(
            session, seq, p.MessageType.COMMAND, flags, stamp_ns, np.concatenate([qdot_F, q_F, v_F])
        )

    def bye(self, peer: Any, session: int, seq: int, stamp_ns: int) -> None:
        """BYE as a sample (kind 6)."""
        self._push(session, seq, p.MessageType.BYE, 0, stamp_ns)

    def close(self) -> None:
        """Drop the streams."""
        self._inlets.clear()
        del self._outlet


class LslDevice:
    """The device's end: publishes ``NAME-measurement``, reads serve's ``NAME-command``.

    Args:
        name: Stream name prefix.
        layout: The model's layout.
        rate_hz: The device's rate [Hz] (the stream's nominal rate).
        qdot: Measurements carry ``q̇``.
    """

    def __init__(self, name: str, layout: p.Layout, rate_hz: float, qdot: bool):
        lsl = load_pylsl()
        self._lsl = lsl
        self.layout = layout
        self.name = name
        self.where = f"LSL stream {name}-command"
        n = HEAD + layout.nq + (layout.nv if qdot else 0)
        info = lsl.StreamInfo(
            f"{name}-measurement", MEASUREMENT_TYPE, n, float(rate_hz), lsl.cf_double64,
            f"{name}-device-{os.urandom(4).hex()}",
        )  # fmt: skip
        fields = {
            "version": p.VERSION, "layout_hash": layout.hash_hex, "nq": layout.nq,
            "nv": layout.nv, "rate": repr(float(rate_hz)), "has_qdot": int(qdot),
        }  # fmt: skip
        _describe(info, fields, measurement_labels(layout, qdot))
        self._outlet = lsl.StreamOutlet(info)
        self._out = np.zeros(n)
        self._qdot = qdot
        self._inlet: Any = None
        self._serve: tuple[int, int, int, bytes] | None = None  # n_fv, n_fq, m, hash
        self._resolver = lsl.ContinuousResolver(prop="name", value=f"{name}-command")
        self._next_look = 0.0

    def _find_serve(self) -> None:
        """Open serve's command stream when one is visible (never blocks for long)."""
        now = time.perf_counter()
        if self._inlet is not None or now < self._next_look:
            return
        self._next_look = now + DISCOVER_EVERY
        for info in self._resolver.results():
            if info.type() != COMMAND_TYPE:
                continue
            inlet = self._lsl.StreamInlet(info, max_buflen=INLET_BUFFER_S, recover=True)
            full = inlet.info(1.0)
            if _field(full, "version") != str(p.VERSION):
                raise PinfollowError(
                    f"serve's stream {self.name}-command speaks version "
                    f"{_field(full, 'version')!r}, this device {p.VERSION}"
                )
            digest = bytes.fromhex(_field(full, "layout_hash") or "")
            self._serve = (
                int(_field(full, "n_fv")),
                int(_field(full, "n_fq")),
                int(_field(full, "m")),
                digest,
            )
            inlet.open_stream(1.0)
            self._inlet = inlet
            return

    def _push(
        self, session: int, seq: int, kind: int, flags: int, stamp_ns: int, payload: Any = ()
    ) -> None:
        out = self._out
        out[:HEAD] = (session, seq, kind, flags)
        out[HEAD:] = 0.0
        if len(payload):
            out[HEAD : HEAD + len(payload)] = payload
        self._outlet.push_sample(out, stamp_ns * 1e-9, True)

    def hello(self, session: int, stamp_ns: int, rate_hz: float, qdot: bool) -> None:
        """HELLO as a measurement-stream sample (kind 1); finds serve's stream first."""
        self._find_serve()
        self._push(session, 0, p.MessageType.HELLO, p.HAS_QDOT if qdot else 0, stamp_ns)

    def measurement(
        self, session: int, seq: int, stamp_ns: int, q: np.ndarray, qdot: np.ndarray | None
    ) -> None:
        """MEASUREMENT as a sample (kind 4)."""
        payload = q if qdot is None else np.concatenate([q, qdot])
        flags = 0 if qdot is None else p.HAS_QDOT
        self._push(session, seq, p.MessageType.MEASUREMENT, flags, stamp_ns, payload)

    def receive(self, timeout: float) -> p.Message | p.PacketError | None:
        """The next sample of serve's stream as a message, or ``None`` after ``timeout`` [s]."""
        self._find_serve()
        if self._inlet is None:
            time.sleep(max(timeout, 0.0))
            return None
        try:
            sample, stamp = self._inlet.pull_sample(timeout=max(timeout, 0.0))
        except RuntimeError:  # pylsl's LostError: serve is gone; look for a new one
            self._inlet = None
            return None
        if sample is None:
            return None
        try:
            h = _header(sample, stamp)
        except (ValueError, OverflowError):
            return p.PacketError("unknown_type", f"kind {sample[2]!r}")
        if h.type is p.MessageType.COMMAND:
            lay = self.layout
            v = np.asarray(sample[HEAD:], dtype=float)
            a, b = lay.n_fv, lay.n_fv + lay.n_fq
            return p.Command(h, v[:a], v[a:b], v[b : b + lay.m])
        if h.type is p.MessageType.WELCOME:
            n_fv, n_fq, m, digest = self._serve or (-1, -1, -1, b"")
            lay = self.layout
            return p.Welcome(h, lay.nq, lay.nv, n_fv, n_fq, m, math.nan, digest, math.nan)
        if h.type is p.MessageType.REJECT:
            return p.Reject(h, h.flags, f"reason code {h.flags} (see docs/bridge.md)")
        if h.type is p.MessageType.BYE:
            return p.Bye(h)
        return p.PacketError("unknown_type", f"kind {h.type.name} from serve")

    def bye(self, session: int, seq: int, stamp_ns: int) -> None:
        """BYE as a sample (kind 6)."""
        self._push(session, seq, p.MessageType.BYE, 0, stamp_ns)

    def close(self) -> None:
        """Drop the streams."""
        self._inlet = None
        del self._outlet
