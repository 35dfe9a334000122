"""Parameter sweeps: a Cartesian grid of config overrides, run on any Executor, resumable.

A grid is ``{dotted key: [values]}`` (the keys of ``--set``); each point of the product
is one run. A run is named by a hash of the config and its overrides and writes
``OUT/runs/<hash>/metrics.json`` atomically when it finishes, so a rerun skips what is
done. ``OUT/results.csv`` has one row per point: the overrides, then every metric.

Runs go to any :class:`concurrent.futures.Executor` (a process pool by default, so a
Dask ``Client.get_executor()`` works unchanged); with one job and no executor they run
in this process. Against a reference run (e.g. the centralized solution) each row also
gets ``joint_error``, ``task_error`` and ``nullspace_error`` (figs. 2–3).
"""

from .execute import (
    RunSpec,
    SweepResult,
    read_config_source,
    run_one,
    run_points,
    run_sweep,
    validate_points,
)
from .grid import Grid, expand_grid, parse_grid
from .identity import code_fingerprint, run_id
from .mismatch import mismatch_matrix, mismatch_table, plot_mismatch
from .plots import plot_sweep
from .progress import Progress
from .reference import reference_errors
from .results import write_results

__all__ = [
    "Grid",
    "Progress",
    "RunSpec",
    "SweepResult",
    "code_fingerprint",
    "expand_grid",
    "mismatch_matrix",
    "mismatch_table",
    "parse_grid",
    "plot_mismatch",
    "plot_sweep",
    "read_config_source",
    "reference_errors",
    "run_id",
    "run_one",
    "run_points",
    "run_sweep",
    "validate_points",
    "write_results",
]
