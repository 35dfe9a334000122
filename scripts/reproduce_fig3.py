"""Fig. 3 of the paper: the 3-link sagittal arm (section IV).

(b) joint trajectories of the centralized solution, W = diag(1, .1, .05), against the
leader-follower controller, W = diag(1, .1, .5); (c) the mismatch: joint error vs the
centralized solution when the leader and the follower assume different elbow weights w_F.
Writes runs/fig3.png (``--out docs/`` refreshes the docs' figure) and prints the numbers
and the claims table of docs/reproduction.md (``--blocks DIR``: as the JSON of
scripts/docblocks.py, runs and figure in DIR).

    python scripts/reproduce_fig3.py [--jobs 2] [--runs runs/fig3] [--out runs/] [--blocks DIR]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LogNorm

import pinfollow as pf
from pinfollow.batch.sweep import mismatch_matrix, mismatch_table, plot_mismatch, run_sweep
from pinfollow.sim.plotting import joint_panel

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "paper_3link.yaml"
CENTRALIZED = {"follower.type": "centralized", "weights.elbow": 0.05}
MISMATCH = [0.05, 0.1, 0.2, 0.4, 0.8, 1.6]
JOINTS = ["hip", "shoulder", "elbow"]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line: ``--out`` is the folder of fig3.png (``runs/`` unless asked)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--runs", default=str(ROOT / "runs" / "fig3"), help="the sweeps' runs")
    ap.add_argument(
        "--out",
        default=str(ROOT / "runs"),
        help="folder of fig3.png (default runs/; --out docs/ refreshes the docs' figure)",
    )
    ap.add_argument(
        "--blocks", metavar="DIR", help="print the docs' blocks as JSON; runs, figure in DIR"
    )
    args = ap.parse_args(argv)
    if args.blocks:
        args.runs, args.out = str(Path(args.blocks) / "runs"), args.blocks
    args.png = str(Path(args.out) / "fig3.png")
    return args


#: Joints within this of the centralized solution have converged [rad].
CONVERGED = 0.01


def claims(ref: pf.Trajectory, lf: pf.Trajectory, rows: list[dict], Z: np.ndarray) -> str:
    """The paper's claims of section IV against our numbers, with verdicts by explicit rules.

    Args:
        ref: The centralized run; lf: the leader-follower run.
        rows: The mismatch sweep's rows; Z: their joint errors (rows: the leader's w_F).
    """
    out = []
    span = np.ptp(ref.q, axis=0)
    hip_c = float(np.abs(ref.q[:, 0]).max())
    out.append(
        (
            "Centralized: the reach is made mostly by joints 3 and 2",
            f"peak \\|q₁\\| = {hip_c:.3f} rad centralized; range of motion hip / shoulder / elbow "
            + " / ".join(f"{v:.3f}" for v in span)
            + " rad",
            "reproduced" if span[0] < 0.1 * min(span[1], span[2]) else "not reproduced",
        )
    )

    def at(t: float) -> int:
        return int(round(t / lf.dt))

    hip_lf = float(np.abs(lf.q[:, 0]).max())
    back = float(abs(lf.q[at(20.0), 0] - ref.q[at(20.0), 0]))
    out.append(
        (
            "Leader-follower: the leader moves q₁, q₂ more to convey the intent, q₁ only at the "
            "onset, then back to its preferred value",
            f"peak \\|q₁\\| = {hip_lf:.3f} rad, within {back:.3f} rad of the centralized hip at 20 s",
            "reproduced" if hip_lf > hip_c and back < 0.1 * hip_lf else "not reproduced",
        )
    )

    def half_time(tr: pf.Trajectory) -> float:
        change = tr.q[:, 2] - tr.q[0, 2]
        k = int(np.argmax(np.abs(change) >= 0.5 * abs(change[-1])))
        return float(tr.t[k])

    th_c, th_lf = half_time(ref), half_time(lf)
    out.append(
        (
            "The follower moves less and later (filtering)",
            f"the elbow makes half its motion at {th_lf:.2f} s, the centralized elbow at {th_c:.2f} s",
            "reproduced" if th_lf > th_c else "not reproduced",
        )
    )

    d = np.abs(lf.q - ref.q)
    shown = ", ".join(
        f"[{', '.join(f'{v:.4f}' for v in d[at(t)])}] rad at {t:g} s"
        for t in (0.2, 5.0, 20.0, 80.0)
    )
    worst = float(d[at(0.2) :].max())
    k_worst = at(0.2) + int(np.argmax(d[at(0.2) :].max(axis=1)))
    conv = worst < CONVERGED
    out.append(
        (
            "After 0.2 s the joints converge to the centralized solution",
            f"\\|q − q*\\| = {shown}; largest after 0.2 s: {worst:.3f} rad at {lf.t[k_worst]:.1f} s",
            f"reproduced (within {CONVERGED} rad after 0.2 s)"
            if conv
            else (
                f"not reproduced: the gap exceeds {CONVERGED} rad after 0.2 s; with γ = 0.1 the reach "
                "takes tens of seconds and the gap closes on that scale (α, unknown, cannot make the "
                "leader's part of the motion faster)"
            ),
        )
    )

    m = list(MISMATCH)
    diag = sum(int(np.nanargmin(Z[:, j]) == j) for j in range(len(m)))
    i01 = m.index(0.1)
    on_diag_01 = int(np.nanargmin(Z[:, i01])) == i01
    out.append(
        (
            "Fig. 3c: a lower error when both agree on w_F = 0.1",
            f"in {diag} of {len(m)} columns the minimum is on the diagonal (agreement): "
            f"(0.1, 0.1) = {Z[i01, i01]:.4f} rad, (0.05, 0.05) = {Z[0, 0]:.4f} rad",
            "reproduced" if on_diag_01 else "not reproduced",
        )
    )

    spread = np.nanmax(Z, axis=0) - np.nanmin(Z, axis=0)
    least = m[int(np.nanargmin(spread))]
    out.append(
        (
            "Fig. 3c: less sensitive to the leader's assumption when the follower assumes 0.4",
            "range over the leader's assumption, by follower w_F "
            + " / ".join(f"{v:g}" for v in m)
            + ": "
            + " / ".join(f"{v:.3f}" for v in spread)
            + " rad",
            "reproduced"
            if least == 0.4
            else f"not reproduced: least sensitive at {least:g}, not 0.4",
        )
    )

    bad = next(
        r
        for r in rows
        if r["leader.weights.elbow"] == m[0] and r["follower.weights.elbow"] == m[-1]
    )
    out.append(
        (
            "—",
            f"leader {m[0]:g} with follower {m[-1]:g}: joint error {bad['joint_error']:.2f} rad, mean "
            f"\\|q₂\\| = {bad['mean_abs_q.shoulder']:.2f} rad, final error {bad['final_error']:.3f} m",
            "a failure mode the paper's plot does not show: a leader counting on a follower that "
            "barely moves",
        )
    )
    lines = ["| paper's claim | ours | verdict |", "|---|---|---|"]
    return "\n".join(lines + [f"| {a} | {b} | {c} |" for a, b, c in out])


def main() -> None:
    args = parse_args()

    ref = pf.simulate(pf.load_config(CONFIG, CENTRALIZED))
    lf = pf.simulate(pf.load_config(CONFIG))
    mism = run_sweep(
        CONFIG,
        {"leader.weights.elbow": MISMATCH, "follower.weights.elbow": MISMATCH},
        jobs=args.jobs,
        out=Path(args.runs) / "mismatch",
        reference=CENTRALIZED,
    )

    fig, ax = plt.subplots(1, 3, figsize=(17, 4.6), constrained_layout=True)
    runs = [(ref.t, ref.q, "--", "centralized"), (lf.t, lf.q, "-", "leader-follower")]
    joint_panel(ax[0], runs, JOINTS, 40.0, "(b) joint angles, 0-40 s")
    # the zoom draws q(t) - q(0), its y axis fitted to 0-2 s (the angles are radians apart)
    joint_panel(ax[1], runs, JOINTS, 2.0, "(b) zoom on the onset, 0-2 s", relative=True)
    ax[0].legend(fontsize=7, ncol=2)

    Z = mismatch_matrix(mism.rows, MISMATCH, "leader.weights.elbow", "follower.weights.elbow")
    plot_mismatch(
        ax[2], MISMATCH, Z, title="(c) joint error vs centralized [rad] (log colour)",
        what="elbow w_F", norm=LogNorm(),
    )  # fmt: skip
    fig.suptitle("Fig. 3 reproduced: 3-link arm, γ = 0.1, K = diag(2, 0, 0), α = 10, dt = 0.01 s")
    Path(args.png).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=110)
    if args.blocks:
        print(json.dumps({"claims": claims(ref, lf, mism.rows, Z)}, ensure_ascii=False))
        return
    print(f"wrote {args.png}")
    print(claims(ref, lf, mism.rows, Z))

    d = np.abs(lf.q - ref.q)
    for t in (0.2, 1.0, 5.0, 20.0, 80.0):
        k = int(round(t / lf.dt))
        print(f"|q_LF - q_C| at t = {t:g} s: {np.round(d[k], 4).tolist()} rad")
    print(
        f"peak |hip| leader-follower {np.abs(lf.q[:, 0]).max():.4f} rad, "
        f"centralized {np.abs(ref.q[:, 0]).max():.4f} rad"
    )
    print(
        f"final error leader-follower {lf.metrics()['final_error']:.2e} m, "
        f"centralized {ref.metrics()['final_error']:.2e} m"
    )
    print(mismatch_table(MISMATCH, Z))


if __name__ == "__main__":
    main()
