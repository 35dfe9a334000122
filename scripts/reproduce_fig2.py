"""Fig. 2 of the paper: the 1-D example (section III) against the centralized solution.

Panels: (a) x(t), (b) q_L(t), (c) q_F(t) for several w_F and the centralized solution
(w_F = 0, v_F = v_L); (d) the trade-off: task error and null-space error vs w_F; (e) the
mismatch: joint error vs centralized when the leader and the follower assume different
w_F.
Writes runs/fig2.png (``--out docs/`` refreshes the docs' figure) and prints the numbers
quoted in docs/reproduction.md.

    python scripts/reproduce_fig2.py [--jobs 2] [--runs runs/fig2] [--out runs/]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import pinfollow as pf
from pinfollow.batch.sweep import mismatch_matrix, mismatch_table, plot_mismatch, run_sweep

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "paper_1d.yaml"
CENTRALIZED = {"follower.type": "centralized", "weights.q_F": 0.0}
SHOWN = [0.1, 0.5, 1.0, 2.0, 10.0]
TRADEOFF = [float(v) for v in np.round(np.logspace(-2, 2, 17), 4)]
MISMATCH = [0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line: ``--out`` is the folder of fig2.png (``runs/`` unless asked)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--runs", default=str(ROOT / "runs" / "fig2"), help="the sweeps' runs")
    ap.add_argument(
        "--out",
        default=str(ROOT / "runs"),
        help="folder of fig2.png (default runs/; --out docs/ refreshes the docs' figure)",
    )
    args = ap.parse_args(argv)
    args.png = str(Path(args.out) / "fig2.png")
    return args


def main() -> None:
    args = parse_args()

    ref = pf.simulate(pf.load_config(CONFIG, CENTRALIZED))
    runs = {w: pf.simulate(pf.load_config(CONFIG, {"weights.q_F": w})) for w in SHOWN}
    trade = run_sweep(
        CONFIG,
        {"weights.q_F": TRADEOFF},
        jobs=args.jobs,
        out=Path(args.runs) / "tradeoff",
        reference=CENTRALIZED,
    )
    mism = run_sweep(
        CONFIG,
        {"leader.weights.q_F": MISMATCH, "follower.weights.q_F": MISMATCH},
        jobs=args.jobs,
        out=Path(args.runs) / "mismatch",
        reference=CENTRALIZED,
    )

    fig, ax = plt.subplots(1, 5, figsize=(22, 4.2), constrained_layout=True)
    cmap = plt.get_cmap("viridis")
    for i, (w, tr) in enumerate(runs.items()):
        c = cmap(i / (len(SHOWN) - 1))
        ax[0].plot(tr.t, tr.x[:, 0], color=c, label=f"w_F = {w:g}")
        ax[1].plot(tr.t, tr.q[:, 0], color=c)
        ax[2].plot(tr.t, tr.q[:, 1], color=c)
    for a, data, name in (
        (ax[0], ref.x[:, 0], "x"),
        (ax[1], ref.q[:, 0], "q_L"),
        (ax[2], ref.q[:, 1], "q_F"),
    ):
        a.plot(ref.t, data, "k--", lw=1.5, label="centralized")
        a.set_xlabel("time [s]")
        a.set_ylabel(f"{name} [m]")
        a.set_xlim(0, 6)
    ax[0].set_title("(a) end effector")
    ax[1].set_title("(b) leader joint q_L")
    ax[2].set_title("(c) follower joint q_F")
    ax[0].legend(fontsize=8)

    rows = sorted(trade.rows, key=lambda r: r["weights.q_F"])
    w = [r["weights.q_F"] for r in rows]
    ax[3].loglog(w, [r["task_error"] for r in rows], "o-", label="task error ‖x − x*‖")
    ax[3].loglog(
        w, [r["nullspace_error"] for r in rows], "s-", label="null-space error ‖N(q − q*)‖"
    )
    ax[3].set_xlabel("w_F (both agents)")
    ax[3].set_ylabel("mean error vs centralized [m]")
    ax[3].set_title("(d) trade-off over w_F")
    ax[3].legend(fontsize=8)

    Z = mismatch_matrix(mism.rows, MISMATCH, "leader.weights.q_F", "follower.weights.q_F")
    plot_mismatch(ax[4], MISMATCH, Z, title="(e) joint error vs centralized [m]")
    fig.suptitle("Fig. 2 reproduced: 1-D example, v_L = −1.2 (x − 1), k = 1, α = 10, dt = 0.01 s")
    Path(args.png).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=110)
    print(f"wrote {args.png}")

    print("trade-off (w_F, task_error, nullspace_error, joint_error):")
    for r in rows:
        print(
            f"  {r['weights.q_F']:8.4g} {r['task_error']:.4f} "
            f"{r['nullspace_error']:.4f} {r['joint_error']:.4f}"
        )
    print(mismatch_table(MISMATCH, Z))


if __name__ == "__main__":
    main()
