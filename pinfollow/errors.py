"""Exceptions raised on purpose by pinfollow.

Every error a user can cause (a bad config, an unknown name, an unreadable model, a
faulty measurement) is a :class:`PinfollowError`, so callers can catch them all at once
and the command line can print them without a traceback.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Iterable
from pathlib import Path

#: Most characters of a name (a joint, a frame, a file, a key, a value) a message echoes.
MAX_SHOWN_CHARS = 80


def shown(name: object, *, quoted: bool = True, limit: int = MAX_SHOWN_CHARS) -> str:
    """A name as a message echoes it: quoted (``repr``), cut after ``limit`` characters.

    Names come from files and configs a user may not have written: a 100 kB joint name
    is shown as its first characters and its length, ``'aaaa...' (100,000 characters)``.

    Args:
        name: The name (any object: its ``str``).
        quoted: Quote it as ``repr`` does (``'hip'``); else the bare text (for lists).
        limit: Characters kept.
    """
    text = str(name)
    if len(text) <= limit:
        return repr(text) if quoted else text
    head = repr(text[:limit]) if quoted else text[:limit]
    cut = f"{head[:-1]}...{head[-1]}" if quoted else f"{head}..."
    return f"{cut} ({len(text):,} characters)"


def suggest(name: str, valid: Iterable[str], n: int = 3) -> str:
    """Return a "did you mean" phrase for ``name`` among ``valid`` names, or ``""``."""
    names = list(valid)
    if len(str(name)) > MAX_SHOWN_CHARS * 4:  # nothing that long is meant as a valid name
        return ""
    close = difflib.get_close_matches(name, names, n=n, cutoff=0.5)
    if not close:
        return ""
    return " Did you mean " + " or ".join(shown(c) for c in close) + "?"


def listing(valid: Iterable[object], limit: int = 40) -> str:
    """Names for a message: the first ``limit``, each cut by :func:`shown`, and how many more."""
    names = list(valid)
    text = ", ".join(shown(n, quoted=False) for n in names[:limit])
    if len(names) > limit:
        text += f", ... ({len(names) - limit} more)"
    return text


class PinfollowError(Exception):
    """Base class of every error pinfollow raises on purpose."""


class PinfollowWarning(UserWarning):
    """Something that runs but deserves attention.

    A config that breaks an assumption of the paper's analysis, a URDF value read as
    another (``velocity="0"``), a target out of the chain's reach.
    """


class ConfigError(PinfollowError, ValueError):
    """A configuration value is missing, of the wrong type or out of range.

    Attributes:
        file: The config file, or ``None`` for a config given as a dict.
        key: Dotted path of the offending key (``"follower.alpha"``), or ``None``.
        problem: What is wrong and what was expected.
    """

    def __init__(self, problem: str, key: str | None = None, file: str | None = None):
        self.problem = problem
        self.key = key
        self.file = file
        where = []
        if file:
            where.append(str(file))
        if key:
            where.append(shown(key, quoted=False, limit=2 * MAX_SHOWN_CHARS))
        prefix = ": ".join(where)
        super().__init__(f"{prefix}: {problem}" if prefix else problem)

    def located(self, key: str | None = None, file: str | None = None) -> ConfigError:
        """Return a copy with the file and key filled in where they were unknown."""
        err = type(self)(self.problem, key=self.key or key, file=self.file or file)
        err.__cause__ = self.__cause__
        return err


class OutputError(PinfollowError, OSError):
    """An output file or folder cannot be written.

    A folder where a file is expected or the other way round, a path under a file, a
    read-only or full disk.

    Attributes:
        path: The file or folder.
        key: What named it (``--out``, ``--html``), or ``None``.
        problem: What is wrong.
    """

    def __init__(self, problem: str, path: str | os.PathLike[str], key: str | None = None):
        self.problem = problem
        self.path = Path(path)
        self.key = key
        where = f"{key} {self.path}" if key else str(self.path)
        super().__init__(f"{where}: {problem}")

    def __str__(self) -> str:
        return self.args[0]


class IncompleteRunError(PinfollowError):
    """A run folder does not hold a complete run (it failed, was killed, or is being written)."""


class ModelError(PinfollowError):
    """A robot model cannot be found, read or built."""


class UnknownJointError(PinfollowError, KeyError):
    """A joint name is not in the model.

    Attributes:
        name: The unknown name.
        valid: The joint names of the model.
    """

    def __init__(self, name: str, valid: Iterable[str], what: str = "joint"):
        self.name = name
        self.valid = list(valid)
        self.message = (
            f"unknown {what} {shown(name)}.{suggest(name, self.valid)} "
            f"Valid {what}s: {listing(self.valid)}"
        )
        super().__init__(self.message)

    def __str__(self) -> str:
        return self.message


class UnknownFrameError(UnknownJointError):
    """A frame name is not in the model."""

    def __init__(self, name: str, valid: Iterable[str]):
        super().__init__(name, valid, what="frame")


class PartitionError(PinfollowError, ValueError):
    """The leader/follower split of the joints is not valid."""


class MeasurementError(PinfollowError, ValueError):
    """A measurement given to a real-time follower cannot be used."""


class ClusterError(PinfollowError):
    """A cluster cannot be used: Dask missing, no scheduler, no worker, other versions."""


class AgentTypeError(PinfollowError):
    """An agent type cannot be found, imported or used (the message says why)."""


class RecordingError(PinfollowError):
    """A recording cannot be used for the fit (the message names the file and the problem)."""


class ViewerUnavailableError(PinfollowError, ImportError):
    """The viewer's optional dependencies are not installed."""


class ViewerError(PinfollowError, RuntimeError):
    """The viewer server cannot be started, reached or stopped."""


class PacketError(PinfollowError):
    """A datagram that is not a valid message.

    Attributes:
        kind: Its class, one of :data:`PACKET_FAULTS`.
    """

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


class InputChangedError(PinfollowError):
    """A file a run reads changed after the run was named (its record would not match)."""


class EnvironmentMismatchError(PinfollowError):
    """A worker computes with other code or other package versions than the client."""


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM (handled as Ctrl-C)."""
