"""Joint angles from a live motion-capture stream (Lab Streaming Layer, type ``Mocap``).

:class:`LslMarkerSource` opens an LSL stream of type ``Mocap`` (the LSL apps of Vicon,
Optitrack, Qualisys publish one; channels found as in :mod:`pinfollow.mocap.channels`),
solves each sample with a :class:`~pinfollow.mocap.ik.MarkerIK` and hands out
:class:`MarkerSample`: the sample's time stamp, the joint angles, the latency from the
sample's time stamp to its solution, and the frame's flags. Time stamps are mapped into
this machine's LSL clock (``pylsl.local_clock()``; liblsl's clock synchronisation)::

    ik = MarkerIK(robot.model, markers, q0=q_start)
    with LslMarkerSource(ik, name="Mocap") as source:
        for sample in source:                 # blocks for each sample, in order
            use(sample.t, sample.q, sample.flags)

:func:`open_mocap_outlet` publishes such a stream (a simulation, a test).

Needs pylsl (the extra ``lsl``). Unless ``LSLAPICFG`` names a configuration, liblsl is
configured as ``pinfollow serve`` configures it: streams on this machine only.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..bridge import lsl as bridge_lsl
from ..errors import PinfollowError
from .channels import marker_channels
from .ik import IKFlag, MarkerIK, rms_of
from .writers import mocap_channels

#: The LSL content type of motion-capture streams.
MOCAP_TYPE = "Mocap"


def load_pylsl() -> Any:
    """Import pylsl configured as the bridge configures it, or say how to install it."""
    return bridge_lsl.load_pylsl("a live LSL source")


@dataclass(frozen=True)
class MarkerSample:
    """One solved sample of a live stream.

    Attributes:
        t: The sample's time stamp in this machine's LSL clock [s].
        q: The joint angles (nq,) [rad or m]; the coordinates in ``held`` keep the last
            sample's values (``flags`` has ``HELD``).
        latency: From the sample's time stamp to its solution [s].
        flags: What happened (:class:`~pinfollow.mocap.ik.IKFlag`).
        errors: Each marker's error (M,) [m], NaN when not seen.
        held: The tangent coordinates the seen markers did not determine (nv,).
        positions: The sample's marker positions in the lab frame (M × 3) [m], in the
            set's order, NaN when not seen (what a recorder keeps).
    """

    t: float
    q: np.ndarray
    latency: float
    flags: IKFlag
    errors: np.ndarray
    held: np.ndarray
    positions: np.ndarray | None = None

    @property
    def rms(self) -> float:
        """RMS of the seen markers' errors [m]."""
        return rms_of(self.errors)


def lsl_channels(info: Any) -> list[dict[str, str]]:
    """The ``<desc><channels><channel>`` entries of a pylsl ``StreamInfo``."""
    out = []
    ch = info.desc().child("channels").child("channel")
    while not ch.empty():
        entry = {}
        node = ch.first_child()
        while not node.empty():
            entry[node.name()] = node.child_value()
            node = node.next_sibling()
        out.append(entry)
        ch = ch.next_sibling()
    return out


class LslMarkerSource:
    """Solved joint angles from an LSL stream of type ``Mocap``, sample by sample.

    Args:
        ik: The solver; its marker set names the markers to read (the stream may carry
            more). Each sample warm-starts it from the last solution.
        name: The stream's name; default the only stream of type ``Mocap`` seen.
        timeout: How long to look for the stream [s].
        buffer: How much the inlet keeps while nobody reads [s].

    Raises:
        PinfollowError: pylsl missing; no such stream (naming the streams seen); several
            and no name; a marker of the set the stream does not carry; channels without
            units.
    """

    def __init__(
        self, ik: MarkerIK, *, name: str | None = None, timeout: float = 5.0, buffer: float = 10.0
    ):
        lsl = load_pylsl()
        self._lsl = lsl
        self.ik = ik
        if name is None:
            infos = lsl.resolve_byprop("type", MOCAP_TYPE, 1, timeout)
        else:
            infos = [
                i for i in lsl.resolve_byprop("name", name, 1, timeout) if i.type() == MOCAP_TYPE
            ]
        if not infos:
            seen = sorted({f"{i.name()} (type {i.type()})" for i in lsl.resolve_streams(0.5)})
            wanted = f"named {name!r} of type {MOCAP_TYPE}" if name else f"of type {MOCAP_TYPE}"
            raise PinfollowError(
                f"no LSL stream {wanted} within {timeout:g} s; streams seen: "
                f"{', '.join(seen) or 'none'}"
            )
        uids = {i.uid(): i for i in infos}
        if len(uids) > 1:
            listing = ", ".join(
                sorted(f"{i.name()} ({i.source_id() or i.uid()})" for i in uids.values())
            )
            raise PinfollowError(
                f"{len(uids)} LSL streams of type Mocap ({listing}): give the name of one"
            )
        info = infos[0]
        self.name = str(info.name())
        where = f"LSL stream {self.name}"
        self._inlet = lsl.StreamInlet(
            info,
            max_buflen=max(1, int(math.ceil(buffer))),
            recover=False,
            processing_flags=lsl.proc_clocksync,
        )
        full = self._inlet.info(timeout)
        found = marker_channels(lsl_channels(full), where, full.channel_count())
        index = {n: i for i, n in enumerate(found.names)}
        missing = [n for n in ik.markers.names if n not in index]
        if missing:
            raise PinfollowError(
                f"{where}: no marker {', '.join(missing)}; it carries {', '.join(found.names)}"
            )
        rows = [index[n] for n in ik.markers.names]
        self._channels = found.index[rows]  # M × 3
        self._scale = found.scale[rows]
        self.markers = found.names
        self._inlet.open_stream(timeout)
        self._closed = False

    def read(self, timeout: float = 0.0) -> MarkerSample | None:
        """The next sample, solved; ``None`` when none comes within ``timeout`` [s].

        Raises:
            PinfollowError: The stream is lost (its outlet went away), or the source is closed.
        """
        if self._closed:
            raise PinfollowError(f"LSL stream {self.name}: the source is closed")
        try:
            sample, stamp = self._inlet.pull_sample(timeout=max(float(timeout), 0.0))
        except self._lsl.util.LostError:
            raise PinfollowError(f"LSL stream {self.name} is lost (its outlet went away)") from None
        if sample is None:
            return None
        values = np.asarray(sample, dtype=float)
        positions = values[self._channels] * self._scale
        frame = self.ik.solve(positions)
        latency = self._lsl.local_clock() - stamp
        return MarkerSample(
            float(stamp),
            frame.q,
            float(latency),
            frame.flags,
            frame.errors,
            frame.held,
            positions,
        )

    def __iter__(self) -> Iterator[MarkerSample]:
        """Every sample in order, waiting for each; ends when the stream is lost or closed."""
        while not self._closed:
            try:
                sample = self.read(timeout=0.5)
            except PinfollowError:
                return
            if sample is not None:
                yield sample

    def close(self) -> None:
        """Close the inlet."""
        if not self._closed:
            self._closed = True
            self._inlet.close_stream()

    def __enter__(self) -> LslMarkerSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_mocap_outlet(
    labels: Sequence[str],
    *,
    name: str = "Mocap",
    rate: float = 0.0,
    unit: str = "meters",
    source_id: str | None = None,
) -> Any:
    """Publish an LSL stream of type ``Mocap``: three float32 channels per marker.

    The channels are described as the LSL motion-capture apps describe them
    (:func:`~pinfollow.mocap.writers.mocap_channels`): ``NAME_X`` ... with ``marker``,
    ``type`` and ``unit``. Push one sample per frame, ``(M·3,)`` in the order of
    ``labels``, NaN for a marker not seen.

    Returns:
        The ``pylsl.StreamOutlet``.
    """
    lsl = load_pylsl()
    info = lsl.StreamInfo(
        name, MOCAP_TYPE, 3 * len(labels), float(rate), lsl.cf_float32,
        source_id or f"{name}-{os.getpid()}",
    )  # fmt: skip
    channels = info.desc().append_child("channels")
    for ch in mocap_channels(labels, unit):
        node = channels.append_child("channel")
        for key, value in ch.items():
            node.append_child_value(key, value)
    return lsl.StreamOutlet(info)
