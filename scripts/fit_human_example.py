"""The 3-D human example of docs/personalisation.md: record a person, fit it, quote the fit.

Records a synthetic person on configs/human_participant_elbow.yaml (its own lumbar
posture gain, elbow weight and delay; 10 s each of HC and PC on 4 targets) with two
`pinfollow run`, fits it on configs/human_prosthetic_elbow.yaml with `pinfollow fit`
(the arguments of the page, a small tuning), and prints the commands, the identified
parameters against the truth and the free-run errors from the fit's report.json.

    python scripts/fit_human_example.py                 # the commands' outputs, then the table
    python scripts/fit_human_example.py --blocks DIR    # docs' blocks as JSON; runs in DIR

The commands, table and free-run sentence of docs/personalisation.md ("The 3-D human")
are its blocks (scripts/docblocks.py; the slow suite checks them).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pinfollow.cli import main as cli  # noqa: E402

RECORD_CONFIG = "configs/human_participant_elbow.yaml"
FIT_CONFIG = "configs/human_prosthetic_elbow.yaml"
TARGETS = "[[0.35,-0.20,1.15],[0.25,-0.15,1.30],[0.45,-0.25,1.25],[0.30,-0.10,1.00]]"
#: The person's own parameters: (dotted key under leader.participant, value, unit).
PERSON = (
    ("delay", 0.2, " s"),
    ("posture_gains.middle_lumbar_Z", 1.0, ""),
    ("weights.right_elbow_Z", 0.3, ""),
)
CONDITIONS = ("centralized", "intent-filter")
RECORD_ARGS = [
    "--set", f"task.targets={TARGETS}",
    "--set", "task.target_duration=2.5",
    *[a for key, value, _ in PERSON for a in ("--set", f"leader.participant.{key}={value}")],
    "--no-plot",
]  # fmt: skip
FIT_ARGS = [
    "--jobs", "1", "--held-out", "2", "--generations", "1", "--population", "4",
    "--restarts", "0", "--tune-seeds", "1", "--test-seeds", "1", "--no-default-params",
    "--param", "follower.alpha=20:80",
]  # fmt: skip
#: The table's rows: the person's parameters in the page's order.
ROWS = ("posture_gains.middle_lumbar_Z", "weights.right_elbow_Z", "delay")


def commands() -> str:
    """The page's shell commands (a fenced block): what :func:`run_all` runs, in ``hs/``."""
    first, middle, last = (f"--set leader.participant.{k}={v}" for k, v, _ in PERSON)
    return "\n".join(
        [
            "```",
            f"for c in {' '.join(CONDITIONS)}; do",
            f"  pinfollow run {RECORD_CONFIG} --set follower.type=$c \\",
            f"    --set 'task.targets={TARGETS}' \\",
            f"    --set task.target_duration=2.5 {first} \\",
            f"    {middle} \\",
            f"    {last} --no-plot --out hs/$c",
            "done",
            f"pinfollow fit {FIT_CONFIG} hs/{CONDITIONS[0]} hs/{CONDITIONS[1]} --out hs/fit \\",
            "  " + " ".join(FIT_ARGS[:10]) + " \\",
            "  " + " ".join(FIT_ARGS[10:]),
            "```",
        ]
    )


def run_all(root: Path, quiet: bool) -> dict:
    """Run the page's commands with ``root`` as ``hs/``; the fit's report.json."""
    runs = []
    for c in CONDITIONS:
        runs.append(
            ["run", str(REPO / RECORD_CONFIG), "--set", f"follower.type={c}", *RECORD_ARGS]
            + ["--out", str(root / c)]
        )
    fit = ["fit", str(REPO / FIT_CONFIG), *(str(root / c) for c in CONDITIONS)]
    runs.append([*fit, "--out", str(root / "fit"), *FIT_ARGS])
    for args in runs:
        with open(os.devnull, "w") as devnull:
            with contextlib.redirect_stdout(devnull if quiet else sys.stdout):
                code = cli(args)
        if code != 0:
            raise RuntimeError(f"pinfollow {' '.join(args)} exited with {code}")
    return json.loads((root / "fit" / "report.json").read_text(encoding="utf-8"))


def table(report: dict) -> str:
    """Truth against the identified value and its 95 % interval, per parameter of the person."""
    truth = {k: (v, unit) for k, v, unit in PERSON}
    lines = ["| parameter | truth | identified [95 % interval] |", "|---|---|---|"]
    for k in ROWS:
        key = "leader.participant." + k
        value, unit = truth[k]
        got = report["participant"][key]
        lo, hi = report["uncertainty"]["ci95"][key]
        if k == "delay":
            cell = f"{got:.3f}{unit} [{lo:.2f}, {hi:.2f}]"
        else:
            cell = f"{got:.3f} [{lo:.3f}, {hi:.3f}]"
        lines.append(f"| `{k}` | {value}{unit} | {cell} |")
    return "\n".join(lines)


def free_runs(report: dict) -> str:
    """The sentence on the number of parameters and the free runs' errors [rad]."""
    n = len(report["identification"]["parameters"])
    err = report["fit_error"]["free_run_joint_error"]
    floor = report["fit_error"]["free_run_noise_floor"]
    parts = [
        f"{label.split(':', 1)[-1]} {err[label]:.4f} rad from the recording "
        f"(noise floor {floor[label]:.4f})"
        for label in err
    ]
    return f"{n} parameters identified. Free runs: " + ", ".join(parts) + "."


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", metavar="DIR", help="print the docs' blocks as JSON; runs in DIR")
    args = ap.parse_args()
    if args.blocks:
        report = run_all(Path(args.blocks) / "hs", quiet=True)
        made = {"commands": commands(), "table": table(report), "free_runs": free_runs(report)}
        print(json.dumps(made))
        return 0
    with tempfile.TemporaryDirectory(prefix="fit_human_") as tmp:
        report = run_all(Path(tmp) / "hs", quiet=False)
    print()
    print(table(report))
    print()
    print(free_runs(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
