"""Fig. 5 of the paper: the experiment of section V with simulated participants.

Runs ``configs/experiment_3link.yaml`` for 10 participants (seed 0) under the six
conditions, as ``pinfollow experiment`` does, and the variants docs/reproduction.md
discusses: the follower's limits off, the participants without their range of motion,
and participants whose own hip posture gain K_hip is 0.2, 0.5 or 1.0. Writes
``fig5.png`` and ``fig5_khip02.png`` (``--out docs/`` refreshes the docs' figures) and
prints the tables and verdicts of docs/reproduction.md (``--blocks DIR``: as the JSON of
``scripts/docblocks.py``, runs and figures in DIR).

    python scripts/reproduce_fig5.py [--jobs 2] [--runs runs/fig5] [--out runs/] [--blocks DIR]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pinfollow.batch.experiment import ExperimentResult, run_experiment

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "experiment_3link.yaml"
PARTICIPANTS = 10
SEED = 0

#: The runs: name → overrides of the config.
VARIANTS: dict[str, dict[str, Any]] = {
    "main": {},
    "nolimits": {"limits.enabled": False},
    "norange": {"leader.participant.joint_limits": False},
    "khip02": {"leader.participant.posture_gains.hip": 0.2},
    "khip05": {"leader.participant.posture_gains.hip": 0.5},
    "khip10": {"leader.participant.posture_gains.hip": 1.0},
}
CONDITIONS = ("FE", "SS", "PC", "PC-S", "PC-N")
COLUMNS = {
    "mean_abs_q.hip": "hip \\|q₁\\|",
    "mean_abs_qdot.hip": "hip \\|q̇₁\\|",
    "distance_error": "distance error",
    "time_to_reach": "time to reach",
    "path_deviation": "deviation",
}
HIP = "mean_abs_q.hip"
#: A participant ends a run "far" from its last target beyond this [m].
FAR = 0.01


@dataclass(frozen=True)
class Summary:
    """One experiment's numbers: % of HC per condition and participant, and the raw rows."""

    result: ExperimentResult

    def percents(self, cond: str, metric: str) -> np.ndarray:
        """The participants' values of ``metric`` in % of their HC, in participant order."""
        return np.array([r[metric] for r in self.result.percent if r["condition"] == cond])

    def raw(self, cond: str, metric: str) -> np.ndarray:
        """The participants' raw values of ``metric`` in one condition."""
        return np.array([r[metric] for r in self.result.rows if r["condition"] == cond])

    def median(self, cond: str, metric: str) -> float:
        return float(np.median(self.percents(cond, metric)))

    def cell(self, cond: str, metric: str) -> str:
        """``median [min–max]`` in % of HC, rounded to integers."""
        v = self.percents(cond, metric)
        return f"{np.median(v):.0f} [{v.min():.0f}–{v.max():.0f}]"

    def far(self, cond: str) -> list[int]:
        """The participants that end farther than FAR from the last target."""
        rows = [r for r in self.result.rows if r["condition"] == cond]
        return [int(r["participant"]) for r in rows if r["final_error"] > FAR]


def run_all(runs: Path, jobs: int) -> dict[str, Summary]:
    """Every variant's experiment (a fresh run folder each)."""
    out = {}
    for name, overrides in VARIANTS.items():
        folder = runs / name
        if folder.exists():
            shutil.rmtree(folder)
        res = run_experiment(
            CONFIG,
            participants=PARTICIPANTS,
            seed=SEED,
            jobs=jobs,
            out=folder,
            overrides=overrides,
            progress=False,
        )
        out[name] = Summary(res)
    return out


def condition_table(s: Summary) -> str:
    """Medians over the participants, % of HC [min–max], every fig. 5 metric."""
    lines = ["| condition | " + " | ".join(COLUMNS.values()) + " |"]
    lines.append("|---" * (len(COLUMNS) + 1) + "|")
    for c in CONDITIONS:
        lines.append(f"| {c} | " + " | ".join(s.cell(c, m) for m in COLUMNS) + " |")
    return "\n".join(lines)


def hc_means(s: Summary) -> str:
    """The HC run's means over the participants, in the paper's units."""
    v = [
        float(np.mean(s.raw("HC", m)))
        for m in (HIP, "distance_error", "time_to_reach", "path_deviation")
    ]
    return f"{v[0]:.3f} rad, {v[1]:.3f} m, {v[2]:.2f} s, {v[3]:.3f} m/s"


def worst_list(s: Summary) -> str:
    """Per condition: who ends farther than FAR from the last target, and how far."""
    lines = []
    for c in CONDITIONS:
        far = s.far(c)
        errs = {
            int(r["participant"]): r["final_error"] for r in s.result.rows if r["condition"] == c
        }
        if not far:
            lines.append(f"- {c}: none (largest final error {max(errs.values()):.3f} m)")
            continue
        e = [errs[p] for p in far]
        if len(far) == 1:
            lines.append(
                f"- {c}: 1 of {PARTICIPANTS} (participant {far[0]}) ends {e[0]:.3f} m "
                "from the last target"
            )
            continue
        who = ", ".join(str(p) for p in far)
        lines.append(
            f"- {c}: {len(far)} of {PARTICIPANTS} (participants {who}) end "
            f"{min(e):.3f}–{max(e):.3f} m from the last target"
        )
    return "\n".join(lines)


def limits_table(runs: Mapping[str, Summary]) -> str:
    """Hip |q₁| median % of HC [min–max] and the largest final error, by limit switched off."""
    head = (
        "| condition | both limits (above) | follower's limits off: `--set limits.enabled=false` "
        "| participant without range: `--set leader.participant.joint_limits=false` |"
    )
    lines = [head, "|---|---|---|---|"]
    for c in CONDITIONS:
        cells = [
            f"{runs[v].cell(c, HIP)}; {runs[v].raw(c, 'final_error').max():.3f} m"
            for v in ("main", "nolimits", "norange")
        ]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def khip_table(runs: Mapping[str, Summary]) -> str:
    """Hip |q₁| median % of HC by the participant's own K_hip, beside the paper's."""
    lines = [
        "| participant's K_hip | HC mean \\|q₁\\| [rad] | " + " | ".join(CONDITIONS) + " |",
        "|---:" * (len(CONDITIONS) + 2) + "|",
    ]
    for label, v in (
        ("0.2", "khip02"),
        ("0.5", "khip05"),
        ("1.0", "khip10"),
        ("2 (= controller, the main run)", "main"),
    ):
        s = runs[v]
        hc = float(np.mean(s.raw("HC", HIP)))
        lines.append(
            f"| {label} | {hc:.3f} | "
            + " | ".join(f"{s.median(c, HIP):.0f}" for c in CONDITIONS)
            + " |"
        )
    lines.append("| the paper | 0.075 | 250 | 150 | 47 | — | — |")
    return "\n".join(lines)


def caught(s: Summary, cond: str, above: float = 400.0) -> int:
    """Participants using more than ``above`` % of their HC hip: those caught at their limits."""
    return int(np.sum(s.percents(cond, HIP) > above))


def caught_sentence(runs: Mapping[str, Summary]) -> str:
    """How many participants use more than 400 % hip in PC and PC-N, by K_hip."""
    order = ("khip02", "khip05", "khip10", "main")
    pc = ", ".join(str(caught(runs[v], "PC")) for v in order)
    pcn = ", ".join(str(caught(runs[v], "PC-N")) for v in order)
    return (
        "Participants using more than 400 % of their HC hip, at K_hip = 0.2, 0.5, 1.0 and 2: "
        f"in PC {pc}; in PC-N {pcn} (of {PARTICIPANTS})."
    )


def claims_table(runs: Mapping[str, Summary]) -> str:
    """The paper's claims of section V against our numbers, with verdicts by explicit rules."""
    s = runs["main"]
    m = s.median
    hip = {c: m(c, HIP) for c in CONDITIONS}
    pc_k = {
        k: runs[v].median("PC", HIP)
        for k, v in (("1", "khip10"), ("0.5", "khip05"), ("0.2", "khip02"))
    }
    rows = []

    fe = hip["FE"]
    rows.append(
        (
            "Locking the elbow (FE) raises hip use (250 %)",
            f"{fe:.0f} %",
            "reproduced in direction" if fe > 100 else "not reproduced",
        )
    )

    below = [k for k, v in pc_k.items() if v < 100]
    ours = (
        f"{hip['PC']:.0f} % with a participant identical to the controller (K_hip = 2); "
        + ", ".join(f"{v:.0f} % at K_hip = {k}" for k, v in pc_k.items())
    )
    if hip["PC"] < 100:
        verdict = "reproduced in direction" + ("" if hip["PC"] <= 60 else "; 47 % is not reached")
    elif below:
        verdict = (
            "**partly reproduced**: below HC in the median only when the participant's own "
            f"preference for an upright trunk is weaker than the controller's (K_hip = {', '.join(below)}); "
            "47 % is not reached"
        )
    else:
        verdict = "not reproduced"
    rows.append(("PC reduces hip use below HC (47 %)", ours, verdict))

    ss = hip["SS"]
    rows.append(
        (
            "SS uses more hip than HC (150 %), more than PC",
            f"{ss:.0f} % (PC {hip['PC']:.0f} %)",
            "reproduced in direction" if ss > 100 and ss > hip["PC"] else "not reproduced",
        )
    )

    quality = ("distance_error", "time_to_reach", "path_deviation")
    pc_q = [m("PC", q) for q in quality]
    fe_q = [m("FE", q) for q in quality]
    worse = all(p > 100 and p > f for p, f in zip(pc_q, fe_q, strict=True))
    rows.append(
        (
            "Reaching quality is worse in PC than in HC and FE",
            "PC "
            + " / ".join(f"{v:.0f}" for v in pc_q)
            + " % (distance error / time to reach / deviation) "
            "against FE " + " / ".join(f"{v:.0f}" for v in fe_q) + " %",
            "reproduced" if worse else "not reproduced",
        )
    )

    ss_q = [m("SS", q) for q in quality]
    slower = pc_q[1] > ss_q[1]
    straight_worse = pc_q[2] > ss_q[2]
    less_hip = hip["PC"] < ss
    if less_hip and slower and straight_worse:
        verdict = "reproduced"
    elif less_hip:
        verdict = (
            "partly: PC uses far less hip, but is "
            + ("slower" if slower else "not slower")
            + " and "
            + ("less straight" if straight_worse else "not less straight")
            + " than SS"
        )
    else:
        verdict = "not reproduced"
    rows.append(
        (
            "PC vs SS: far less hip for slightly slower, less straight reaching",
            f"hip {hip['PC']:.0f} vs {ss:.0f} %, time to reach {pc_q[1]:.0f} vs {ss_q[1]:.0f} %, "
            f"deviation {pc_q[2]:.0f} vs {ss_q[2]:.0f} %",
            verdict,
        )
    )

    pcs_t, pcs_d = m("PC-S", "time_to_reach"), m("PC-S", "path_deviation")
    faster, less_straight = pcs_t < pc_q[1], pcs_d > pc_q[2]
    rows.append(
        (
            "PC-S reaches faster but less straight",
            f"time to reach {pcs_t:.0f} % (PC {pc_q[1]:.0f} %), deviation {pcs_d:.0f} % (PC {pc_q[2]:.0f} %)",
            "reproduced"
            if faster and less_straight
            else (
                "partly: "
                + ("faster" if faster else "not faster")
                + ", "
                + ("less straight" if less_straight else "not less straight")
            ),
        )
    )

    pcn_t = m("PC-N", "time_to_reach")
    rows.append(
        (
            "PC-N (no synergy term) is slower",
            f"time to reach {pcn_t:.0f} % vs {pc_q[1]:.0f} % for PC",
            "reproduced" if pcn_t > pc_q[1] else "not reproduced",
        )
    )

    spread = {c: (s.percents(c, HIP).min(), s.percents(c, HIP).max()) for c in CONDITIONS}
    widest = max(CONDITIONS, key=lambda c: spread[c][1] / max(spread[c][0], 1e-9))
    rows.append(
        (
            "Participants vary widely",
            f"hip use spans {spread[widest][0]:.0f}–{spread[widest][1]:.0f} % of HC in {widest}",
            "reproduced as far as the drawn parameters vary (σ = 0.3 of the log of each factor)",
        )
    )

    lines = ["| paper's claim | ours | verdict |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines)


def blocks(runs: Mapping[str, Summary]) -> dict[str, str]:
    """The markdown of docs/reproduction.md's fig. 5 blocks."""
    return {
        "table": condition_table(runs["main"]),
        "hc_means": "HC means: "
        + hc_means(runs["main"])
        + " (the paper: 0.075 rad, 0.07 m, 2.5 s, 0.05 m/s).",
        "worst": worst_list(runs["main"]),
        "limits": limits_table(runs),
        "khip": khip_table(runs) + "\n\n" + caught_sentence(runs),
        "khip02": condition_table(runs["khip02"])
        + "\n\nHC means at K_hip = 0.2: "
        + hc_means(runs["khip02"])
        + ".",
        "claims": claims_table(runs),
    }


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line: ``--out`` is the folder of the figures (``runs/`` unless asked)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--runs", default=str(ROOT / "runs" / "fig5"), help="the experiments' runs")
    ap.add_argument("--out", default=str(ROOT / "runs"), help="folder of fig5.png, fig5_khip02.png")
    ap.add_argument(
        "--blocks", metavar="DIR", help="print the docs' blocks as JSON; runs, figures in DIR"
    )
    args = ap.parse_args(argv)
    if args.blocks:
        args.runs, args.out = str(Path(args.blocks) / "runs"), args.blocks
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    runs = run_all(Path(args.runs), args.jobs)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, fig in (("main", "fig5.png"), ("khip02", "fig5_khip02.png")):
        shutil.copyfile(Path(args.runs) / name / "fig5.png", out / fig)
    made = blocks(runs)
    if args.blocks:
        print(json.dumps(made, ensure_ascii=False, indent=1))
    else:
        for name, text in made.items():
            print(f"## {name}\n{text}\n")
        print(f"wrote {out / 'fig5.png'}, {out / 'fig5_khip02.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
