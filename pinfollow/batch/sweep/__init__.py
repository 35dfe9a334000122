"""Parameter sweeps: a Cartesian grid of config overrides, run on any Executor, resumable.

A grid is ``{dotted key: [values]}`` (the keys of ``--set``); each point of the product
is one run. A run is named by a hash of its config, its overrides, the bytes of every
file it reads and the code that computes it (:func:`run_id`); this process writes
``OUT/runs/<name>/metrics.json`` when the run finishes, so a rerun skips what is done.
``OUT/results.csv`` has one row per point: the overrides, then every metric.

Runs go to local processes (``jobs``), a Dask cluster (``scheduler``: docs/cluster.md),
or any :class:`concurrent.futures.Executor`; each run is a self-contained task
(:class:`RunSpec`) returning its results by value (:class:`RunOutput`). Against a
reference run (e.g. the centralized solution) each row also gets ``joint_error``,
``task_error`` and ``nullspace_error`` (figs. 2–3).
"""

from .execute import (
    RunOutput,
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
    "RunOutput",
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
