"""What each recording tells about the participant: standard errors of step 1 by recording set.

Records the median participant of configs/experiment_3link.yaml (HC, PC, FE; 168 s each)
with `pinfollow run`, identifies it from HC only, PC only and HC + PC, and prints each
parameter's standard error (from the Hessian of the loss, in log units: 0.01 is ±1 %),
the most correlated pairs and the least-determined directions of HC + PC.

    python scripts/fit_identifiability.py --jobs 2
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pinfollow.cli import main as cli  # noqa: E402
from pinfollow.config import read_yaml  # noqa: E402
from pinfollow.fit.executor import open_executor  # noqa: E402
from pinfollow.fit.identify import base_participant, identification_space, identify, policy_data  # noqa: E402
from pinfollow.fit.recording import read_run_folder  # noqa: E402

CONFIG = REPO / "configs" / "experiment_3link.yaml"
P = "leader.participant."


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=5, help="noise seed of the recordings")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="fit_ident_"))
    for name, ftype, assumes in (("HC", "centralized", "paper"), ("PC", "intent-filter", "paper")):
        run = [
            "run",
            str(CONFIG),
            "--out",
            str(root / name),
            "--no-plot",
            "--set",
            f"follower.type={ftype}",
        ]
        run += [
            "--set",
            f"leader.assumes={assumes}",
            "--set",
            f"leader.participant.seed={args.seed}",
        ]
        with open(os.devnull, "w") as quiet:
            stdout, sys.stdout = sys.stdout, quiet
            try:
                assert cli(run) == 0
            finally:
                sys.stdout = stdout
    cfg = read_yaml(CONFIG)
    base_dir = str(CONFIG.parent)
    data = {
        n: policy_data(read_run_folder(root / n, cfg, base_dir), base_dir) for n in ("HC", "PC")
    }
    base = base_participant(cfg, base_dir)
    space = identification_space(base, {})
    truth = {
        P + k: v for k, v in read_yaml(root / "HC" / "config.yaml")["leader"]["participant"].items()
    }
    results = {}
    with open_executor(args.jobs) as ex:
        for label, names in (("HC", ["HC"]), ("PC", ["PC"]), ("HC + PC", ["HC", "PC"])):
            results[label] = identify([data[n] for n in names], base, space, ex, restarts=1)
    keys = space.keys
    print(
        "standard error of each parameter (log units; delay: 95 % profile interval) and estimate/truth"
    )
    print(f"{'parameter':44s}" + "".join(f"{label:>22s}" for label in results))
    for k in keys:
        cells = []
        for res in results.values():
            v = res.values[k]
            t = _truth(truth, k, base)
            if k == P + "delay":
                lo, hi = res.delay_interval
                cells.append(f"[{lo:.2f}, {hi:.2f}] {v:.3f}/{t:.3f}")
            else:
                cells.append(f"{res.std.get(k, math.nan):.4f} {v / t:6.3f}")
        print(f"{k:44s}" + "".join(f"{c:>22s}" for c in cells))
    both = results["HC + PC"]
    pairs = sorted(
        ((a, b, r) for a, row in both.correlation.items() for b, r in row.items() if a < b),
        key=lambda x: -abs(x[2]),
    )[:4]
    print("\nmost correlated pairs (HC + PC):")
    for a, b, r in pairs:
        print(f"  {a[len(P) :]:24s} {b[len(P) :]:24s} {r:+.3f}")
    print("\nleast-determined directions (HC + PC): std along it (log units), components >= 0.2")
    for d in both.directions[:3]:
        comps = ", ".join(f"{c:+.2f} {k[len(P) :]}" for k, c in d["components"].items())
        print(f"  {d['std']:.4f}: {comps}")
    peak = max(float(abs(d.y).max()) for d in data.values())
    print(
        f"\npeak recorded joint speed {peak:.2f} rad/s; max_speed {base.params.max_speed:g} rad/s"
    )
    with_speed = identification_space(base, {P + "max_speed": (1.0, 9.0)})
    with open_executor(args.jobs) as ex:
        res = identify([data["HC"], data["PC"]], base, with_speed, ex, restarts=1)
    k = P + "max_speed"
    print(
        f"with max_speed searched in [1, 9] rad/s (HC + PC): {res.values[k]:.3g} rad/s, "
        f"standard error {res.std[k]:.3g} (log units); loss {res.nll:.6g} vs {both.nll:.6g} "
        "without it"
    )
    return 0


def _truth(truth: dict, key: str, base) -> float:  # noqa: ANN001
    tail = key[len(P) :]
    if tail.startswith(("weights.", "posture_gains.")):
        group, joint = tail.split(".")
        return float(truth[P + group][joint])
    if tail == "gain":
        return float(truth[P + "gain"] or base.params.gain)
    return float(truth[key])


if __name__ == "__main__":
    raise SystemExit(main())
