"""Fig. 2 of the paper: the 1-D example (section III) against the centralized solution.

Panels: (a) x(t), (b) q_L(t), (c) q_F(t) for several w_F and the centralized solution
(w_F = 0, v_F = v_L); (d) the trade-off: task error and null-space error vs w_F; (e) the
mismatch: joint error vs centralized when the leader and the follower assume different
w_F.
Writes runs/fig2.png (``--out docs/`` refreshes the docs' figure) and prints the numbers
and the claims table of docs/reproduction.md (``--blocks DIR``: as the JSON of
scripts/docblocks.py, runs and figure in DIR).

    python scripts/reproduce_fig2.py [--jobs 2] [--runs runs/fig2] [--out runs/] [--blocks DIR]
"""

from __future__ import annotations

import argparse
import json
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
    ap.add_argument(
        "--blocks", metavar="DIR", help="print the docs' blocks as JSON; runs, figure in DIR"
    )
    args = ap.parse_args(argv)
    if args.blocks:
        args.runs, args.out = str(Path(args.blocks) / "runs"), args.blocks
    args.png = str(Path(args.out) / "fig2.png")
    return args


def claims(rows: list[dict], Z: np.ndarray) -> str:
    """The paper's claims of section III against our numbers, with verdicts by explicit rules.

    Args:
        rows: The trade-off sweep's rows (both agents assume the same w_F), by w_F.
        Z: The mismatch joint errors (rows: the leader's w_F, columns: the follower's), MISMATCH.
    """
    w = np.array([r["weights.q_F"] for r in rows])
    task = np.array([r["task_error"] for r in rows])
    null = np.array([r["nullspace_error"] for r in rows])
    joint = np.array([r["joint_error"] for r in rows])
    out = []

    falls = bool(np.all(np.diff(task) < 0))
    out.append(
        (
            "Higher w_F gives end-effector motion closer to the centralized one",
            f"task error {'falls monotonically' if falls else 'does not fall monotonically'} from "
            f"{task[0]:.3g} m (w_F = {w[0]:g}) to {task[-1]:.2g} m (w_F = {w[-1]:g})",
            "reproduced" if falls else "not reproduced",
        )
    )

    k = int(np.argmin(null))
    if k == 0:
        verdict = "reproduced"
        ours = f"null-space error rises with w_F from {null[0]:.3f} m to {null[-1]:.2f} m"
    else:
        verdict = (
            f"partly: below w_F ≈ {w[k]:.2g} both errors grow, because the small-w_F follower "
            "then takes the whole task with a delayed estimate"
        )
        ours = (
            f"null-space error rises with w_F above {w[k]:.2g} ({null[k]:.3f} → {null[-1]:.2f} m at "
            f"w_F = {w[-1]:g}), but also rises below it ({null[0]:.3f} m at w_F = {w[0]:g}): the trends "
            f"are opposite only for w_F ≳ {w[k]:.2g}"
        )
    out.append(("Lower w_F is closer in the null space (q_L)", ours, verdict))

    at01 = float(joint[np.argmin(np.abs(w - 0.1))])
    j = int(np.argmin(joint))
    close = at01 <= 1.5 * joint[j]
    out.append(
        (
            "With w_F = 0.1, q_F behaves like q_F*",
            f"joint error {at01:.3f} m at w_F = 0.1; the minimum over w_F is {joint[j]:.3f} m at "
            f"w_F = {w[j]:.2g}",
            "reproduced (within 1.5× of the smallest joint error)" if close else "not reproduced",
        )
    )

    m = list(MISMATCH)
    agree = float(Z[m.index(0.1), m.index(0.1)])
    row = Z[m.index(0.05), [i for i, v in enumerate(m) if v >= 0.2]]
    col = Z[[i for i, v in enumerate(m) if v != 5.0], m.index(5.0)]
    bad = bool(row.min() > 2 * agree and col.min() > 2 * agree)
    out.append(
        (
            "Leader assuming small w_F, or follower assuming large w_F, is counter-productive",
            f"row leader w_F = 0.05: {row.min():.2f}–{row.max():.2f} m for follower w_F ≥ 0.2; column "
            f"follower w_F = 5: {col.min():.2f}–{col.max():.2f} m; both agreeing on 0.1: {agree:.3f} m",
            "reproduced (every such pair more than twice the error of agreeing on 0.1)"
            if bad
            else "not reproduced",
        )
    )

    spread = np.nanmax(Z, axis=0) - np.nanmin(Z, axis=0)
    at1 = float(spread[m.index(1.0)])
    less = [v for v, s in zip(m, spread, strict=True) if v < 1.0 and s < 0.5 * at1]
    listed = " / ".join(f"{v:g}" for v in m)
    values = " / ".join(f"{s:.3f}" for s in spread)
    below1 = [v for v in m if v < 1.0]
    if less == below1:
        verdict = "reproduced"
    elif less:
        verdict = (
            f"reproduced for follower w_F ≤ {max(less):g}; above it the sensitivity approaches "
            "that of w_F = 1 (less than half of it counts as less sensitive)"
        )
    else:
        verdict = "not reproduced"
    out.append(
        (
            "With follower w_F < 1 the result is less sensitive to the leader's assumption",
            f"range of the joint error over the leader's assumption, by follower w_F {listed}: {values} m",
            verdict,
        )
    )
    lines = ["| paper's claim | ours | verdict |", "|---|---|---|"]
    return "\n".join(lines + [f"| {a} | {b} | {c} |" for a, b, c in out])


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
    if args.blocks:
        print(json.dumps({"claims": claims(rows, Z)}, ensure_ascii=False))
        return
    print(f"wrote {args.png}")
    print(claims(rows, Z))

    print("trade-off (w_F, task_error, nullspace_error, joint_error):")
    for r in rows:
        print(
            f"  {r['weights.q_F']:8.4g} {r['task_error']:.4f} "
            f"{r['nullspace_error']:.4f} {r['joint_error']:.4f}"
        )
    print(mismatch_table(MISMATCH, Z))


if __name__ == "__main__":
    main()
