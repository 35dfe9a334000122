"""What each recording tells about the participant: standard errors of step 1 by recording set.

Records the median participant of configs/experiment_3link.yaml (HC and PC; 168 s each)
with `pinfollow run`, identifies it from HC only, PC only and HC + PC, and prints each
parameter's standard error (from the Hessian of the loss, in log units: 0.01 is ±1 %),
the most correlated pairs and the least-determined directions of HC + PC, then searches
`max_speed` too (HC + PC) to show that the recordings do not determine it.

    python scripts/fit_identifiability.py --jobs 2
    python scripts/fit_identifiability.py --jobs 2 --blocks DIR   # docs' blocks as JSON

docs/personalisation.md's table "What the data determine" and the bullets after it are
its blocks (scripts/docblocks.py; the slow suite checks them).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pinfollow.cli import main as cli  # noqa: E402
from pinfollow.config import read_yaml  # noqa: E402
from pinfollow.fit.executor import open_executor  # noqa: E402
from pinfollow.fit.identify import base_participant, identification_space, identify, policy_data  # noqa: E402
from pinfollow.fit.recording import read_run_folder  # noqa: E402

CONFIG = REPO / "configs" / "experiment_3link.yaml"
P = "leader.participant."
#: The recording sets compared, by column.
SETS = (("HC only", ["HC"]), ("PC only", ["PC"]), ("HC + PC", ["HC", "PC"]))
#: The label of a parameter in the docs' table.
LABEL = {"gain": "`gain` (γ)", "delay": "`delay` (95 % interval)"}


@dataclass
class Study:
    """Everything the printout and the blocks quote, from one run.

    Attributes:
        keys: The identified parameters (dotted keys).
        truth: Their true values (the recording's participant).
        results: The identification by recording set (:data:`SETS`' labels).
        peak: The recordings' peak joint speed [rad/s].
        with_speed: The HC + PC identification with ``max_speed`` searched in [1, 9] rad/s.
        max_speed_truth: The recording's participant's ``max_speed`` [rad/s].
    """

    keys: list[str]
    truth: dict[str, float]
    results: dict[str, Any]
    peak: float
    with_speed: Any
    max_speed_truth: float


def record(root: Path, seed: int) -> None:
    """The HC and PC recordings of the median participant (noise seed ``seed``) in ``root``."""
    for name, ftype in (("HC", "centralized"), ("PC", "intent-filter")):
        run = ["run", str(CONFIG), "--out", str(root / name), "--no-plot"]
        run += ["--set", f"follower.type={ftype}", "--set", "leader.assumes=paper"]
        run += ["--set", f"leader.participant.seed={seed}"]
        with open(os.devnull, "w") as quiet:
            stdout, sys.stdout = sys.stdout, quiet
            try:
                if cli(run) != 0:
                    raise RuntimeError(f"pinfollow {' '.join(run)} failed")
            finally:
                sys.stdout = stdout


def study(root: Path, jobs: int, seed: int) -> Study:
    """Record, identify from each recording set, and identify with ``max_speed`` searched."""
    record(root, seed)
    cfg = read_yaml(CONFIG)
    base_dir = str(CONFIG.parent)
    data = {
        n: policy_data(read_run_folder(root / n, cfg, base_dir), base_dir) for n in ("HC", "PC")
    }
    base = base_participant(cfg, base_dir)
    space = identification_space(base, {})
    person = read_yaml(root / "HC" / "config.yaml")["leader"]["participant"]
    truth = {k: _truth(person, k, base) for k in space.keys}
    with_space = identification_space(base, {P + "max_speed": (1.0, 9.0)})
    with open_executor(jobs) as ex:
        results = {
            label: identify([data[n] for n in names], base, space, ex, restarts=1)
            for label, names in SETS
        }
        with_speed = identify([data["HC"], data["PC"]], base, with_space, ex, restarts=1)
    peak = max(float(abs(d.y).max()) for d in data.values())
    speed = float(person.get("max_speed") or base.params.max_speed)
    return Study(list(space.keys), truth, results, peak, with_speed, speed)


def _truth(person: dict, key: str, base) -> float:  # noqa: ANN001
    tail = key[len(P) :]
    if tail.startswith(("weights.", "posture_gains.")):
        group, joint = tail.split(".")
        return float(person[group][joint])
    if tail == "gain":
        return float(person.get("gain") or base.params.gain)
    return float(person[tail])


def table(s: Study) -> str:
    """The docs' table: standard error (estimate/truth) of each parameter by recording set."""
    lines = ["| parameter | " + " | ".join(label for label, _ in SETS) + " |"]
    lines.append("|---|" + "---|" * len(SETS))
    for k in s.keys:
        tail = k[len(P) :]
        cells = []
        for label, _ in SETS:
            res = s.results[label]
            v, t = res.values[k], s.truth[k]
            if tail == "delay":
                lo, hi = res.delay_interval
                cells.append(f"[{lo:.2f}, {hi:.2f}] s ({v:.3f} for {t:.3f})")
            else:
                cells.append(f"{res.std.get(k, math.nan):.4f} ({v / t:.3f})")
        lines.append(f"| {LABEL.get(tail, f'`{tail}`')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _short(key: str) -> str:
    return f"`{key[len(P) :]}`"


def bullets(s: Study) -> str:
    """The docs' bullets after the table, every number from the same run."""
    hc, pc, both = s.results["HC only"], s.results["PC only"], s.results["HC + PC"]
    wk = [k for k in s.keys if k[len(P) :].startswith(("weights.", "posture_gains."))]
    ratio = statistics.median(pc.std[k] / hc.std[k] for k in wk)
    says = "less" if ratio > 1 else "no less"
    out = [
        f"- A PC recording says {says} about the participant's own W and K than an HC "
        f"recording of the same length: standard errors {ratio:.1f} times as large (median "
        f"over W and K), {1 / ratio**2:.2f} of the information."
    ]
    pairs = sorted(
        ((a, b, r) for a, row in both.correlation.items() for b, r in row.items() if a < b),
        key=lambda x: -abs(x[2]),
    )[:3]
    listed = ", ".join(f"{r:+.2f} ({_short(a)}, {_short(b)})" for a, b, r in pairs)
    out.append(f"- The most correlated estimates of HC + PC: {listed}.")
    combos = [d for d in both.directions if len(d["components"]) > 1]
    d = next(
        (d for d in combos if set(d["components"]) <= set(wk)),
        combos[0] if combos else both.directions[0],
    )
    comps = " ".join(f"{c:+.2f} {k[len(P) :]}" for k, c in d["components"].items())
    alone = [both.std[k] for k in d["components"] if k in both.std]
    out.append(
        f"- The least-determined combination of HC + PC is `{comps}` (standard error "
        f"{d['std']:.4f}, against {min(alone):.4f}–{max(alone):.4f} for each of its "
        "parameters alone)."
    )
    alone_keys = sorted((k for k in s.keys if k in both.std), key=lambda k: -both.std[k])[:2]
    corr = [
        max(abs(r) for b, r in both.correlation.get(k, {}).items() if b != k) for k in alone_keys
    ]
    names = " and ".join(_short(k) for k in alone_keys)
    stds = " and ".join(f"{both.std[k]:.4f}" for k in alone_keys)
    corrs = " and ".join(f"{c:.2f}" for c in corr)
    out.append(
        f"- {names} are the least determined parameters of HC + PC (standard errors {stds}; "
        f"their largest correlation with another parameter {corrs})."
    )
    k = P + "max_speed"
    w = s.with_speed
    out.append(
        f"- `max_speed` searched in [1, 9] rad/s (HC + PC) ends at {w.values[k]:.3g} rad/s "
        f"for a truth of {s.max_speed_truth:g} rad/s, with a standard error of "
        f"{w.std[k]:.2g} (log units); the loss is {w.nll:.6g} with it and {both.nll:.6g} "
        f"without it; the recordings' peak joint speed is {s.peak:.2f} rad/s."
    )
    return "\n".join(out)


def printout(s: Study) -> None:
    """The console report of a plain run."""
    print("standard error of each parameter (log units; delay: 95 % profile interval)")
    print("and estimate/truth, by recording set:\n")
    print(table(s))
    print()
    print(bullets(s))
    both = s.results["HC + PC"]
    print("\nleast-determined directions (HC + PC): std along it (log units), components >= 0.2")
    for d in both.directions[:3]:
        comps = ", ".join(f"{c:+.2f} {k[len(P) :]}" for k, c in d["components"].items())
        print(f"  {d['std']:.4f}: {comps}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=5, help="noise seed of the recordings")
    ap.add_argument("--blocks", metavar="DIR", help="print the docs' blocks as JSON; runs in DIR")
    args = ap.parse_args()
    if args.blocks:
        s = study(Path(args.blocks) / "runs", args.jobs, args.seed)
        print(json.dumps({"table": table(s), "bullets": bullets(s)}))
        return 0
    with tempfile.TemporaryDirectory(prefix="fit_ident_") as tmp:
        printout(study(Path(tmp), args.jobs, args.seed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
