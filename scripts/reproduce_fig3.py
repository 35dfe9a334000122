"""Fig. 3 of the paper: the 3-link sagittal arm (section IV).

(b) joint trajectories of the centralized solution, W = diag(1, .1, .05), against the
leader-follower controller, W = diag(1, .1, .5); (c) the mismatch: joint error vs the
centralized solution when the leader and the follower assume different elbow weights w_F.
Writes runs/fig3.png (``--out docs/`` refreshes the docs' figure) and prints the numbers
quoted in docs/reproduction.md.

    python scripts/reproduce_fig3.py [--jobs 2] [--runs runs/fig3] [--out runs/]
"""

from __future__ import annotations

import argparse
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
    args = ap.parse_args(argv)
    args.png = str(Path(args.out) / "fig3.png")
    return args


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
    print(f"wrote {args.png}")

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
