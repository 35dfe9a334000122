"""How noise on the observed task velocity reaches the follower's command, and what α trades.

Runs a config with and without white noise of standard deviation σ on the follower's ẋ
(``simulation.measurement.noise``, same seed for every α) and prints, for each α:

* ``gain_pred``: std(v_F noise)/σ predicted for the Euler filter, sqrt(αdt/(2 − αdt));
* ``gain_meas``: the same measured in closed loop, std(v_F,noisy − v_F,clean)/σ;
* ``cmd_std``: std of the follower's command noise, std(q̇_F,noisy − q̇_F,clean) [rad/s];
* ``dist_err`` and ``reach_time``: the noise-free run's distance error [m] and time to
  reach [s] (what a slow estimate costs the leader);
* ``leader_effort``: the noise-free run's mean |q̇| of the leader joints [rad/s].

Usage: ``python scripts/noise_tradeoff.py [CONFIG] [--noise 0.02] [--alphas 2 5 10 20 40]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import pinfollow as pf
from pinfollow.sim.noise import estimate_noise_gain

ROOT = Path(__file__).resolve().parent.parent


def row(config: Path, alpha: float, noise: float, seed: int) -> dict[str, float]:
    over = {"follower.alpha": alpha}
    clean = pf.simulate(pf.load_config(config, over))
    noisy_over = {**over, "simulation.measurement": {"noise": noise, "seed": seed}}
    scenario = pf.load_config(config, noisy_over)
    noisy = pf.simulate(scenario)
    part = scenario.partition
    body = slice(1, len(clean) - 1)
    dv = (noisy.v_F - clean.v_F)[body]
    dq = (noisy.qdot - clean.qdot)[body][:, part.follower_idx]
    m = clean.metrics()
    lead = [f"mean_abs_qdot.{n}" for n in part.leader_names]
    return {
        "alpha": alpha,
        "gain_pred": estimate_noise_gain(alpha, scenario.dt),
        "gain_meas": float(dv.std(axis=0).mean() / noise),
        "cmd_std": float(dq.std()),
        "dist_err": m["distance_error"],
        "reach_time": m["time_to_reach"],
        "leader_effort": float(np.mean([m[k] for k in lead])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", default=str(ROOT / "configs" / "sagittal_reach.yaml"))
    parser.add_argument("--noise", type=float, default=0.02, help="sigma of the xdot noise [m/s]")
    parser.add_argument("--alphas", type=float, nargs="+", default=[2, 5, 10, 20, 40])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rows = [row(Path(args.config), a, args.noise, args.seed) for a in args.alphas]
    cols = list(rows[0])
    print(f"{args.config}: noise sigma = {args.noise:g} m/s on xdot")
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(f"{r[c]:.4g}" for c in cols) + " |")


if __name__ == "__main__":
    main()
