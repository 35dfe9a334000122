"""The condition order: a balanced Latin square, its row chosen from the participant ID."""

from __future__ import annotations

import itertools
from collections import Counter

import pytest

from pinfollow.errors import ConfigError
from pinfollow.study.order import condition_order, row_of_participant, williams_square


@pytest.mark.parametrize("n", range(1, 9))
def test_every_condition_once_in_every_row_and_position(n):
    rows = williams_square(n)
    assert len(rows) == (n if n % 2 == 0 or n == 1 else 2 * n)
    for row in rows:
        assert sorted(row) == list(range(n))
    for position in range(n):
        counts = Counter(row[position] for row in rows)
        assert set(counts) == set(range(n))
        assert len(set(counts.values())) == 1  # each condition equally often in each position


@pytest.mark.parametrize("n", range(2, 9))
def test_every_condition_follows_every_other_equally_often(n):
    # carry-over balance: each ordered pair (a, b), a != b, is adjacent equally often
    rows = williams_square(n)
    pairs = Counter((r[i], r[i + 1]) for r in rows for i in range(n - 1))
    want = {(a, b) for a, b in itertools.permutations(range(n), 2)}
    assert set(pairs) == want
    assert set(pairs.values()) == {1 if n % 2 == 0 else 2}


def test_numbered_participants_walk_through_the_rows():
    assert [row_of_participant(f"P{i:02d}", 6)[0] for i in range(1, 8)] == [0, 1, 2, 3, 4, 5, 0]
    assert row_of_participant("s12", 6) == (5, "number 12")
    row, how = row_of_participant("anna", 6)
    assert how == "sha256" and 0 <= row < 6
    assert row_of_participant("anna", 6) == (row, how)  # the same ID, the same row


def test_orders():
    six = ["HC", "FE", "SS", "PC", "PC-S", "PC-N"]
    fixed = condition_order(six, "P03", "fixed")
    assert fixed.conditions == tuple(six) and fixed.row is None
    latin = condition_order(six, "P03", "latin")
    assert latin.row == 2 and sorted(latin.conditions) == sorted(six)
    assert latin.to_json()["latin_row"] == 2
    with pytest.raises(ConfigError, match="--order expects one of latin, fixed"):
        condition_order(six, "P03", "random")
