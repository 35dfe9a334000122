"""Writing XDF files (the container LabRecorder writes), from the XDF 1.0 specification.

pyxdf reads XDF but cannot write it; this module writes what the tests and examples need:
numeric streams with their XML headers, samples, clock offsets and footers.

The format: the magic bytes ``XDF:``, then chunks. A chunk is
``[NumLengthBytes][Length][Tag][Content]``: ``NumLengthBytes`` (one byte, 1, 4 or 8) says
how many bytes the little-endian ``Length`` takes, ``Length`` counts the tag's two bytes
and the content. Tags: 1 FileHeader (XML), 2 StreamHeader (stream id, XML), 3 Samples,
4 ClockOffset (stream id, collection time, offset, two doubles), 5 Boundary (a 16-byte
UUID readers seek to after a damaged chunk), 6 StreamFooter (stream id, XML). A Samples
chunk holds the stream id (uint32), the sample count as a variable-length integer (one
byte saying 1, 4 or 8, then the count), and per sample ``[TimeStampBytes]`` (0 or 8)
``[TimeStamp]`` (a double, when 8) and the channels' values in the stream's format.
Every integer and float is little-endian.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import IO, Any
from xml.sax.saxutils import escape

import numpy as np

from ..files.atomic import atomic_open

FILE_HEADER, STREAM_HEADER, SAMPLES, CLOCK_OFFSET, BOUNDARY, STREAM_FOOTER = 1, 2, 3, 4, 5, 6
#: The UUID of a Boundary chunk (fixed by the specification).
BOUNDARY_UUID = bytes.fromhex("43a546dccbf5410fb30ed5467383cbe4")
#: The numeric channel formats and their NumPy types (little-endian).
FORMATS = {
    "float32": "<f4", "double64": "<f8", "int8": "<i1", "int16": "<i2", "int32": "<i4",
    "int64": "<i8",
}  # fmt: skip
#: Samples per Samples chunk (LabRecorder writes a chunk every few hundred samples).
CHUNK_SAMPLES = 500


@dataclass(frozen=True)
class XdfStream:
    """One stream to write.

    Attributes:
        name: The stream's name.
        type: Its content type (``Mocap``, ``EEG``, ``Markers``).
        samples: Values (N × C).
        time_stamps: One per sample (N,) [s], in the recording machine's LSL clock.
        nominal_srate: Nominal rate [Hz] (0: irregular).
        channel_format: One of :data:`FORMATS`.
        channels: One mapping per channel, written as ``<desc><channels><channel>``
            (``label``, ``marker``, ``type``, ``unit`` ...); empty: no description.
        source_id: The stream's source id.
        clock_offsets: ``(collection time, offset)`` pairs [s] (LSL's time correction).
    """

    name: str
    type: str
    samples: np.ndarray
    time_stamps: np.ndarray
    nominal_srate: float = 0.0
    channel_format: str = "float32"
    channels: Sequence[Mapping[str, str]] = ()
    source_id: str = ""
    clock_offsets: Sequence[tuple[float, float]] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.channel_format not in FORMATS:
            raise ValueError(f"channel_format must be one of {', '.join(FORMATS)}")
        samples = np.asarray(self.samples)
        if samples.ndim != 2 or samples.shape[0] != np.size(self.time_stamps):
            raise ValueError("samples must be N × C with one time stamp per sample")
        if self.channels and len(self.channels) != samples.shape[1]:
            raise ValueError("one channel description per channel")


def _varlen(n: int) -> bytes:
    """A variable-length integer: a byte saying 1, 4 or 8, then ``n`` in that many bytes."""
    if n < 256:
        return struct.pack("<BB", 1, n)
    if n < 2**32:
        return struct.pack("<BI", 4, n)
    return struct.pack("<BQ", 8, n)


def _chunk(f: IO[Any], tag: int, content: bytes) -> None:
    f.write(_varlen(len(content) + 2))
    f.write(struct.pack("<H", tag))
    f.write(content)


def _element(name: str, value: object) -> str:
    return f"<{name}>{escape(str(value))}</{name}>"


def header_xml(stream: XdfStream) -> str:
    """The StreamHeader's XML: ``<info>`` with the fields LSL's ``StreamInfo`` writes."""
    parts = [
        _element("name", stream.name),
        _element("type", stream.type),
        _element("channel_count", np.asarray(stream.samples).shape[1]),
        _element("nominal_srate", repr(float(stream.nominal_srate))),
        _element("channel_format", stream.channel_format),
        _element("source_id", stream.source_id),
        _element("version", "1.1"),
        _element(
            "created_at", repr(float(stream.time_stamps[0]) if len(stream.time_stamps) else 0.0)
        ),
        _element("uid", f"{stream.name}-{stream.source_id}"),
        _element("session_id", "default"),
        _element("hostname", "localhost"),
    ]
    desc = ""
    if stream.channels:
        rows = "".join(
            "<channel>" + "".join(_element(k, v) for k, v in ch.items()) + "</channel>"
            for ch in stream.channels
        )
        desc = f"<desc><channels>{rows}</channels></desc>"
    else:
        desc = "<desc/>"
    return '<?xml version="1.0"?><info>' + "".join(parts) + desc + "</info>"


def footer_xml(stream: XdfStream) -> str:
    """The StreamFooter's XML: first and last time stamps, sample count, clock offsets."""
    stamps = np.asarray(stream.time_stamps, dtype=float)
    offsets = "".join(
        "<offset>"
        + _element("time", repr(float(t)))
        + _element("value", repr(float(v)))
        + "</offset>"
        for t, v in stream.clock_offsets
    )
    return (
        '<?xml version="1.0"?><info>'
        + _element("first_timestamp", repr(float(stamps[0])) if stamps.size else "0")
        + _element("last_timestamp", repr(float(stamps[-1])) if stamps.size else "0")
        + _element("sample_count", stamps.size)
        + f"<clock_offsets>{offsets}</clock_offsets></info>"
    )


def _samples(stream_id: int, stamps: np.ndarray, values: np.ndarray, fmt: str) -> bytes:
    out = [struct.pack("<I", stream_id), _varlen(len(stamps))]
    rows = np.ascontiguousarray(values, dtype=FORMATS[fmt])
    for t, row in zip(stamps, rows, strict=True):
        out.append(struct.pack("<Bd", 8, float(t)))
        out.append(row.tobytes())
    return b"".join(out)


def write_xdf(path: str | os.PathLike[str], streams: Sequence[XdfStream]) -> None:
    """Write ``streams`` to an XDF file: header chunks, interleaved samples, offsets, footers.

    The file is written whole or not at all (:func:`pinfollow.files.atomic.atomic_open`).
    """
    with atomic_open(path, "wb") as f:
        f.write(b"XDF:")
        _chunk(f, FILE_HEADER, b'<?xml version="1.0"?><info><version>1.0</version></info>')
        for sid, s in enumerate(streams, start=1):
            _chunk(f, STREAM_HEADER, struct.pack("<I", sid) + header_xml(s).encode("utf-8"))
        longest = max((len(s.time_stamps) for s in streams), default=0)
        for start in range(0, longest, CHUNK_SAMPLES):
            for sid, s in enumerate(streams, start=1):
                stamps = np.asarray(s.time_stamps, dtype=float)[start : start + CHUNK_SAMPLES]
                if stamps.size:
                    values = np.asarray(s.samples)[start : start + CHUNK_SAMPLES]
                    _chunk(f, SAMPLES, _samples(sid, stamps, values, s.channel_format))
            _chunk(f, BOUNDARY, BOUNDARY_UUID)
        for sid, s in enumerate(streams, start=1):
            for t, v in s.clock_offsets:
                _chunk(f, CLOCK_OFFSET, struct.pack("<Idd", sid, float(t), float(v)))
        for sid, s in enumerate(streams, start=1):
            _chunk(f, STREAM_FOOTER, struct.pack("<I", sid) + footer_xml(s).encode("utf-8"))
