"""The experiment protocol of the paper (section V, fig. 5) with simulated participants.

Each participant (drawn by :func:`pinfollow.agents.human.draw_participants`) runs the config's
target sequence under every condition:

* HC: the participant moves all three joints (centralized, eq. 4 with its own W);
* FE: the elbow is fixed (at its initial value, π/6 in the paper's protocol);
* SS: a shoulder-elbow synergy ``q̇₃ = q̇₂``;
* PC: the proposed follower (eq. 6); PC-S: without its null-space term;
  PC-N: without its synergy term (``v_F = 0``);
* and, when the config's own follower is none of these (a user's class named by its
  import path, ``follower.type: package.module:Class``), that follower as one more
  condition, named by its class's ``type_name`` or class name, run with the config's own
  ``leader.assumes`` (default ``paper``). The paper's conditions then run without the
  parameters only that class declares.

In FE and SS the participant knows the condition and plans with it (the paper trained
its participants on each condition): ``leader.assumes: aware``. The paper's four metrics
(hip utilization as ``mean_abs_q.hip`` and ``mean_abs_qdot.hip``, on another model those
of its first leader joint; distance error, time to reach, path deviation) are written per
condition and participant, and as a percentage of the same participant's HC value, with
box plots like fig. 5.
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import csv
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..agents.human import Participant, draw_participants
from ..agents.registry import declared_parameters
from ..config import apply_overrides, follower_class
from ..errors import ConfigError, PinfollowError
from ..files.atomic import atomic_open
from ..followers.registry import FOLLOWERS
from ..models.bundled import resolve_config
from ..sim import outputs
from .executors import DEFAULT_CLUSTER_TIMEOUT
from .sweep import read_config_source, run_points

#: Config overrides of each condition of section V (the paper's order).
CONDITIONS: dict[str, dict[str, Any]] = {
    "HC": {"follower.type": "centralized", "leader.assumes": "paper"},
    "FE": {"follower.type": "fixed", "leader.assumes": "aware"},
    "SS": {
        "follower.type": "linear-synergy",
        "follower.synergy": {"elbow": {"shoulder": 1.0}},
        "leader.assumes": "aware",
    },
    "PC": {"follower.type": "intent-filter", "leader.assumes": "paper"},
    "PC-S": {"follower.type": "synergy-only", "leader.assumes": "paper"},
    "PC-N": {"follower.type": "nullspace-only", "leader.assumes": "paper"},
}


def fig5_metrics(first_leader: str) -> dict[str, str]:
    """The paper's metrics of fig. 5, with their labels and units.

    The paper's "hip utilization" is the use of its first leader joint, the hip (q1):
    on another model, that of the config's first leader joint
    (``mean_abs_q.<joint>`` [rad], ``mean_abs_qdot.<joint>`` [rad/s]).
    """
    return {
        f"mean_abs_q.{first_leader}": f"{first_leader} utilization |q1| [rad]",
        f"mean_abs_qdot.{first_leader}": f"{first_leader} utilization |q1'| [rad/s]",
        "distance_error": "distance error [m]",
        "time_to_reach": "time to reach [s]",
        "path_deviation": "deviation from straight line [m/s]",
    }


#: The metrics of fig. 5 on the paper's arm (its first leader joint is the hip).
FIG5_METRICS: dict[str, str] = fig5_metrics("hip")


@dataclass
class ExperimentResult:
    """Metrics of every (condition, participant) run.

    Attributes:
        rows: ``{"condition", "participant", <metric>: value, ...}`` per run.
        percent: The same rows with each fig. 5 metric as % of the participant's HC value.
        participants: The participants, in order.
        seconds: Wall-clock time [s].
        metrics: The fig. 5 metrics of this model, with their labels (:func:`fig5_metrics`).
    """

    rows: list[dict[str, Any]] = field(default_factory=list)
    percent: list[dict[str, Any]] = field(default_factory=list)
    participants: list[Participant] = field(default_factory=list)
    seconds: float = 0.0
    metrics: dict[str, str] = field(default_factory=lambda: dict(FIG5_METRICS))

    def median_percent(self) -> dict[str, dict[str, float]]:
        """Median over participants of each metric in % of HC, by condition."""
        out: dict[str, dict[str, float]] = {}
        for cond in dict.fromkeys(r["condition"] for r in self.percent):
            sel = [r for r in self.percent if r["condition"] == cond]
            out[cond] = {m: float(np.median([r[m] for r in sel])) for m in self.metrics}
        return out


def percent_of_hc(
    rows: Sequence[Mapping[str, Any]], metrics: Mapping[str, str] = FIG5_METRICS
) -> list[dict[str, Any]]:
    """Each fig. 5 metric (``metrics``) as 100·value/value_HC of the same participant [%].

    Raises:
        PinfollowError: A participant without an HC run.
    """
    hc = {r["participant"]: r for r in rows if r["condition"] == "HC"}
    out = []
    for r in rows:
        if r["participant"] not in hc:
            raise PinfollowError(f"participant {r['participant']} has no HC run to compare with")
        base = hc[r["participant"]]
        row = {"condition": r["condition"], "participant": r["participant"]}
        for m in metrics:
            row[m] = 100.0 * r[m] / base[m] if base[m] != 0 else float("nan")
        out.append(row)
    return out


def _participant_base(cfg: Mapping[str, Any], file: str | None) -> Participant:
    """The config's median participant (``leader.participant``), the others drawn around it."""
    lead = cfg.get("leader") or {}
    if not isinstance(lead, Mapping) or lead.get("type") != "simulated-human":
        got = lead.get("type", "paper") if isinstance(lead, Mapping) else lead
        raise ConfigError(
            "the experiment needs a simulated participant: set leader.type: simulated-human "
            f"(got {got!r}; the bundled config 'experiment_3link' is one)",
            key="leader.type",
            file=file,
        )
    try:
        return Participant.from_mapping(lead.get("participant") or {})
    except PinfollowError as exc:
        raise ConfigError(str(exc), key="leader.participant", file=file) from None


def own_condition(
    cfg: Mapping[str, Any], base_dir: str, file: str | None = None
) -> tuple[str, dict[str, Any], list[str]] | None:
    """The config's own follower as an extra condition, when it is none of the paper's.

    Returns:
        ``None`` for a follower that is a paper condition, else the condition's name (the
        class's ``type_name``, or its class name), its overrides (with the values of the
        parameters only that class declares), and those parameters' names (left out of
        the paper's conditions).

    Raises:
        ConfigError: The follower type cannot be resolved, or its name is a paper condition's.
    """
    cls = follower_class(cfg, base_dir, file)
    if cls.condition is not None:
        return None
    name = cls.__dict__.get("type_name") or cls.__name__
    if name in CONDITIONS:
        raise ConfigError(
            f"the follower's name {name!r} is one of the paper's conditions; rename it",
            key="follower.type",
            file=file,
        )
    lead = cfg.get("leader") or {}
    assumes = (lead.get("assumes") if isinstance(lead, Mapping) else None) or "paper"
    overrides = {"follower.type": cfg["follower"]["type"], "leader.assumes": assumes}
    builtin = FOLLOWERS.parameter_names()
    own = [p.name for p in declared_parameters(cls) if p.name not in builtin]
    for key in own:
        if cfg["follower"].get(key) is not None:
            overrides[f"follower.{key}"] = copy.deepcopy(cfg["follower"][key])
    return name, overrides, own


def condition_table(
    cfg: Mapping[str, Any], base_dir: str, file: str | None = None
) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """The config each condition starts from, and each condition's overrides.

    The paper's conditions (:data:`CONDITIONS`), then the config's own follower when it is
    none of them (:func:`own_condition`). The paper's followers do not take the class's
    own keys: they run from the config without them (the returned config), and the class's
    condition puts them back. ``pinfollow experiment`` and ``pinfollow study`` build every
    condition from this table.

    Returns:
        The config the overrides apply to, and ``{condition: overrides}`` in order.
    """
    table: dict[str, dict[str, Any]] = {c: dict(o) for c, o in CONDITIONS.items()}
    own = own_condition(cfg, base_dir, file)
    out = dict(cfg)
    if own is not None:
        name, own_overrides, own_keys = own
        out = copy.deepcopy(out)
        for key in own_keys:
            out["follower"].pop(key, None)
        table[name] = own_overrides
    return out, table


def run_experiment(
    config: str | os.PathLike[str] | Mapping[str, Any],
    *,
    participants: int = 10,
    seed: int = 0,
    conditions: Sequence[str] | None = None,
    spread: float = 0.3,
    executor: cf.Executor | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    cluster_timeout: float = DEFAULT_CLUSTER_TIMEOUT,
    out: str | os.PathLike[str] | None = None,
    base_dir: str | os.PathLike[str] | None = None,
    overrides: Mapping[str, Any] | None = None,
    progress: bool | Any = True,
    carry_inputs: bool | None = None,
    keep_trajectories: bool = False,
) -> ExperimentResult:
    """Run the protocol for every condition and participant (fig. 5).

    Args:
        config: A config with ``leader.type: simulated-human``; its participant is the
            median one.
        participants: How many participants to draw.
        seed: Seed of the draw (same seed, same participants, same numbers).
        conditions: Conditions to run (HC is always needed for the percentages); default:
            the paper's, and the config's own follower when it is none of them
            (:func:`own_condition`).
        spread: σ of the log of each participant's factors (see ``draw_participants``).
        executor: Where runs go (any ``concurrent.futures.Executor``).
        jobs: Workers of the default process pool.
        scheduler: Address of a Dask scheduler: the runs go to its workers (see
            :func:`pinfollow.batch.sweep.run_sweep`).
        cluster_timeout: Seconds to wait for the scheduler and its workers [s].
        out: Folder of ``metrics.csv``, ``percent_of_hc.csv``, ``fig5.png`` and the runs.
        base_dir: For a config mapping, where its paths resolve.
        overrides: Overrides applied to every run (``--set``).
        progress: Progress bar on stderr (or a stream, or ``False``).
        carry_inputs: Tasks carry the bytes of the files they read (default: with
            ``scheduler`` only; ``True`` for an ``executor`` whose workers run elsewhere).
        keep_trajectories: Also write each run's ``trajectory.csv`` (``OUT/runs/<id>/``:
            ``pinfollow view`` replays it; without, ``pinfollow rerun`` rebuilds it).
    """
    start = time.perf_counter()
    cfg, base = read_config_source(config, base_dir)
    file = None if isinstance(config, Mapping) else str(resolve_config(config))
    # overrides first: they may change the median participant the others are drawn around
    cfg = apply_overrides(cfg, overrides, file=file)
    cfg, table = condition_table(cfg, base, file)
    conditions = tuple(table) if conditions is None else tuple(conditions)
    unknown = [c for c in conditions if c not in table]
    if unknown or "HC" not in conditions:
        raise ConfigError(
            f"conditions must include HC and be among {', '.join(table)}; got "
            f"{', '.join(conditions)}"
        )
    people = draw_participants(participants, seed, _participant_base(cfg, file), spread)
    points = [
        {**table[c], "leader.participant": p.to_mapping()} for c in conditions for p in people
    ]
    result = run_points(
        cfg,
        points,
        executor=executor,
        jobs=jobs,
        scheduler=scheduler,
        cluster_timeout=cluster_timeout,
        out=out,
        base_dir=base,
        progress=progress,
        columns=["follower.type", "leader.assumes"],
        carry_inputs=carry_inputs,
        keep_trajectories=keep_trajectories,
    )
    if result.failed:
        first = result.failed[0]
        raise PinfollowError(f"{len(result.failed)} run(s) failed; first: {first.get('error')}")
    rows = []
    for i, r in enumerate(result.rows):
        cond, who = conditions[i // len(people)], i % len(people)
        rows.append({"condition": cond, "participant": who, **_metrics_of(r)})
    leader = (cfg.get("partition") or {}).get("leader") or ["hip"]
    metrics = fig5_metrics(str(leader[0]))
    res = ExperimentResult(
        rows=rows, percent=percent_of_hc(rows, metrics), participants=people, metrics=metrics
    )
    res.seconds = time.perf_counter() - start
    if out is not None:
        out = Path(out)
        write_table(out / outputs.EXPERIMENT_METRICS, rows)
        write_table(out / outputs.PERCENT_OF_HC, res.percent)
        plot_fig5(res, out / outputs.FIG5)
    return res


def _metrics_of(row: Mapping[str, Any]) -> dict[str, float]:
    return {k: v for k, v in row.items() if isinstance(v, float)}


def write_table(path: Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write rows of flat values as CSV (columns in first-seen order)."""
    columns: list[str] = []
    for r in rows:
        columns.extend(k for k in r if k not in columns)
    with atomic_open(path, newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow(
                [repr(r[c]) if isinstance(r.get(c), float) else r.get(c, "") for c in columns]
            )
    return path


def plot_fig5(
    result: ExperimentResult, path: str | os.PathLike[str], who: str = "simulated participants"
) -> Path:
    """Box plots of each metric in % of HC by condition (fig. 5): median, quartiles, '+' outliers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conds = [c for c in dict.fromkeys(r["condition"] for r in result.percent) if c != "HC"]
    metrics = result.metrics
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics), 3.8))
    for ax, (metric, label) in zip(axes, metrics.items(), strict=True):
        data = [[r[metric] for r in result.percent if r["condition"] == c] for c in conds]
        ax.boxplot(data, sym="+")
        ax.set_xticks(range(1, len(conds) + 1), conds, rotation=45)
        ax.axhline(100.0, color="0.6", lw=0.8, ls="--")
        ax.set_title(label, fontsize=9)
        ax.set_ylabel("% of HC")
    n = len({r["participant"] for r in result.percent})
    fig.suptitle(f"{who} (n = {n}): metrics in % of their HC run", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    try:
        with atomic_open(path, "wb") as fh:
            fig.savefig(fh, dpi=120, format="png")
    finally:
        plt.close(fig)
    return path


def sessions_experiment(
    folder: str | os.PathLike[str], out: str | os.PathLike[str] | None = None
) -> ExperimentResult:
    """Fig. 5 from recorded sessions: every participant's trial blocks under ``folder``.

    ``folder`` holds one folder per participant as ``pinfollow study`` writes it
    (``ID/session.json``, ``ID/<condition>/metrics.json``). Each finished trial block is a
    row, as a simulated participant's run is in :func:`run_experiment`, and the same code
    makes the percentages of HC, the tables and the box plots.

    Raises:
        PinfollowError: No session under ``folder``, a participant without an HC block, an
            unreadable session.json or metrics.json.
    """
    import json

    start = time.perf_counter()
    root = Path(folder)
    sessions = sorted(root.glob("*/session.json"))
    if not sessions:
        raise PinfollowError(
            f"--from {root}: no session found (expected {root}/<ID>/session.json, as "
            "pinfollow study --out writes it)"
        )
    rows = []
    for path in sessions:
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise PinfollowError(f"{path}: unreadable ({exc})") from None
        who = str(record.get("participant") or path.parent.name)
        done = [
            b for b in record.get("blocks", [])
            if b.get("kind") == "trial" and b.get("status") == "done"
        ]  # fmt: skip
        if not any(b.get("condition") == "HC" for b in done):
            raise PinfollowError(
                f"{path}: participant {who} has no finished HC block, the reference of fig. 5's "
                "percentages (finish the session with pinfollow study --resume, or move the "
                "folder out of --from)"
            )
        for b in done:
            metrics_file = path.parent / b["folder"] / outputs.METRICS
            try:
                metrics = json.loads(metrics_file.read_text())
            except (OSError, ValueError) as exc:
                raise PinfollowError(f"{metrics_file}: unreadable ({exc})") from None
            rows.append({"condition": b["condition"], "participant": who, **_metrics_of(metrics)})
    order = [c for c in CONDITIONS if any(r["condition"] == c for r in rows)]
    order += [c for c in dict.fromkeys(r["condition"] for r in rows) if c not in order]
    rows.sort(key=lambda r: order.index(r["condition"]))
    res = ExperimentResult(rows=rows, percent=percent_of_hc(rows))
    res.seconds = time.perf_counter() - start
    if out is not None:
        out = Path(out)
        write_table(out / "metrics.csv", rows)
        write_table(out / "percent_of_hc.csv", res.percent)
        plot_fig5(res, out / "fig5.png", who="participants")
    return res
