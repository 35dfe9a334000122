"""The person's input: where the measured joints of each tick come from.

* :class:`SimulatedPerson` (``--input sim``): the config's simulated participant
  (``leader.type: simulated-human``) sees the chain shown and moves its joints; a dry run,
  and what the tests use. Its velocities are integrated exactly as :func:`pinfollow.simulate`
  integrates them, so a block run with it records what ``pinfollow experiment`` computes.
* :class:`LslJointAngles` (``--input lsl``, a stream whose channel labels are ``q.<joint>``:
  an IMU suit, an exoskeleton's encoders): the newest sample of the stream;
* :class:`ReplayedJointAngles` (``--input FILE.csv`` of ``t, q.<joint>``): a recorded
  joint-angle file in real time;
* markers (a live ``Mocap`` stream, a recorded C3D/XDF/CSV trial) through the marker IK:
  :mod:`pinfollow.study.markers`.

Every input gives, at each tick, its newest :class:`Reading` (``None`` before the first)
and keeps what it received for the session's raw record.
"""

from __future__ import annotations

import csv
import math
import os
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import PinfollowError
from ..mocap.trial import MarkerTrial
from ..sim.loop import leader_command
from ..sim.scenario import Scenario

#: Silence of a live input after which the follower is held and the operator told [s].
DEFAULT_INPUT_TIMEOUT = 0.5


@dataclass
class Reading:
    """The newest sample of an input.

    Attributes:
        q: The person's configuration (nq,); coordinates the input does not measure keep
            the config's initial values.
        received: When it arrived [s, ``time.perf_counter``].
        stamp: Its own timestamp [s] (the LSL clock for a stream).
        count: How many samples the input has received so far.
        occluded: Names of markers missing in it.
        residual: The marker IK's RMS residual [m] (NaN without markers).
        held: The seen markers did not determine the joints: ``q`` is the last pose held.
    """

    q: np.ndarray
    received: float
    stamp: float
    count: int
    occluded: tuple[str, ...] = ()
    residual: float = math.nan
    held: bool = False


class PersonInput(ABC):
    """Where the person's joints come from (see the module docstring).

    Attributes:
        name: What ``--input`` named (``sim``, ``lsl``, a file).
        simulated: The person is the config's simulated participant.
        measured: The joints the input measures (names).
        has_markers: The input is markers through the marker IK (the operator's page shows
            their quality).
    """

    name = "input"
    simulated = False
    measured: tuple[str, ...] = ()
    has_markers = False

    def begin_block(self, scenario: Scenario, q0: np.ndarray) -> None:  # noqa: B027
        """A block starts with ``scenario`` (its condition), the chain at ``q0``."""

    @abstractmethod
    def latest(self) -> Reading | None:
        """The newest sample, or ``None`` before the first."""

    def plan(self, q: np.ndarray, x_d: np.ndarray, t: float) -> np.ndarray | None:
        """A simulated person's leader velocities at the chain ``q`` (l,); ``None`` for a live one."""
        return None

    def advance(self, q: np.ndarray, qdot: np.ndarray, dt: float) -> None:  # noqa: B027
        """A simulated person moves with the tick's velocities ``qdot`` (nv) for ``dt`` [s]."""

    def raw(self) -> tuple[list[str], np.ndarray, np.ndarray]:
        """What it received since the block began: column names, times [s] and values."""
        return [], np.zeros(0), np.zeros((0, 0))

    def raw_markers(self) -> MarkerTrial | None:
        """The markers received since the block began (a marker input), else ``None``."""
        return None

    @property
    def ended(self) -> bool:
        """A recorded input replayed past its last sample (no sample will come)."""
        return False

    def close(self) -> None:  # noqa: B027
        """Release the input's resources."""


class SimulatedPerson(PersonInput):
    """The config's simulated participant, moving in step with the loop.

    At tick ``k`` it plans with the chain shown (``leader.command``, kept to its speed
    caps as the simulation keeps it), and after the follower's command it moves:
    ``q_{k+1} = integrate(q_k, q̇_k·dt)`` on the joints it moves.
    """

    name = "sim"
    simulated = True

    def __init__(self) -> None:
        self._scenario: Scenario | None = None
        self._q: np.ndarray | None = None
        self._count = 0

    def begin_block(self, scenario: Scenario, q0: np.ndarray) -> None:  # noqa: D102
        from ..leaders.simulated_human import SimulatedHuman

        if not isinstance(scenario.leader, SimulatedHuman):
            raise PinfollowError(
                "--input sim needs the config's simulated participant: set leader.type: "
                "simulated-human (the bundled config 'experiment_3link' is one)"
            )
        self._scenario = scenario
        self.measured = tuple(scenario.partition.leader_names)
        scenario.leader.reset()
        self._q = np.array(q0, dtype=float)
        self._count += 1
        caps = scenario.leader_speed_limit
        self._caps = None if caps is None else [float(c) for c in caps]
        self._shape = (scenario.partition.n_leader,)

    def latest(self) -> Reading | None:  # noqa: D102
        if self._q is None:
            return None
        now = time.perf_counter()
        return Reading(self._q.copy(), now, now, self._count)

    def plan(self, q: np.ndarray, x_d: np.ndarray, t: float) -> np.ndarray | None:  # noqa: D102
        assert self._scenario is not None
        u, _ = leader_command(self._scenario.leader, q, x_d, t, self._shape, self._caps)
        return u

    def advance(self, q: np.ndarray, qdot: np.ndarray, dt: float) -> None:  # noqa: D102
        assert self._scenario is not None
        self._q = pin.integrate(self._scenario.robot.model, q, qdot * dt)
        self._count += 1


@dataclass
class _Received:
    times: list[float] = field(default_factory=list)
    values: list[np.ndarray] = field(default_factory=list)


class LslJointAngles(PersonInput):
    """Joint angles from an LSL stream whose channel labels are ``q.<joint>``.

    A thread pulls the stream's samples as they come and keeps the newest (and all of
    them for the raw record); the loop reads the newest at its own rate.

    Args:
        model: The config's model (the joints the labels must name).
        q0: The configuration the unmeasured coordinates keep.
        stream_name: The stream's name (``None``: the first stream with ``q.`` labels).
        timeout: How long to look for the stream [s].
    """

    name = "lsl"

    def __init__(
        self, model: pin.Model, q0: np.ndarray, stream_name: str | None = None, timeout: float = 5.0
    ):
        from ..bridge.lsl_local import lsl_library

        lsl = lsl_library()
        infos = lsl.resolve_streams(wait_time=min(timeout, 2.0)) if stream_name is None else (
            lsl.resolve_byprop("name", stream_name, 1, timeout)
        )  # fmt: skip
        chosen = None
        for info in infos:
            inlet = lsl.StreamInlet(info, max_buflen=2, recover=True)
            labels = channel_labels(inlet.info(2.0))
            if labels and all(lb.startswith("q.") for lb in labels):
                chosen = (info, inlet, labels)
                break
        if chosen is None:
            seen = ", ".join(f"{i.name()} ({i.type()})" for i in infos) or "none"
            want = f"named {stream_name!r} " if stream_name else ""
            raise PinfollowError(
                f"--input lsl: no LSL stream {want}with channel labels q.<joint> found within "
                f"{timeout:g} s (streams seen: {seen})"
            )
        info, self._inlet, labels = chosen
        self.stream = info.name()
        self.labels = labels
        self._columns = _joint_columns(model, labels, f"LSL stream {self.stream!r}")
        self.measured = tuple(lb[2:] for lb in labels)
        self._q0 = np.array(q0, dtype=float)
        self._lock = threading.Lock()
        self._newest: Reading | None = None
        self._received = _Received()
        self._count = 0
        self._stop = threading.Event()
        self._inlet.open_stream(2.0)
        self._thread = threading.Thread(target=self._pull, name="study-lsl-input", daemon=True)
        self._thread.start()

    def _pull(self) -> None:
        while not self._stop.is_set():
            try:
                chunk, stamps = self._inlet.pull_chunk(timeout=0.05)
            except Exception:  # noqa: BLE001 (pylsl's LostError: the stream is gone)
                time.sleep(0.05)
                continue
            if not stamps:
                continue
            now = time.perf_counter()
            with self._lock:
                for values, stamp in zip(chunk, stamps, strict=True):
                    row = np.asarray(values, dtype=float)
                    self._received.times.append(float(stamp))
                    self._received.values.append(row)
                self._count += len(stamps)
                row = np.asarray(chunk[-1], dtype=float)
                if np.all(np.isfinite(row)):
                    q = self._q0.copy()
                    q[self._columns] = row
                    self._newest = Reading(q, now, float(stamps[-1]), self._count)

    def latest(self) -> Reading | None:  # noqa: D102
        with self._lock:
            return self._newest

    def begin_block(self, scenario: Scenario, q0: np.ndarray) -> None:  # noqa: D102
        with self._lock:
            self._received = _Received()

    def raw(self) -> tuple[list[str], np.ndarray, np.ndarray]:  # noqa: D102
        with self._lock:
            times = np.asarray(self._received.times)
            values = (
                np.vstack(self._received.values)
                if self._received.values
                else np.zeros((0, len(self.labels)))
            )
        return list(self.labels), times, values

    def close(self) -> None:  # noqa: D102
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._inlet.close_stream()


def channel_labels(info: Any) -> list[str]:
    """The channel labels of an LSL stream's description (``<desc><channels><channel>``)."""
    labels = []
    ch = info.desc().child("channels").child("channel")
    while not ch.empty():
        labels.append(str(ch.child_value("label")))
        ch = ch.next_sibling()
    return labels


def _joint_columns(model: pin.Model, labels: Sequence[str], where: str) -> np.ndarray:
    """Configuration indices of ``q.<joint>`` labels (one-coordinate joints).

    Raises:
        PinfollowError: A label that names no joint of one coordinate.
    """
    from ..errors import suggest

    names = [str(model.names[j]) for j in range(1, model.njoints)]
    out = []
    for label in labels:
        joint = label[2:]
        if not model.existJointName(joint) or model.joints[model.getJointId(joint)].nq != 1:
            raise PinfollowError(
                f"{where}: channel {label!r} names no joint of the config's model with one "
                f"coordinate.{suggest(joint, names)} Joints: {', '.join(names)}"
            )
        out.append(model.joints[model.getJointId(joint)].idx_q)
    return np.asarray(out, dtype=int)


class ReplayedJointAngles(PersonInput):
    """A recorded CSV of ``t`` and ``q.<joint>`` columns, replayed in real time.

    Each block replays the file from its first row: at ``s`` seconds into the block the
    newest sample is the last row with ``t − t₀ ≤ s``. After the last row no new sample
    comes: the input stops, as a live one would.

    Args:
        path: The CSV file (``pinfollow ik``'s trajectory.csv is one).
        model: The config's model.
        q0: The configuration the unmeasured coordinates keep.

    Raises:
        PinfollowError: Unreadable, no ``t`` column, a column that names no joint, not a
            finite number, times not increasing.
    """

    def __init__(self, path: str | os.PathLike[str], model: pin.Model, q0: np.ndarray):
        self.name = str(path)
        path = Path(path)
        try:
            with open(path, newline="") as fh:
                rows = list(csv.reader(fh))
        except (OSError, UnicodeDecodeError) as exc:
            raise PinfollowError(f"--input {path}: cannot read it ({exc})") from None
        if len(rows) < 3 or "t" not in rows[0]:
            raise PinfollowError(
                f"--input {path}: expected a CSV whose header has t and q.<joint> columns "
                "and at least two rows"
            )
        header = rows[0]
        labels = [h for h in header if h.startswith("q.")]
        if not labels:
            raise PinfollowError(
                f"--input {path}: no q.<joint> column (header: {', '.join(header)})"
            )
        cols = [header.index("t")] + [header.index(h) for h in labels]
        try:
            data = np.array([[float(r[c]) for c in cols] for r in rows[1:] if r], dtype=float)
        except (ValueError, IndexError) as exc:
            raise PinfollowError(f"--input {path}: a row that is not numbers ({exc})") from None
        if not np.all(np.isfinite(data)):
            bad = int(np.argwhere(~np.isfinite(data))[0][0]) + 2
            raise PinfollowError(f"--input {path}: line {bad}: not a finite number")
        if np.any(np.diff(data[:, 0]) <= 0):
            raise PinfollowError(f"--input {path}: the times in column t must increase")
        self.labels = labels
        self._columns = _joint_columns(model, labels, f"--input {path}")
        self.measured = tuple(lb[2:] for lb in labels)
        self._t = data[:, 0] - data[0, 0]
        self._values = data[:, 1:]
        self._q0 = np.array(q0, dtype=float)
        self._start: float | None = None
        self._used = 0

    def begin_block(self, scenario: Scenario, q0: np.ndarray) -> None:  # noqa: D102
        self._start = time.perf_counter()
        self._used = 0

    def latest(self) -> Reading | None:  # noqa: D102
        if self._start is None:
            return None
        s = time.perf_counter() - self._start
        i = int(np.searchsorted(self._t, s, side="right")) - 1
        if i < 0:
            return None
        self._used = max(self._used, i + 1)
        q = self._q0.copy()
        q[self._columns] = self._values[i]
        return Reading(q, self._start + float(self._t[i]), float(self._t[i]), i + 1)

    @property
    def ended(self) -> bool:  # noqa: D102
        return self._start is not None and time.perf_counter() - self._start > self._t[-1]

    def raw(self) -> tuple[list[str], np.ndarray, np.ndarray]:  # noqa: D102
        n = self._used
        return list(self.labels), self._t[:n].copy(), self._values[:n].copy()
