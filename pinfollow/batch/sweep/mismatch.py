"""Leader-vs-follower assumption heatmaps (figs. 2 and 3c): the matrix, its text, its plot."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np


def mismatch_table(values: Sequence[float], errors: np.ndarray) -> str:
    """Text of a leader-vs-follower assumption heatmap (figs. 2 and 3c).

    Args:
        values: The assumed values (rows: the leader's, columns: the follower's).
        errors: The error of each pair, shape (len(values), len(values)).
    """
    lines = ["mismatch joint error (rows: leader w_F, columns: follower w_F):"]
    lines.append("        " + "".join(f"{v:8g}" for v in values))
    lines += [f"{v:8g}" + "".join(f"{z:8.4f}" for z in errors[i]) for i, v in enumerate(values)]
    spread = np.nanmax(errors, axis=0) - np.nanmin(errors, axis=0)
    lines.append(
        f"range over the leader's assumption, by follower w_F: {np.round(spread, 4).tolist()}"
    )
    return "\n".join(lines)


def mismatch_matrix(
    rows: Iterable[Mapping[str, Any]],
    values: Sequence[float],
    leader_key: str,
    follower_key: str,
    metric: str = "joint_error",
) -> np.ndarray:
    """``metric`` of each (leader's, follower's) assumption of a sweep, as a square array.

    Row i is the leader's ``values[i]``, column j the follower's ``values[j]``; pairs the
    sweep did not run are NaN.
    """
    errors = np.full((len(values), len(values)), np.nan)
    for r in rows:
        errors[values.index(r[leader_key]), values.index(r[follower_key])] = r[metric]
    return errors


def plot_mismatch(ax: Any, values: Sequence[float], errors: np.ndarray, *, title: str,
                  what: str = "w_F", norm: Any = None) -> Any:  # fmt: skip
    """Draw a leader-vs-follower assumption heatmap (figs. 2 and 3c) on a matplotlib axis."""
    im = ax.imshow(errors, origin="lower", cmap="viridis", norm=norm)
    ticks = [f"{v:g}" for v in values]
    ax.set_xticks(range(len(values)), ticks)
    ax.set_yticks(range(len(values)), ticks)
    ax.set_xlabel(f"{what} assumed by the follower")
    ax.set_ylabel(f"{what} assumed by the leader")
    ax.set_title(title)
    for i in range(len(values)):
        for j in range(len(values)):
            ax.text(j, i, f"{errors[i, j]:.3f}", ha="center", va="center", fontsize=7, color="w")
    ax.figure.colorbar(im, ax=ax)
    return im
