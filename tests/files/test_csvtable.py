"""``read_numeric_csv``: a byte-order mark is no part of the first column's name."""

from __future__ import annotations

import numpy as np
import pytest

from pinfollow.errors import PinfollowError
from pinfollow.files.csvtable import read_numeric_csv

TABLE = "t,q.hip\n0,0.5\n0.01,0.25\n"


@pytest.mark.parametrize(
    "data",
    [
        b"\xef\xbb\xbf" + TABLE.encode(),  # "CSV UTF-8" of a spreadsheet
        b"\xef\xbb\xbf" + TABLE.replace("\n", "\r\n").encode(),  # ... on Windows
        b"\xef\xbb\xbf\n\n" + TABLE.encode(),  # blank lines before the header
    ],
    ids=["bom", "bom crlf", "bom blank lines"],
)
def test_a_byte_order_mark_is_not_part_of_the_header(tmp_path, data):
    path = tmp_path / "t.csv"
    path.write_bytes(data)
    header, rows = read_numeric_csv(path, check_header=lambda h: h.index("t"))
    assert header == ["t", "q.hip"]
    np.testing.assert_array_equal(rows, [[0, 0.5], [0.01, 0.25]])


def test_a_byte_order_mark_inside_the_file_is_no_number(tmp_path):
    path = tmp_path / "t.csv"
    path.write_bytes(TABLE.encode() + b"\xef\xbb\xbf0.02,0.125\n")
    with pytest.raises(PinfollowError, match="line 4, column 1: not a number"):
        read_numeric_csv(path)
