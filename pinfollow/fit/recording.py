"""Recordings of one person: a run folder (``trajectory.csv`` + ``config.yaml``), validated.

A recording is what ``pinfollow run``, ``device`` and ``serve`` write: ``trajectory.csv``
(``t``, ``q.<joint>``, ``xd.<axis>``, ...) and the ``config.yaml`` it was recorded under.
A lab's own recording is a ``trajectory.csv`` in the same columns beside a hand-written
``config.yaml``; the least that file needs is the condition::

    follower:
      type: intent-filter     # centralized (HC), intent-filter (PC), fixed (FE), ...

Everything the ``config.yaml`` leaves out is taken from the config given to ``pinfollow
fit``. What the recording must hold (checked here; each failure is a
:class:`RecordingError` naming the file and what is wrong):

* ``t`` [s], uniformly spaced by the config's ``simulation.dt`` (within 0.1 %);
* ``q.<joint>`` for every leader and follower joint [rad]; any other ``q.`` column must
  be a joint of the config's model or one it locks (such columns are ignored);
* ``xd.<axis>`` for every task axis [m] (the target shown at each row);
* ``x.<axis>`` is optional; when present it must agree with the config model's forward
  kinematics at the recorded ``q`` within :data:`FK_TOLERANCE` (else: a recording of
  another model);
* finite numbers only, at least :data:`MIN_DURATION` seconds.

The recording's ``config.yaml`` is read for the condition only: its ``leader.participant``
(the person's parameters, which the fit identifies) and ``leader.type`` are ignored, its
``model`` must describe the same model as the fit's config.
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..batch.experiment import CONDITIONS
from ..errors import (
    IncompleteRunError,
    OutputError,
    PinfollowError,
    RecordingError,
    listing,
    shown,
    suggest,
)
from ..files.csvtable import read_numeric_csv
from ..sim import outputs

#: Largest distance between a recorded ``x`` and the config model's forward kinematics [m].
FK_TOLERANCE = 0.01
#: Shortest recording [s].
MIN_DURATION = 2.0
#: Allowed deviation of a recorded time step from ``simulation.dt``, relative.
DT_TOLERANCE = 1e-3
#: The condition of each follower type (the experiment's names, section V).
CONDITION_OF_FOLLOWER = {overrides["follower.type"]: name for name, overrides in CONDITIONS.items()}


@dataclass(frozen=True)
class Recording:
    """One validated recording.

    Attributes:
        folder: The run folder.
        condition: ``HC``, ``PC``, ``FE``, ``SS``, ``PC-S`` or ``PC-N``.
        config: The condition's config: the fit's config with the recording's
            ``config.yaml`` merged in (leader ``simulated-human``, without a participant).
        t: Times ``k·dt`` of the rows (K,) [s], from 0.
        q: Configurations of the config's model at each row (K × nq).
        x_d: The target at each row (K × m) [m].
        dt: The time step [s].
    """

    folder: Path
    condition: str
    config: dict[str, Any]
    t: np.ndarray
    q: np.ndarray
    x_d: np.ndarray
    dt: float

    @property
    def duration(self) -> float:
        """Length of the recording [s]."""
        return float(self.t[-1])

    def targets(self) -> tuple[np.ndarray, float | None]:
        """The distinct consecutive targets (G × m), and how long each was held [s].

        The hold time is ``None`` when the targets were not held for equal times (all
        but the last, which may be cut short).
        """
        change = np.flatnonzero(np.any(np.diff(self.x_d, axis=0) != 0, axis=1)) + 1
        starts = np.r_[0, change]
        targets = self.x_d[starts]
        if starts.size == 1:
            return targets, self.duration
        holds = np.diff(starts) * self.dt
        if np.ptp(holds) > 0.5 * self.dt:
            return targets, None
        return targets, float(np.round(np.mean(holds) / self.dt) * self.dt)


def _error(path: Path, problem: str) -> RecordingError:
    return RecordingError(f"{path}: {problem}")


def _folder_of(path: str | os.PathLike[str]) -> Path:
    """The run folder a recording argument names (a folder, or its ``trajectory.csv``)."""
    p = Path(path)
    if p.name == outputs.TRAJECTORY and p.is_file():
        p = p.parent
    return Path(os.path.realpath(p))


def check_recordings(run_dirs: Sequence[str | os.PathLike[str]]) -> None:
    """Refuse a recording given twice (by any path to it): it would count twice.

    Raises:
        RecordingError: Naming both arguments.
    """
    seen: dict[Path, str] = {}
    for arg in run_dirs:
        real = _folder_of(arg)
        if real in seen:
            raise RecordingError(
                f"{os.fspath(arg)}: the same recording as {seen[real]} (both are {real}); "
                "give each recording once"
            )
        seen[real] = os.fspath(arg)


def check_fit_out(
    out: str | os.PathLike[str], run_dirs: Sequence[str | os.PathLike[str]], key: str = "--out"
) -> Path:
    """Check, before the fit runs, that its results can be written at ``out``.

    Raises:
        OutputError: ``out`` is a recording or lies inside one (the fit's folder would
            change a recording), or cannot be written (:func:`pinfollow.sim.outputs.check_out`).
    """
    real = Path(os.path.realpath(out))
    for arg in run_dirs:
        rec = _folder_of(arg)
        if real == rec or rec in real.parents:
            raise OutputError(
                f"is {'the' if real == rec else 'inside the'} recording {os.fspath(arg)}; "
                "the fit writes its results beside the recordings, never into one",
                Path(out),
                key,
            )
    return outputs.check_out(out, key, kind=outputs.FIT)


def read_run_folder(
    folder: str | os.PathLike[str], config: Mapping[str, Any], base_dir: str | os.PathLike[str]
) -> Recording:
    """Read and check one recording against the fit's config.

    Args:
        folder: The run folder (``trajectory.csv`` and ``config.yaml``).
        config: The fit's config mapping.
        base_dir: Where the config's relative paths resolve.

    Raises:
        RecordingError: A missing or unreadable file, a config.yaml that does not name the
            condition or describes another model, missing or unknown columns, NaNs, a
            recording too short, a time step that is not the config's.
    """
    from ..config import build_scenario, read_yaml
    from ..errors import ConfigError

    folder = Path(folder)
    if folder.is_file() and folder.name == outputs.TRAJECTORY:
        folder = folder.parent
    if not folder.is_dir():
        raise _error(
            folder,
            f"not a run folder (expected a folder with {outputs.TRAJECTORY} and {outputs.CONFIG})",
        )
    try:
        # the run-folder rule: a failed, killed or unfinished run (INCOMPLETE, metrics.json
        # status "failed", a staging folder) is no recording
        outputs.check_complete(folder)
    except IncompleteRunError as exc:
        raise RecordingError(f"{exc}; the fit reads complete runs only") from None
    csv_path, cfg_path = folder / outputs.TRAJECTORY, folder / outputs.CONFIG
    for p in (csv_path, cfg_path):
        if not p.is_file():
            raise _error(
                p,
                f"missing: a recording is a folder with {outputs.TRAJECTORY} and {outputs.CONFIG}",
            )
    try:
        own = read_yaml(cfg_path)
    except ConfigError as exc:
        raise RecordingError(str(exc)) from None
    condition, merged = _condition_config(cfg_path, own, config)

    try:
        scenario = build_scenario(merged, base_dir=base_dir)
    except PinfollowError as exc:
        raise _error(
            cfg_path, f"the condition it names does not build with the fit's config: {exc}"
        ) from None
    model = scenario.robot.model
    if isinstance(own.get("model"), Mapping):
        _check_same_model(cfg_path, own, folder, model)
    dt = float(scenario.dt)
    t, q, x, x_d = _read_table(csv_path, scenario, config)
    steps = np.diff(t)
    bad = np.flatnonzero(np.abs(steps - dt) > DT_TOLERANCE * dt)
    if bad.size:
        k = int(bad[0])
        uniform = np.ptp(steps) <= DT_TOLERANCE * dt
        what = (
            f"its time step is {steps[k]:.6g} s, the config's simulation.dt is {dt:g} s "
            "(resample the recording or set simulation.dt)"
            if uniform
            else f"times are not uniformly spaced by simulation.dt = {dt:g} s "
            f"(rows {k + 2}-{k + 3} are {steps[k]:.6g} s apart)"
        )
        raise _error(csv_path, what)
    if t[-1] - t[0] < MIN_DURATION:
        raise _error(
            csv_path,
            f"too short: {t[-1] - t[0]:.3g} s of samples ({t.size} rows); the fit needs at "
            f"least {MIN_DURATION:g} s",
        )
    if x is not None:
        _check_kinematics(csv_path, scenario, q, x)
    times = np.arange(t.size) * dt
    merged["simulation"] = {**(merged.get("simulation") or {}), "dt": dt}
    return Recording(folder, condition, merged, times, q, x_d, dt)


def _condition_config(
    cfg_path: Path, own: Mapping[str, Any], config: Mapping[str, Any]
) -> tuple[str, dict[str, Any]]:
    """The condition a recording's config.yaml names, and the fit's config with it merged in."""
    fol = own.get("follower")
    ftype = fol.get("type") if isinstance(fol, Mapping) else None
    if ftype is None:
        raise _error(
            cfg_path,
            "does not name the condition: it needs follower.type, one of "
            + ", ".join(f"{t} ({c})" for t, c in CONDITION_OF_FOLLOWER.items()),
        )
    if ftype not in CONDITION_OF_FOLLOWER:
        raise _error(
            cfg_path,
            f"follower.type {ftype!r} is not a condition the fit knows."
            f"{suggest(str(ftype), CONDITION_OF_FOLLOWER)} "
            f"Conditions: " + ", ".join(f"{t} ({c})" for t, c in CONDITION_OF_FOLLOWER.items()),
        )
    condition = CONDITION_OF_FOLLOWER[ftype]
    merged = copy.deepcopy(dict(config))
    for section, value in own.items():
        if section in ("model", "name", "description", "leader", "fit"):
            continue
        if isinstance(value, Mapping) and isinstance(merged.get(section), Mapping):
            merged[section] = _deep_merge(merged[section], value)
        else:
            merged[section] = copy.deepcopy(value)
    lead = own["leader"] if isinstance(own.get("leader"), Mapping) else {}
    assumes = lead.get("assumes") or CONDITIONS[condition]["leader.assumes"]
    base_lead = dict(merged.get("leader") or {})
    base_lead.pop("recording", None)
    base_lead.pop("participant", None)
    merged["leader"] = {**base_lead, "type": "simulated-human", "assumes": assumes}
    if condition == "SS" and not (merged.get("follower") or {}).get("synergy"):
        raise _error(
            cfg_path, "an SS recording needs follower.synergy (in it or in the fit's config)"
        )
    return condition, merged


def _deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _check_same_model(
    cfg_path: Path, own: Mapping[str, Any], folder: Path, model: pin.Model
) -> None:
    """The model a recording's config.yaml names must be the fit config's (joints and placements)."""
    from ..config.model import build_robot
    from ..config.reader import Reader

    try:
        robot, _ = build_robot(Reader({"model": own["model"]}, str(cfg_path)), folder, False)
    except PinfollowError as exc:
        raise _error(cfg_path, f"its model cannot be loaded: {exc}") from None
    other = robot.model
    mine, theirs = [str(n) for n in model.names[1:]], [str(n) for n in other.names[1:]]
    if mine != theirs:
        diff = sorted(set(theirs) ^ set(mine))
        raise _error(
            cfg_path,
            "a recording of another model: its joints differ from the config's "
            f"(only in one of them: {', '.join(diff[:8]) or 'the order'})",
        )
    for jid in range(1, model.njoints):
        if not model.jointPlacements[jid].isApprox(other.jointPlacements[jid], 1e-9):
            raise _error(
                cfg_path,
                f"a recording of another model: joint {mine[jid - 1]!r} sits elsewhere than in "
                "the config's model (different link lengths or axes)",
            )
    for fid in range(model.nframes):
        name = model.frames[fid].name
        if other.existFrame(name):
            f2 = other.frames[other.getFrameId(name)]
            if not model.frames[fid].placement.isApprox(f2.placement, 1e-9):
                raise _error(
                    cfg_path,
                    f"a recording of another model: frame {name!r} sits elsewhere than in the "
                    "config's model",
                )


def _read_table(
    path: Path, scenario: Any, config: Mapping[str, Any]
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """Times, configurations, recorded task positions (or None) and targets of a trajectory.csv."""
    model = scenario.robot.model
    try:
        header, table = read_numeric_csv(path, what="recording")
    except PinfollowError as exc:  # a binary file, a huge line, a field not a number, ...
        raise RecordingError(str(exc)) from None
    if table.shape[0] < 2:
        raise _error(path, "too short: a recording needs a header and at least two rows")
    col = {h: i for i, h in enumerate(header)}
    if len(col) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise _error(path, f"column(s) named twice: {listing(dup)}")
    if "t" not in col:
        raise _error(path, "missing column 't' (time [s])")
    joints = [str(n) for n in model.names[1:]]
    locked = set((config.get("model") or {}).get("locked") or {})
    for h in header:
        if not h.startswith("q."):
            continue
        name = h[2:]
        base = name.rsplit(".", 1)[0] if "." in name and name not in joints else name
        if base not in joints and base not in locked:
            raise _error(
                path,
                f"column {shown(h)}: a joint the config does not have.{suggest(base, joints)} "
                f"The config's joints: {', '.join(joints)}",
            )
    part = scenario.partition
    active = [*part.leader_names, *part.follower_names]
    for name in active:
        jid = model.getJointId(name)
        if model.joints[jid].nq != 1 or model.joints[jid].nv != 1:
            raise _error(
                path,
                f"joint {name!r} has more than one coordinate; the fit needs one-coordinate joints",
            )
    axes = list(scenario.task.axes)
    missing = [f"q.{n}" for n in active if f"q.{n}" not in col]
    missing += [f"xd.{a}" for a in axes if f"xd.{a}" not in col]
    if missing:
        raise _error(
            path,
            f"missing column(s) {', '.join(missing)} (the fit needs t, q.<joint> of every "
            "leader and follower joint and xd.<axis> of every task axis)",
        )
    q_cols = {n: col[f"q.{n}"] for n in joints if f"q.{n}" in col}
    x_cols = [col[f"x.{a}"] for a in axes] if all(f"x.{a}" in col for a in axes) else None
    wanted = ["t", *(f"q.{n}" for n in q_cols), *(f"xd.{a}" for a in axes)]
    if x_cols is not None:
        wanted += [f"x.{a}" for a in axes]
    idx = [col[w] for w in wanted]
    data = table[:, idx]
    bad = ~np.isfinite(data)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        n_bad = int(bad.any(axis=1).sum())
        raise _error(
            path,
            f"row {r + 2}, column {wanted[c]!r}: not a finite number (NaN or inf; {n_bad} "
            "row(s) in all); the fit needs complete rows",
        )
    t = data[:, 0]
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise _error(path, f"times must increase (rows {k + 2} and {k + 3})")
    q = np.tile(np.asarray(scenario.q0, dtype=float), (t.size, 1))
    for c, name in enumerate(q_cols, start=1):
        jid = model.getJointId(name)
        q[:, model.joints[jid].idx_q] = data[:, c]
    m = len(axes)
    start = 1 + len(q_cols)
    x_d = data[:, start : start + m]
    x = data[:, start + m : start + 2 * m] if x_cols is not None else None
    return t, q, x, x_d


def _check_kinematics(path: Path, scenario: Any, q: np.ndarray, x: np.ndarray) -> None:
    """A recorded x must be the config model's hand position at the recorded q."""
    model = scenario.robot.model
    data = model.createData()
    fid, rows = scenario.task.frame_id, scenario.task.axis_index
    step = max(1, q.shape[0] // 400)  # a few hundred rows tell another model apart
    worst, at = 0.0, 0
    for k in range(0, q.shape[0], step):
        pin.framesForwardKinematics(model, data, q[k])
        d = float(np.linalg.norm(data.oMf[fid].translation[rows] - x[k]))
        if d > worst:
            worst, at = d, k
    if not math.isfinite(worst) or worst > FK_TOLERANCE:
        raise _error(
            path,
            f"a recording of another model: the recorded x differs from the config model's "
            f"hand position at the recorded q by {worst:.3g} m (row {at + 2}; tolerance "
            f"{FK_TOLERANCE:g} m). Check the model, or drop the x columns",
        )
