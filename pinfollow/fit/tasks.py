"""The fit's simulation task: one run of a config with overrides, its joint trajectory by value.

:func:`pinfollow.sweep.run_points` returns a run's metrics only; the fit also needs the
simulated joint trajectory (the free-run check against a recording and its plot), so it
has this small task of its own. Like the sweep's ``RunSpec`` it carries the config
mapping and the folder its model path resolves from, and returns everything by value.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Simulation:
    """One run (picklable).

    Attributes:
        config: The config mapping.
        base_dir: Where its relative paths resolve.
        overrides: Dotted-key overrides of this run.
        label: What the run is (kept in the result).
    """

    config: dict[str, Any]
    base_dir: str
    overrides: dict[str, Any]
    label: str = ""


def simulate_run(run: Simulation) -> dict[str, Any]:
    """Simulate ``run``: ``{"label", "q": (K × nq) array, "metrics": {...}}``."""
    import warnings

    from ..config import PinfollowWarning, apply_overrides, build_scenario
    from ..loop import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PinfollowWarning)
        scenario = build_scenario(apply_overrides(run.config, run.overrides), base_dir=run.base_dir)
    traj = simulate(scenario)
    return {"label": run.label, "q": np.array(traj.q), "metrics": traj.metrics()}
