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

    python scripts/bench_fit.py --persons 10 --jobs 2 --save docs/bench_fit.json
    python scripts/bench_fit.py --from docs/bench_fit.json [--blocks DIR]   # the docs' table

The saved file records the machine and its load average before and after the fits, so a
reader can tell a fit on a busy machine from one on an idle one; docs/personalisation.md's
table is rendered from it (scripts/docblocks.py checks that the page shows it).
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
sys.path.insert(0, str(REPO / "scripts"))

import benchmachine  # noqa: E402

from pinfollow.agents.human import Participant, draw_participants  # noqa: E402
from pinfollow.cli import main as cli  # noqa: E402
from pinfollow.config import load_config, read_yaml  # noqa: E402
from pinfollow.fast import kernels  # noqa: E402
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


def blocks(saved: dict) -> dict[str, str]:
    """docs/personalisation.md's table and timing line, from a saved run (``--save``)."""
    one = saved["one_run_seconds"]
    m = saved.get("machine", {})
    lines = [
        "| person | distance from the median | K_hip true → identified | delay true → identified [s] "
        "| hip use default → personal [rad] | best tuned candidate [rad] | distance error default → "
        "personal [m] | time to reach default → personal [s] | fit [s] (× one simulation) |",
        "|---:|---:|---|---|---|---|---|---|---:|",
    ]
    for r in saved["rows"]:
        cand = r["hip_tuned_candidate"]
        if cand is None:
            cand_txt = "none beat the default"
        elif not r["accepted"]:
            cand_txt = f"{cand:.4f} (rejected)"
        else:
            cand_txt = f"{cand:.4f}"
        lines.append(
            f"| {r['person']} | {r['distance_from_median']:.2f} | {r['k_hip_true']:.3f} → "
            f"{r['k_hip_fit']:.3f} | {r['delay_true']:.3f} → {r['delay_fit']:.3f} | "
            f"{r['hip_default']:.4f} → {r['hip_personal']:.4f} | {cand_txt} | "
            f"{r['distance_error_default']:.4f} → {r['distance_error_personal']:.4f} | "
            f"{r['time_to_reach_default']:.2f} → {r['time_to_reach_personal']:.2f} | "
            f"{r['seconds']:.0f} ({r['seconds'] / one:.0f}×) |"
        )
    times = np.array([r["seconds"] for r in saved["rows"]])
    where = (
        f"measured on {m['date']}, {m['cores']} cores, kernels {m['kernels']}, load average "
        f"{m['load_before']:.1f} before and {m['load_after']:.1f} after the fits"
        if m
        else "machine not recorded"
    )
    timing = (
        f"One 168 s simulation took {one:.2f} s; a fit with {saved['jobs']} job(s): median "
        f"{np.median(times):.0f} s, max {times.max():.0f} s ({np.median(times) / one:.0f}× and "
        f"{times.max() / one:.0f}× one simulation: on another machine, or under another load, "
        f"multiply its own simulation time) — {where}."
    )
    return {"table": "\n".join(lines), "timing": timing, "verdicts": verdicts(saved)}


def summary(rows: list[dict], one_run: float) -> dict:
    """The figures the issue's targets are judged on, from the persons' rows."""
    n = len(rows)
    far = sorted(rows, key=lambda r: -r["distance_from_median"])[: max(1, n // 3)]
    better = [r for r in rows if r["hip_personal"] < r["hip_default"]]
    saved = {r["person"]: (r["hip_default"] - r["hip_personal"]) / r["hip_default"] for r in better}
    times = np.array([r["seconds"] for r in rows])
    stages = [r.get("seconds_by_stage") or {} for r in rows]
    return {
        "n": n,
        "k_ok": sum(r["k_hip_rel_error"] <= 0.30 for r in rows),
        "k_worst": max(r["k_hip_rel_error"] for r in rows),
        "d_ok": sum(r["delay_error"] <= 0.05 for r in rows),
        "d_worst": max(r["delay_error"] for r in rows),
        "never_worse": sum(r["hip_personal"] <= r["hip_default"] for r in rows),
        "rejected": sum(r["hip_tuned_candidate"] is not None and not r["accepted"] for r in rows),
        "none_beat": sum(r["hip_tuned_candidate"] is None for r in rows),
        "better": len(better),
        "saved": saved,
        "far": [r["person"] for r in far],
        "far_better": sum(r["hip_personal"] < r["hip_default"] for r in far),
        "median_s": float(np.median(times)),
        "max_s": float(times.max()),
        "one_run": one_run,
        "within_2min": int(np.sum(times <= 120.0)),
        "identify_s": [s_["identify"] for s_ in stages if "identify" in s_],
        "tune_s": [s_["tune"] for s_ in stages if "tune" in s_],
    }


def summary_lines(sm: dict, jobs: int) -> list[str]:
    """The summary printed after the persons."""
    saved = ", ".join(f"{p}: {100 * x:.1f}" for p, x in sorted(sm["saved"].items()))
    return [
        f"hip posture gain within 30 % of the truth: {sm['k_ok']}/{sm['n']}",
        f"delay within 0.05 s of the truth:          {sm['d_ok']}/{sm['n']}",
        f"personal hip use on held-out targets <= default: {sm['never_worse']}/{sm['n']} "
        f"(tuned candidates rejected on the test targets: {sm['rejected']})",
        f"better than the default for the {len(sm['far'])} persons farthest from the median: "
        f"{sm['far_better']}/{len(sm['far'])} (persons {', '.join(map(str, sm['far']))})",
        f"hip use saved by the personal follower, by person [%]: {saved or 'none'}",
        f"fit time per person with {jobs} job(s): median {sm['median_s']:.1f} s, "
        f"max {sm['max_s']:.1f} s ({sm['median_s'] / sm['one_run']:.0f}x / "
        f"{sm['max_s'] / sm['one_run']:.0f}x one 168 s simulation)",
    ]


def verdicts(saved: dict) -> str:
    """docs/personalisation.md's list of the issue's targets, judged on the saved figures."""
    sm = summary(saved["rows"], saved["one_run_seconds"])
    n = sm["n"]

    def met(ok: bool) -> str:
        return "met" if ok else "not met"

    saved_pct = sorted(100 * x for x in sm["saved"].values())
    gain = (
        f"{sm['better']} get a better personal follower (hip use "
        f"−{saved_pct[0]:.1f} to −{saved_pct[-1]:.1f} %)"
        if saved_pct
        else "none gets a better personal follower"
    )
    span = lambda xs: f"{min(xs):.0f}–{max(xs):.0f} s" if xs else "not recorded"  # noqa: E731
    return "\n".join(
        [
            f"- **Identified hip posture gain within 30 % of the truth: {sm['k_ok']} of {n}** "
            f"(largest error {100 * sm['k_worst']:.1f} %). **Delay within 0.05 s: "
            f"{sm['d_ok']} of {n}** (largest error {1000 * sm['d_worst']:.1f} ms). "
            f"{met(sm['k_ok'] == n and sm['d_ok'] == n).capitalize()}.",
            f"- **Tuned objective on held-out targets never worse than the default's: "
            f"{sm['never_worse']} of {n}** — {met(sm['never_worse'] == n)}; "
            f"{sm['rejected']} tuned candidate(s) rejected on the test targets and "
            f"{sm['none_beat']} person(s) with no candidate that beat the default within the "
            f"margin on the tuning and validation targets keep the default; {gain}.",
            f"- **Better for persons far from the median: {sm['far_better']} of the "
            f"{len(sm['far'])} farthest** (persons {', '.join(map(str, sm['far']))}): "
            + (
                "met."
                if sm["far_better"] == len(sm["far"])
                else "partly met."
                if sm["far_better"]
                else "not met."
            ),
            f"- **The whole fit of one person (two 168 s recordings) in ≤ 2 minutes on "
            f"{saved['machine'].get('cores', '?')} cores: {sm['within_2min']} of {n}** "
            f"({met(sm['within_2min'] == n)}; median {sm['median_s']:.0f} s, max "
            f"{sm['max_s']:.0f} s: {sm['median_s'] / sm['one_run']:.0f}× and "
            f"{sm['max_s'] / sm['one_run']:.0f}× one 168 s simulation measured in the same "
            f"run). Identification took {span(sm['identify_s'])}, tuning "
            f"{span(sm['tune_s'])}.",
        ]
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--persons", type=int, default=10)
    ap.add_argument(
        "--seed", type=int, default=0, help="seed of the persons (as pinfollow experiment)"
    )
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", help="keep the recordings and fits here (default: a temporary folder)")
    ap.add_argument("--save", help="write the figures as JSON")
    ap.add_argument("--from", dest="saved", metavar="FILE", help="render saved figures")
    ap.add_argument("--blocks", metavar="DIR", help="with --from: the docs' blocks as JSON")
    args = ap.parse_args()
    if args.saved:
        saved = json.loads(Path(args.saved).read_text())
        made = blocks(saved)
        print(json.dumps(made, ensure_ascii=False) if args.blocks else "\n\n".join(made.values()))
        return 0
    if args.blocks:
        ap.error("--blocks renders saved figures: give --from FILE")
    load_before = benchmachine.load()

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

    sm = summary(rows, one_run)
    print()
    for line in summary_lines(sm, args.jobs):
        print(line)
    if args.save:
        machine = {**benchmachine.machine(load_before), "kernels": kernels.status()}
        saved = {"one_run_seconds": one_run, "jobs": args.jobs, "machine": machine, "rows": rows}
        Path(args.save).write_text(json.dumps(saved, indent=2) + "\n")
    print(f"recordings and fits in {root}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
