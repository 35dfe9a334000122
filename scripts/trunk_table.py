"""Trunk use of a wearable-robot config under several follower types, as a Markdown table.

Runs the config once per follower type and leader assumption (the overrides
``follower.type`` and ``leader.assumes``) through the Python API and prints, per run,
the trunk joints' ``mean_abs_q`` [rad] summed, the follower joints' ``mean_abs_q``
summed, the final and mean task error [m].

Usage:
    python scripts/trunk_table.py configs/human_prosthetic_elbow.yaml
    python scripts/trunk_table.py configs/human_prosthetic_elbow.yaml --blocks DIR  # docs' block

The tables of README.md and docs/models.md are its blocks (scripts/docblocks.py).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import yaml  # noqa: E402

import pinfollow as pf  # noqa: E402

#: The trunk joints of example-robot-data's human.
TRUNK = (
    "middle_lumbar_Z",
    "middle_lumbar_X",
    "middle_thoracic_Z",
    "middle_thoracic_X",
    "middle_thoracic_Y",
)
#: (follower.type, leader.assumes) of each row. With ``assumes: aware`` the leader plans
#: with what the follower really does, so a follower that does not help (fixed) or helps
#: blindly (linear-synergy) still lets the hand reach: the trunk pays for it.
ROWS = (
    ("fixed", "paper"),
    ("fixed", "aware"),
    ("linear-synergy", "paper"),
    ("linear-synergy", "aware"),
    ("intent-filter", "paper"),
)
#: The table's header and alignment rows (the README's trunk table has the same).
HEADER = (
    "| follower | leader assumes | trunk Σ mean\\|q\\| [rad] | follower Σ mean\\|q\\| [rad] "
    "| final error [m] | distance error [m] |",
    "|---|---|---:|---:|---:|---:|",
)


def trunk_row(
    config: str, follower: str, assumes: str = "paper", synergy: dict | None = None
) -> dict[str, float]:
    """Metrics of one run of ``config`` with the follower type ``follower``."""
    overrides: dict = {"follower.type": follower, "leader.assumes": assumes}
    if follower == "linear-synergy" and synergy:
        overrides["follower.synergy"] = synergy
    scenario = pf.load_config(config, overrides=overrides)
    metrics = pf.simulate(scenario).metrics()
    followers = scenario.partition.follower_names
    return {
        "trunk": sum(metrics[f"mean_abs_q.{j}"] for j in TRUNK if f"mean_abs_q.{j}" in metrics),
        "follower": sum(metrics[f"mean_abs_q.{j}"] for j in followers),
        "final_error": metrics["final_error"],
        "distance_error": metrics["distance_error"],
    }


def table(config: str, synergy: dict | None = None) -> str:
    """The Markdown table: one row per (follower, leader assumption) of :data:`ROWS`."""
    lines = list(HEADER)
    for follower, assumes in ROWS:
        row = trunk_row(config, follower, assumes, synergy)
        lines.append(
            f"| {follower} | {assumes} | {row['trunk']:.4f} | {row['follower']:.4f} "
            f"| {row['final_error']:.4f} | {row['distance_error']:.4f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config")
    parser.add_argument(
        "--synergy",
        help="follower.synergy for the linear-synergy run, in YAML "
        "(default: the config's own follower.synergy)",
    )
    parser.add_argument(
        "--blocks", metavar="DIR", help="print the docs' block as JSON (scripts/docblocks.py)"
    )
    args = parser.parse_args(argv)
    synergy = yaml.safe_load(args.synergy) if args.synergy else None
    made = table(args.config, synergy)
    if args.blocks:
        print(json.dumps({"table": made}, ensure_ascii=False))
        return 0
    print(f"Trunk use for `{args.config}` (sums over the trunk joints {', '.join(TRUNK)}):\n")
    print(made)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
