"""What keeping the simulated leader to its velocity limits costs a whole simulated run.

Each scenario is simulated with the cap (``scenario.leader_speed_limit`` as the config
builds it) and without it (``None``, the loop before the cap existed), alternately; the
fastest wall time per step of each is printed, and the median of the paired ratios capped
/ uncapped — both measured in this process, so the ratio holds on a loaded machine. The
runs of the bundled configs never reach the cap (``tests/law/test_reach.py``), so the ratio is
the cost of the check alone.

    python scripts/bench_leader_cap.py [--repeats 15]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import pinfollow as pf

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = {
    "3-link, 8000 steps": (ROOT / "configs" / "paper_3link.yaml", {}),
    "experiment trial, 8400 steps": (ROOT / "configs" / "experiment_3link.yaml", {}),
    "human trunk+arm, 3600 steps": (ROOT / "configs" / "human_prosthetic_elbow.yaml", {}),
}


def per_step_us(scenario: pf.Scenario) -> float:
    """Wall time of one simulate() call per recorded step [µs]."""
    t0 = time.perf_counter()
    traj = pf.simulate(scenario)
    return (time.perf_counter() - t0) / len(traj) * 1e6


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=15, help="runs of each variant")
    args = parser.parse_args()
    print(f"{'scenario':32s} {'capped [us/step]':>17s} {'uncapped':>10s} {'ratio':>7s}")
    for name, (path, overrides) in CONFIGS.items():
        try:
            capped = pf.load_config(path, overrides)
        except pf.ModelError as exc:
            print(f"{name:32s} skipped: {exc}")
            continue
        limit = capped.leader_speed_limit
        pf.simulate(capped)  # warm-up (compiled kernels)
        with_cap, without = [], []
        for _ in range(args.repeats):
            capped.leader_speed_limit = limit
            with_cap.append(per_step_us(capped))
            capped.leader_speed_limit = None
            without.append(per_step_us(capped))
        ratio = statistics.median(a / b for a, b in zip(with_cap, without, strict=True))
        print(f"{name:32s} {min(with_cap):17.2f} {min(without):10.2f} {ratio:7.3f}")


if __name__ == "__main__":
    main()
