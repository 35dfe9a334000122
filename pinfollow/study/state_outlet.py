"""The session's state on LSL: the outlet ``NAME-state`` (type ``pinfollow.state``).

One sample per tick of the session's loop, so LabRecorder records the session beside the
motion capture and EMG, and a second program can follow it. Channels (float64), labelled
in the stream's description (``<desc><channels><channel>``: ``label``, ``unit``,
``type``):

* ``target.<axis>`` [m]: the target shown (NaN while none is);
* ``x.<axis>`` [m]: the hand of the chain shown;
* ``q.<joint>`` [rad or m]: every coordinate of the chain shown;
* ``condition`` (code: the index of the condition in ``<pinfollow><conditions>``, −1 while
  none runs), ``block`` (1, 2, …; 0 outside blocks), ``phase`` (0 idle, 1 training, 2
  trial, 3 rest, 4 validation, 5 paused, 6 held), ``target_index`` (1…G, 0 outside).

The sample's timestamp is the LSL clock when the command was computed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..bridge.lsl_local import ensure_relay, lsl_library

STATE_TYPE = "pinfollow.state"
#: Codes of the ``phase`` channel.
PHASES = {"idle": 0, "training": 1, "trial": 2, "rest": 3, "validation": 4, "paused": 5, "held": 6}


def state_labels(axes: Sequence[str], q_names: Sequence[str]) -> list[tuple[str, str, str]]:
    """``(label, unit, type)`` of every channel of the state stream, in order."""
    out = [(f"target.{a}", "m", "PositionTarget") for a in axes]
    out += [(f"x.{a}", "m", "Position") for a in axes]
    out += [(name, "rad or m", "JointAngle") for name in q_names]
    out += [
        ("condition", "code", "Code"),
        ("block", "index", "Code"),
        ("phase", "code", "Code"),
        ("target_index", "index", "Code"),
    ]
    return out


class StateOutlet:
    """Publishes the state of every tick as one LSL sample.

    Args:
        name: Stream name prefix (the stream is ``NAME-state``).
        axes: The task's axes.
        q_names: The coordinate columns (``q.<joint>``).
        conditions: The session's conditions (their codes are their indices).
        rate_hz: The loop's rate (the stream's nominal rate) [Hz].
        participant: The participant ID (in the description and the source id).
    """

    def __init__(
        self,
        name: str,
        axes: Sequence[str],
        q_names: Sequence[str],
        conditions: Sequence[str],
        rate_hz: float,
        participant: str,
    ):
        lsl = lsl_library()
        self._lsl = lsl
        self.name = f"{name}-state"
        self.labels = state_labels(axes, q_names)
        self.conditions = list(conditions)
        self.m = len(axes)
        self.nq = len(q_names)
        n = len(self.labels)
        info = lsl.StreamInfo(
            self.name, STATE_TYPE, n, float(rate_hz), lsl.cf_double64,
            f"{name}-state-{participant}",
        )  # fmt: skip
        desc = info.desc()
        meta = desc.append_child("pinfollow")
        meta.append_child_value("participant", participant)
        conds = meta.append_child("conditions")
        for i, c in enumerate(self.conditions):
            node = conds.append_child("condition")
            node.append_child_value("code", str(i))
            node.append_child_value("name", c)
        phases = meta.append_child("phases")
        for phase, code in PHASES.items():
            node = phases.append_child("phase")
            node.append_child_value("code", str(code))
            node.append_child_value("name", phase)
        channels = desc.append_child("channels")
        for label, unit, kind in self.labels:
            ch = channels.append_child("channel")
            ch.append_child_value("label", label)
            ch.append_child_value("unit", unit)
            ch.append_child_value("type", kind)
        self._outlet = lsl.StreamOutlet(info)
        self.relay = ensure_relay()
        self._sample = np.zeros(n)
        self.pushed = 0

    def clock(self) -> float:
        """The LSL clock [s]."""
        return float(self._lsl.local_clock())

    def push(
        self,
        target: np.ndarray | None,
        x: np.ndarray,
        q: np.ndarray,
        condition: str | None,
        block: int,
        phase: str,
        target_index: int,
        stamp: float | None = None,
    ) -> None:
        """Publish one tick (``stamp``: LSL clock [s]; default now)."""
        s, m, nq = self._sample, self.m, self.nq
        s[:m] = np.nan if target is None else target
        s[m : 2 * m] = x
        s[2 * m : 2 * m + nq] = q
        s[2 * m + nq] = self.conditions.index(condition) if condition in self.conditions else -1
        s[2 * m + nq + 1] = block
        s[2 * m + nq + 2] = PHASES[phase]
        s[2 * m + nq + 3] = target_index
        if stamp is None:
            self._outlet.push_sample(s)
        else:
            self._outlet.push_sample(s, stamp)
        self.pushed += 1

    def close(self) -> None:
        """Drop the outlet."""
        self._outlet = None

    @property
    def outlet(self) -> Any:
        """The pylsl outlet."""
        return self._outlet
