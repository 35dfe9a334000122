"""The plot of a sweep: a line (one grid key) or a heatmap (two keys) of a metric."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ...files.atomic import atomic_open
from .execute import SweepResult


def plot_sweep(
    result: SweepResult, path: str | os.PathLike[str], metric: str = "distance_error"
) -> Path | None:
    """A line plot (one grid key) or a heatmap (two keys) of ``metric``; ``None`` otherwise."""
    fig = sweep_figure(result, metric)
    if fig is None:
        return None
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        with atomic_open(path, "wb") as fh:
            fig.savefig(fh, dpi=120, format="png")
    finally:
        plt.close(fig)
    return path


def sweep_figure(result: SweepResult, metric: str = "distance_error") -> Any:
    """The figure of :func:`plot_sweep` (axes labelled with units), or ``None``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ...sim.plotting import axis_label

    keys = list(result.grid)
    if len(keys) not in (1, 2):
        return None
    ok = [r for r in result.rows if r["status"] == "done" and metric in r]
    if not ok:
        return None
    if len(keys) == 1:
        (k,) = keys
        values = result.grid[k]
        ys = [next((r[metric] for r in ok if r[k] == v), np.nan) for v in values]
        fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
        numeric = all(isinstance(v, (int, float)) for v in values)
        xs = values if numeric else list(range(len(values)))
        ax.plot(xs, ys, "o-")
        if not numeric:
            ax.set_xticks(xs, [str(v) for v in values])
        ax.set_xlabel(axis_label(k))
        ax.set_ylabel(axis_label(metric))
    else:
        k1, k2 = keys
        v1, v2 = result.grid[k1], result.grid[k2]
        Z = np.full((len(v1), len(v2)), np.nan)
        for r in ok:
            Z[v1.index(r[k1]), v2.index(r[k2])] = r[metric]
        fig, ax = plt.subplots(figsize=(6.5, 5), constrained_layout=True)
        im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(v2)), [str(v) for v in v2])
        ax.set_yticks(range(len(v1)), [str(v) for v in v1])
        ax.set_xlabel(axis_label(k2))
        ax.set_ylabel(axis_label(k1))
        fig.colorbar(im, ax=ax, label=axis_label(metric))
        for i in range(len(v1)):
            for j in range(len(v2)):
                if np.isfinite(Z[i, j]):
                    ax.text(j, i, f"{Z[i, j]:.3g}", ha="center", va="center", fontsize=7, color="w")
    ax.set_title(f"{metric} over the grid")
    return fig
