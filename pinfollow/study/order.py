"""The order of the conditions: a balanced Latin square row chosen from the participant ID.

Section V ran every participant through six conditions; a study counterbalances their
order so that learning and fatigue do not favour the conditions that come last. The
square is Williams' design: every condition appears once in every position, and (for an
even number of conditions) follows every other condition exactly once. For an odd number
the square has ``2 n`` rows (each row and its mirror), the smallest balanced design.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Sequence
from dataclasses import dataclass

from ..errors import ConfigError

#: The orders ``--order`` accepts.
ORDERS = ("latin", "fixed")


def williams_square(n: int) -> list[list[int]]:
    """Rows of a balanced Latin square of ``n`` conditions (Williams 1949).

    Args:
        n: Number of conditions (≥ 1).

    Returns:
        ``n`` rows for even ``n``, ``2 n`` for odd ``n`` (> 1); each row a permutation of
        ``range(n)``.
    """
    if n < 1:
        raise ValueError(f"a Latin square needs at least one condition, got {n}")
    if n == 1:
        return [[0]]
    first = [0]
    low, high = 1, n - 1
    while len(first) < n:
        first.append(low)
        low += 1
        if len(first) < n:
            first.append(high)
            high -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2:
        rows += [list(reversed(row)) for row in rows]
    return rows


def row_of_participant(participant: str, n_rows: int) -> tuple[int, str]:
    """The square's row of a participant, and how it was chosen.

    An ID ending in a number (``P07``, ``s12``, ``3``) takes row ``(number − 1) mod
    n_rows``, so participants numbered one after another walk through the rows; any other
    ID takes the row of its SHA-256 digest.

    Returns:
        The row index and ``"number N"`` or ``"sha256"``.
    """
    match = re.search(r"(\d+)$", participant)
    if match:
        number = int(match.group(1))
        return (number - 1) % n_rows, f"number {number}"
    digest = int.from_bytes(hashlib.sha256(participant.encode()).digest()[:8], "big")
    return digest % n_rows, "sha256"


@dataclass(frozen=True)
class ConditionOrder:
    """The conditions in the order a participant runs them.

    Attributes:
        conditions: The conditions, in their running order.
        method: ``"latin"`` or ``"fixed"``.
        row: The Latin square's row (``None`` for ``fixed``).
        rows: How many rows the square has (``None`` for ``fixed``).
        chosen_by: How the row was chosen (``"number 7"``, ``"sha256"``).
    """

    conditions: tuple[str, ...]
    method: str
    row: int | None = None
    rows: int | None = None
    chosen_by: str | None = None

    def to_json(self) -> dict[str, object]:
        """What session.json records."""
        return {
            "method": self.method,
            "conditions": list(self.conditions),
            "latin_row": self.row,
            "latin_rows": self.rows,
            "chosen_by": self.chosen_by,
        }


def condition_order(conditions: Sequence[str], participant: str, method: str) -> ConditionOrder:
    """The running order of ``conditions`` for ``participant``.

    Args:
        conditions: The conditions as listed (``fixed`` keeps this order).
        participant: The participant ID.
        method: ``"latin"`` or ``"fixed"``.

    Raises:
        ConfigError: An unknown method.
    """
    if method not in ORDERS:
        raise ConfigError(f"--order expects one of {', '.join(ORDERS)}, got {method!r}")
    names = tuple(conditions)
    if method == "fixed":
        return ConditionOrder(names, "fixed")
    square = williams_square(len(names))
    row, how = row_of_participant(participant, len(square))
    return ConditionOrder(tuple(names[i] for i in square[row]), "latin", row, len(square), how)
