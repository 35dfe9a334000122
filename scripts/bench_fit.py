"""Benchmark of `pinfollow fit` on synthetic persons whose true parameters are known.

Persons are drawn as `pinfollow experiment` draws its participants
(`pinfollow.agents.human.draw_participants` around the config's median participant, motor noise
and delay on). For each person, two recordings of the whole protocol (HC and PC, 28
targets, 168 s each) are made with `pinfollow run`, then `pinfollow fit` runs on them.
Printed per person: the identified hip posture gain and delay against the truth, the
objective (hip use) of the default and of the personal follower on the held-out test
targets, and the fit's wall time; then the figures of docs/personalisation.md.

The time is also given as a multiple of one 168 s simulation measured in the same run
(the machine's speed cancels out of that ratio).

    python scripts/bench_fit.py --persons 10 --jobs 2 --save bench_fit.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pinfollow.agents.human import Participant, draw_participants  # noqa: E402
from pinfollow.cli import main as cli  # noqa: E402
from pinfollow.config import load_config, read_yaml  # noqa: E402
from pinfollow.fit.personalise import fit_person  # noqa: E402
from pinfollow.fit.report import write_outputs  # noqa: E402
from pinfollow.sim.loop import simulate  # noqa: E402

CONFIG = REPO / "configs" / "experiment_3link.yaml"


def distance_from_median(p: Participant, base: Participant) -> float:
    """RMS of the log-factors of a person's drawn parameters against the median's."""
    logs = [math.log(p.posture_gains[k] / v) for k, v in base.posture_gains.items()]
    logs += [math.log(p.weights[k] / v) for k, v in base.weights.items() if k != "hip"]
    for k in ("delay", "noise", "signal_noise", "movement_time", "max_speed"):
        logs.append(math.log(getattr(p, k) / getattr(base, k)))
    return float(np.sqrt(np.mean(np.square(logs))))


def record(person: Participant, folder: Path) -> list[Path]:
    """HC and PC recordings of the person with `pinfollow run`."""
    runs = []
    for name, ftype in (("hc", "centralized"), ("pc", "intent-filter")):
        out = folder / name
        args = [
            "run",
            str(CONFIG),
            "--out",
            str(out),
            "--no-plot",
            "--set",
            f"follower.type={ftype}",
        ]
        args += ["--set", f"leader.participant={json.dumps(person.to_mapping())}"]
        with open(os.devnull, "w") as quiet:
            stdout, sys.stdout = sys.stdout, quiet
            try:
                code = cli(args)
            finally:
                sys.stdout = stdout
        if code != 0:
            raise SystemExit(f"recording {out} failed")
        runs.append(out)
    return runs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--persons", type=int, default=10)
    ap.add_argument(
        "--seed", type=int, default=0, help="seed of the persons (as pinfollow experiment)"
    )
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", help="keep the recordings and fits here (default: a temporary folder)")
    ap.add_argument("--save", help="write the figures as JSON")
    args = ap.parse_args()

    cfg = read_yaml(CONFIG)
    base = Participant.from_mapping(cfg["leader"]["participant"])
    people = draw_participants(args.persons, args.seed, base)
    sc = load_config(CONFIG)
    simulate(sc)  # warm-up
    t0 = time.perf_counter()
    simulate(sc)
    one_run = time.perf_counter() - t0
    print(
        f"machine: {os.cpu_count()} cores; one 168 s simulation (PC, 8400 steps): {one_run:.2f} s"
    )

    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_fit_"))
    rows = []
    for i, person in enumerate(people):
        folder = root / f"person{i}"
        runs = record(person, folder)
        t0 = time.perf_counter()
        result = fit_person(CONFIG, runs, jobs=args.jobs, seed=0, progress=False)
        seconds = time.perf_counter() - t0
        write_outputs(result, folder / "fit")
        v = result.identification.values
        k_hip = v["leader.participant.posture_gains.hip"]
        delay = v["leader.participant.delay"]
        test = result.tuning.test
        obj = result.objective
        d = sum(test["default"]["mean"][k] for k in obj)
        p = sum(test["personal"]["mean"][k] for k in obj)
        cand = sum(test["chosen"]["mean"][k] for k in obj) if "chosen" in test else None
        rows.append(
            {
                "person": i,
                "distance_from_median": distance_from_median(person, base),
                "k_hip_true": person.posture_gains["hip"],
                "k_hip_fit": k_hip,
                "k_hip_rel_error": abs(k_hip / person.posture_gains["hip"] - 1),
                "delay_true": person.delay,
                "delay_fit": delay,
                "delay_error": abs(delay - person.delay),
                "hip_default": d,
                "hip_personal": p,
                "hip_tuned_candidate": cand,
                "accepted": result.tuning.accepted,
                "distance_error_default": test["default"]["mean"]["distance_error"],
                "distance_error_personal": test["personal"]["mean"]["distance_error"],
                "time_to_reach_default": test["default"]["mean"]["time_to_reach"],
                "time_to_reach_personal": test["personal"]["mean"]["time_to_reach"],
                "seconds": seconds,
                "seconds_by_stage": result.seconds,
            }
        )
        r = rows[-1]
        cand_txt = "-" if cand is None else f"{cand:.4f}"
        print(
            f"person {i}: dist {r['distance_from_median']:.2f}  K_hip {r['k_hip_true']:.3f} -> "
            f"{k_hip:.3f} ({100 * r['k_hip_rel_error']:.1f} %)  delay {person.delay:.3f} -> "
            f"{delay:.3f} s  hip use default {d:.4f} personal {p:.4f} (candidate {cand_txt}, "
            f"{'accepted' if r['accepted'] else 'default kept'})  {seconds:.1f} s",
            flush=True,
        )

    n = len(rows)
    k_ok = sum(r["k_hip_rel_error"] <= 0.30 for r in rows)
    d_ok = sum(r["delay_error"] <= 0.05 for r in rows)
    never_worse = sum(r["hip_personal"] <= r["hip_default"] for r in rows)
    cand_worse = sum(
        r["hip_tuned_candidate"] is not None and r["hip_tuned_candidate"] > r["hip_default"]
        for r in rows
    )
    far = sorted(rows, key=lambda r: -r["distance_from_median"])[: max(1, n // 3)]
    far_better = sum(r["hip_personal"] < r["hip_default"] for r in far)
    times = np.array([r["seconds"] for r in rows])
    print()
    print(f"hip posture gain within 30 % of the truth: {k_ok}/{n}")
    print(f"delay within 0.05 s of the truth:          {d_ok}/{n}")
    print(f"personal hip use on held-out targets <= default: {never_worse}/{n} "
          f"(tuned candidates worse than the default there, hence rejected: {cand_worse})")  # fmt: skip
    print(
        f"better than the default for the {len(far)} persons farthest from the median: "
        f"{far_better}/{len(far)} "
        f"(persons {', '.join(str(r['person']) for r in far)})"
    )
    ratios = [
        (r["hip_default"] - r["hip_personal"]) / r["hip_default"]
        for r in sorted(rows, key=lambda r: r["person"])
    ]
    print(
        "hip use saved by the personal follower, by person [%]: "
        + ", ".join(f"{100 * x:.1f}" for x in ratios)
    )
    print(
        f"fit time per person with {args.jobs} job(s): median {np.median(times):.1f} s, "
        f"max {times.max():.1f} s "
        f"({np.median(times) / one_run:.0f}x / {times.max() / one_run:.0f}x one 168 s simulation)"
    )
    if args.save:
        Path(args.save).write_text(
            json.dumps({"one_run_seconds": one_run, "jobs": args.jobs, "rows": rows}, indent=2)
        )
    print(f"recordings and fits in {root}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
