"""The person's joints from markers: a live LSL ``Mocap`` stream or a recorded marker file.

Both go through the config's marker set (``markers:``, :mod:`pinfollow.config.markers`) and
the marker IK of :mod:`pinfollow.mocap` (:class:`~pinfollow.mocap.ik.MarkerIK`: each frame
warm-started from the one before):

* :class:`LslMarkers` (``--input lsl`` when the config has a marker set and a stream of type
  ``Mocap`` is found): a thread solves every sample of the stream as it comes
  (:class:`~pinfollow.mocap.live.LslMarkerSource`) and keeps the newest; a stream that is
  lost (its outlet went away) is looked for again, so the session goes on when the motion
  capture's program comes back;
* :class:`ReplayedMarkers` (``--input FILE``: a ``.c3d``, ``.xdf`` or marker ``.csv``,
  :func:`~pinfollow.mocap.readers.read_trial`): each block replays the file from its first
  frame in real time; at ``s`` seconds into the block the newest frame is the last one at
  ``t − t₀ ≤ s``, solved when a tick first asks for it. After the last frame no new sample
  comes: the input stops, as a live one would.

A frame with markers not seen is *flagged* (the names go to the operator's page and the
row's ``input.occluded``); one whose seen markers do not determine some joints (the IK's
rank test, or no marker at all) is *held*: those joints keep their last values
(``input.held``).

What the input received in a block is kept as a :class:`~pinfollow.mocap.trial.MarkerTrial`
(times from the block's start [s], positions in the lab frame [m]): the session writes it as
``markers.csv`` (every sample at its own time) and ``markers.c3d`` (frames on the stream's
median rate, a frame with no sample near it not seen).
"""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

import numpy as np

from ..bridge.lsl import load_pylsl
from ..errors import ConfigError, PinfollowError
from ..mocap.ik import IKFlag, MarkerIK, rms_of
from ..mocap.live import MOCAP_TYPE, LslMarkerSource
from ..mocap.markerset import MarkerSet
from ..mocap.readers import SUFFIXES, optional, read_trial
from ..mocap.trial import MarkerTrial
from ..sim.scenario import Scenario
from .inputs import PersonInput, Reading

#: How long the thread of a lost stream waits for it each time it looks again [s].
RELOOK_S = 1.0


def marker_ik(scenario: Scenario, what: str) -> MarkerIK:
    """The marker IK of the config's marker set, starting from the config's initial posture.

    Raises:
        ConfigError: The config has no marker set (``markers:``), or a marker has no ``at``.
    """
    if not scenario.config.get("markers"):
        raise ConfigError(
            f"{what}: markers need the config's marker set (a section markers: with set: "
            "NAME: {frame, at} per marker; see pinfollow.mocap.markerset)",
            key="markers",
        )
    markers = MarkerSet.from_config(scenario.config)
    return MarkerIK(scenario.robot.model, markers, q0=np.asarray(scenario.q0, dtype=float))


def check_c3d_writer(what: str) -> None:
    """The session records markers as C3D: ezc3d must be there before the session starts.

    Raises:
        PinfollowError: ezc3d is missing, with how to install it.
    """
    optional("ezc3d", f"{what} (the session records the markers as markers.c3d)")


class MarkerInput(PersonInput):
    """What the two marker inputs share: the IK's readings and the block's raw markers.

    Attributes:
        rate: The frame rate of the raw record's C3D file [Hz] (a stream's nominal rate),
            or ``None``: the median rate of what was received.
    """

    rate: float | None = None
    has_markers = True

    def __init__(self, ik: MarkerIK):
        self.ik = ik
        self.names: tuple[str, ...] = tuple(ik.markers.names)
        model = ik.model
        self.measured = tuple(str(model.names[j]) for j in range(1, model.njoints))
        self._lock = threading.Lock()
        self._times: list[float] = []
        self._positions: list[np.ndarray] = []
        # the IK's compiled kernels load on its first frame: here, not in a block's tick
        q0 = ik.q
        ik.solve(np.full((len(self.names), 3), np.nan))
        ik.reset(q0)

    def _reading(
        self,
        q: np.ndarray,
        flags: IKFlag,
        errors: np.ndarray,
        received: float,
        stamp: float,
        count: int,
    ) -> Reading:
        occluded = tuple(n for n, e in zip(self.names, errors, strict=True) if not math.isfinite(e))
        return Reading(
            np.array(q, dtype=float), received, stamp, count, occluded, rms_of(errors),
            held=bool(flags & (IKFlag.HELD | IKFlag.NO_MARKERS)),
        )  # fmt: skip

    def _keep(self, t: float, positions: np.ndarray) -> None:
        self._times.append(float(t))
        self._positions.append(np.array(positions, dtype=float))

    def raw_markers(self) -> MarkerTrial | None:  # noqa: D102
        with self._lock:
            if not self._times:
                return None
            t = np.asarray(self._times)
            positions = np.stack(self._positions)
        keep = np.concatenate([[True], np.diff(t) > 0])  # a repeated stamp is one frame
        return MarkerTrial(t[keep], self.names, positions[keep], source=self.name)


class LslMarkers(MarkerInput):
    """Joint angles solved from a live LSL stream of type ``Mocap``.

    Args:
        ik: The config's marker IK (:func:`marker_ik`).
        stream_name: The stream's name (default: the only ``Mocap`` stream seen).
        timeout: How long to look for the stream [s].
        rate: The stream's nominal rate [Hz] (the raw record's C3D rate); ``None`` or 0:
            irregular.

    Raises:
        PinfollowError: No such stream, several and no name, a marker of the set the
            stream does not carry (:class:`~pinfollow.mocap.live.LslMarkerSource`).
    """

    name = "lsl"

    def __init__(
        self,
        ik: MarkerIK,
        stream_name: str | None = None,
        timeout: float = 5.0,
        rate: float | None = None,
    ):
        super().__init__(ik)
        self.rate = rate if rate is not None and rate > 0 else None
        self._lsl = load_pylsl("--input lsl")
        self._source: LslMarkerSource | None = LslMarkerSource(
            ik, name=stream_name, timeout=timeout
        )
        self.stream = self._source.name
        self._newest: Reading | None = None
        self._count = 0
        self._t0 = self._lsl.local_clock()
        self.lost = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._pull, name="study-mocap-input", daemon=True)
        self._thread.start()

    def _pull(self) -> None:
        while not self._stop.is_set():
            source = self._source
            if source is None:  # lost: look for it again
                try:
                    self._source = LslMarkerSource(self.ik, name=self.stream, timeout=RELOOK_S)
                except PinfollowError:
                    pass
                continue
            try:
                sample = source.read(timeout=0.05)
            except PinfollowError:
                source.close()
                self._source = None
                self.lost += 1
                continue
            if sample is None:
                continue
            now = time.perf_counter()
            with self._lock:
                self._count += 1
                if sample.positions is not None and sample.t >= self._t0:  # taken in the block
                    self._keep(sample.t - self._t0, sample.positions)
                self._newest = self._reading(
                    sample.q, sample.flags, sample.errors, now, sample.t, self._count
                )

    def latest(self) -> Reading | None:  # noqa: D102
        with self._lock:
            return self._newest

    def begin_block(self, scenario: Scenario, q0: np.ndarray) -> None:  # noqa: D102
        with self._lock:
            self._times, self._positions = [], []
            self._t0 = self._lsl.local_clock()

    def close(self) -> None:  # noqa: D102
        self._stop.set()
        self._thread.join(timeout=2.0 * RELOOK_S)
        if self._source is not None:
            self._source.close()


class ReplayedMarkers(MarkerInput):
    """A recorded marker file (C3D, XDF, CSV) replayed in real time through the IK.

    Args:
        path: The file.
        ik: The config's marker IK (:func:`marker_ik`).

    Raises:
        PinfollowError: What :func:`~pinfollow.mocap.readers.read_trial` refuses, a marker
            of the set the file does not have.
    """

    def __init__(self, path: str | os.PathLike[str], ik: MarkerIK):
        super().__init__(ik)
        self.name = str(path)
        trial = read_trial(path)
        self._positions_all = trial.select(self.names)
        self._t = np.asarray(trial.t) - float(trial.t[0])
        if len(self._t) < 2:
            raise PinfollowError(f"--input {path}: one frame only; a replay needs at least two")
        self._q0 = ik.q
        self._start: float | None = None
        self._solved = -1
        self._newest: Reading | None = None

    def begin_block(self, scenario: Scenario, q0: np.ndarray) -> None:  # noqa: D102
        self.ik.reset(self._q0)
        self._start = time.perf_counter()
        self._solved = -1
        self._newest = None

    def latest(self) -> Reading | None:  # noqa: D102
        if self._start is None:
            return None
        s = time.perf_counter() - self._start
        i = int(np.searchsorted(self._t, s, side="right")) - 1
        if i < 0:
            return None
        if i != self._solved:
            frame = self.ik.solve(self._positions_all[i])
            self._solved = i
            stamp = float(self._t[i])
            self._newest = self._reading(
                frame.q, frame.flags, frame.errors, self._start + stamp, stamp, i + 1
            )
        return self._newest

    @property
    def ended(self) -> bool:  # noqa: D102
        return self._start is not None and time.perf_counter() - self._start > self._t[-1]

    def raw_markers(self) -> MarkerTrial | None:  # noqa: D102
        n = self._solved + 1
        if n < 1:
            return None
        return MarkerTrial(self._t[:n], self.names, self._positions_all[:n], source=self.name)


def even_frames(trial: MarkerTrial, rate: float | None = None) -> MarkerTrial:
    """The trial on evenly spaced frames at ``rate`` (default its median rate): a C3D file's.

    Frame ``j`` is at ``t₀ + j/rate``; it takes the sample nearest in time when one lies
    within half a period of it, and is not seen (NaN) otherwise (a sample the stream
    dropped).
    """
    if len(trial) < 2:
        return trial
    rate = trial.rate if rate is None else float(rate)
    period = 1.0 / rate
    t = np.asarray(trial.t)
    n = int(math.floor((t[-1] - t[0]) * rate + 0.5)) + 1
    grid = t[0] + np.arange(n) * period
    right = np.clip(np.searchsorted(t, grid), 1, len(t) - 1)
    left = right - 1
    nearest = np.where(np.abs(t[left] - grid) <= np.abs(t[right] - grid), left, right)
    near = np.abs(t[nearest] - grid) <= 0.5 * period
    positions = np.full((n, len(trial.labels), 3), np.nan)
    positions[near] = np.asarray(trial.positions)[nearest[near]]
    return MarkerTrial(grid, trial.labels, positions, source=trial.source)


def write_markers(
    csv_path: Path, c3d_path: Path, trial: MarkerTrial, rate: float | None = None
) -> None:
    """A block's raw markers: every sample as CSV, and as C3D on :func:`even_frames`."""
    from ..mocap.writers import write_c3d, write_csv

    write_csv(csv_path, trial)
    write_c3d(c3d_path, even_frames(trial, rate))


def lsl_input(scenario: Scenario, stream_name: str | None, timeout: float = 5.0) -> PersonInput:
    """The input of ``--input lsl``: markers from a ``Mocap`` stream or joint angles ``q.<joint>``.

    A stream of type ``Mocap`` (named ``stream_name``, or the only one seen) is read
    through the config's marker set when the config has one; else the stream whose
    channel labels are all ``q.<joint>``.

    Raises:
        ConfigError: A ``Mocap`` stream named but the config has no marker set.
        PinfollowError: No fitting stream (naming the streams seen).
    """
    from .inputs import LslJointAngles

    lsl = load_pylsl("--input lsl")
    has_markers = bool(scenario.config.get("markers"))
    if stream_name is not None:
        infos = lsl.resolve_byprop("name", stream_name, 1, timeout)
    else:
        infos = lsl.resolve_streams(wait_time=min(timeout, 2.0))
    mocap = [i for i in infos if i.type() == MOCAP_TYPE]
    if mocap and (has_markers or stream_name is not None):
        ik = marker_ik(scenario, f"--input lsl (stream {mocap[0].name()!r} of type {MOCAP_TYPE})")
        check_c3d_writer("--input lsl with markers")
        rate = float(mocap[0].nominal_srate())
        return LslMarkers(ik, stream_name=stream_name, timeout=timeout, rate=rate)
    model, q0 = scenario.robot.model, np.asarray(scenario.q0, dtype=float)
    return LslJointAngles(model, q0, stream_name, timeout=timeout)


def file_input(scenario: Scenario, path: Path) -> PersonInput:
    """The input of ``--input FILE``: a marker trial (C3D, XDF, CSV of ``NAME.x``...) or joint angles.

    A ``.csv`` whose header has ``q.<joint>`` columns is joint angles
    (:class:`~pinfollow.study.inputs.ReplayedJointAngles`); every other ``.csv``, ``.c3d``
    and ``.xdf`` file is markers.

    Raises:
        ConfigError: Markers and a config without a marker set.
        PinfollowError: An unreadable file, an unknown suffix.
    """
    from .inputs import ReplayedJointAngles

    model, q0 = scenario.robot.model, np.asarray(scenario.q0, dtype=float)
    suffix = path.suffix.lower()
    if suffix == ".csv" and _has_joint_columns(path):
        return ReplayedJointAngles(path, model, q0)
    if suffix not in SUFFIXES:
        raise PinfollowError(
            f"--input {path}: a recorded input is a marker trial ({', '.join(SUFFIXES)}) or a "
            f"CSV of t, q.<joint>; got the suffix {path.suffix!r}"
        )
    ik = marker_ik(scenario, f"--input {path}")
    check_c3d_writer(f"--input {path}")
    return ReplayedMarkers(path, ik)


def _has_joint_columns(path: Path) -> bool:
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            header = fh.readline()
    except OSError as exc:
        raise PinfollowError(f"--input {path}: cannot read it ({exc})") from None
    return any(h.strip().startswith("q.") for h in header.split(","))
