"""The fit's simulation task: one run of a config with overrides, its joint trajectory by value.

:func:`pinfollow.batch.sweep.run_points` returns a run's metrics only; the fit also needs the
simulated joint trajectory (the free-run check against a recording and its plot), so it
has this small task of its own. Like the sweep's ``RunSpec`` it carries the config
mapping and the folder its model path resolves from, and returns everything by value.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..batch.runinputs import RunConfig, RunInputs


@dataclass(frozen=True)
class Simulation:
    """One run (picklable).

    Attributes:
        config: The config mapping.
        base_dir: Where its relative paths resolve.
        overrides: Dotted-key overrides of this run.
        label: What the run is (kept in the result).
        inputs: The files the config reads (their bytes when the run goes to a cluster;
            empty: read where they are, unchecked).
    """

    config: dict[str, Any]
    base_dir: str
    overrides: dict[str, Any]
    label: str = ""
    inputs: RunInputs = field(default_factory=RunInputs)


def simulate_run(run: Simulation) -> dict[str, Any]:
    """Simulate ``run``: ``{"label", "q": (K × nq) array, "metrics": {...}}``."""
    import warnings

    from ..config import PinfollowWarning, apply_overrides, build_scenario
    from ..sim.loop import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PinfollowWarning)
        cfg, base = RunConfig(run.config, run.base_dir, run.inputs).open()
        scenario = build_scenario(apply_overrides(cfg, run.overrides), base_dir=base)
    traj = simulate(scenario)
    return {"label": run.label, "q": np.array(traj.q), "metrics": traj.metrics()}
