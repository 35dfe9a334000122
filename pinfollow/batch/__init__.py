"""Batches of runs: sweeps, the paper's experiment, executors, clusters, resumable inputs.

:mod:`.sweep` (a grid of overrides, resumable), :mod:`.experiment` (the paper's protocol,
section V, with simulated participants), :mod:`.executors` and :mod:`.cluster` (local
processes or a Dask cluster), :mod:`.options` (their command-line options),
:mod:`.runinputs` (the files a run reads, carried to a worker), :mod:`.environment` (the
code and versions a result depends on), :mod:`.signals` (SIGTERM as an interrupt).

Layer: imports :mod:`pinfollow.config` and everything below it.
"""
