"""What keeping the simulated leader to its velocity limits costs a whole simulated run.

Each scenario is simulated with the cap (``scenario.leader_speed_limit`` as the config
builds it) and without it (``None``, the loop before the cap existed), alternately; the
fastest wall time per step of each is printed, and the median of the paired ratios capped
/ uncapped — both measured in this process, so the ratio holds on a loaded machine. The
runs of the bundled configs never reach the cap (``tests/law/test_reach.py``), so the ratio is
the cost of the check alone.

    python scripts/bench_leader_cap.py [--repeats 15]
    python scripts/bench_leader_cap.py --save docs/bench_leader_cap.json   # also save them
    python scripts/bench_leader_cap.py --from docs/bench_leader_cap.json [--blocks DIR]

``--save`` writes every timing with the machine, its load average before and after, the
date and the versions (scripts/benchmachine.py); ``--from`` renders docs/performance.md's
block from them (scripts/docblocks.py checks the page).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import pinfollow as pf

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchmachine  # noqa: E402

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


def measure(repeats: int) -> dict:
    """Every per-step time [µs] of each scenario, capped and uncapped, alternated."""
    load_before = benchmachine.load()
    scenarios: dict[str, dict] = {}
    for name, (path, overrides) in CONFIGS.items():
        try:
            capped = pf.load_config(path, overrides)
        except pf.ModelError as exc:
            print(f"{name:32s} skipped: {exc}", file=sys.stderr)
            continue
        limit = capped.leader_speed_limit
        pf.simulate(capped)  # warm-up (compiled kernels)
        with_cap, without = [], []
        for _ in range(repeats):
            capped.leader_speed_limit = limit
            with_cap.append(per_step_us(capped))
            capped.leader_speed_limit = None
            without.append(per_step_us(capped))
        scenarios[name] = {"capped_us": with_cap, "uncapped_us": without}
    return {
        "repeats": repeats,
        "scenarios": scenarios,
        "machine": benchmachine.machine(load_before),
    }


def ratio(r: dict) -> float:
    """The median of the paired ratios capped / uncapped."""
    return statistics.median(a / b for a, b in zip(r["capped_us"], r["uncapped_us"], strict=True))


def report(saved: dict) -> str:
    """The table as the script prints it."""
    lines = [f"{'scenario':32s} {'capped [us/step]':>17s} {'uncapped':>10s} {'ratio':>7s}"]
    for name, r in saved["scenarios"].items():
        lines.append(
            f"{name:32s} {min(r['capped_us']):17.2f} {min(r['uncapped_us']):10.2f} {ratio(r):7.3f}"
        )
    return "\n".join(lines)


def blocks(saved: dict) -> dict[str, str]:
    """docs/performance.md's block, from a saved run (``--save``)."""
    ratios = [ratio(r) for r in saved["scenarios"].values()]
    cost = (
        f"With the cap, a whole loop step takes {min(ratios):.2f}× to {max(ratios):.2f}× its "
        f"time without it (the median of {saved['repeats']} paired ratios capped / uncapped; "
        "the columns: the fastest time per step)."
    )
    text = "```\n" + report(saved) + "\n```\n\n" + cost + " "
    return {"leader_cap": text + benchmachine.where(saved["machine"])}


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=15, help="runs of each variant")
    benchmachine.add_saved_options(parser, "timings")
    args = parser.parse_args()
    if benchmachine.show_saved(args, parser, blocks, report):
        return 0
    saved = measure(args.repeats)
    print(report(saved))
    benchmachine.save(args.save, saved)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
