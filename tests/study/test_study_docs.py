"""docs/study.md: its screens come from scripts/study_screens.py and show what they say."""

from __future__ import annotations

import re

import numpy as np
import pytest
from study_helpers import REPO

PIL = pytest.importorskip("PIL.Image")
DOC = REPO / "docs" / "study.md"
SCREENS = (
    "study_participant.png", "study_rest.png", "study_operator.png", "study_participant_3d.png",
    "study_operator_markers.png",
)  # fmt: skip


def _count(path, rgb, tol=12):
    img = np.asarray(PIL.open(path).convert("RGB"), dtype=int)
    return int(np.all(np.abs(img - np.array(rgb)) <= tol, axis=2).sum())


def test_the_screens_are_the_scripts_and_are_shown():
    text = DOC.read_text()
    assert "scripts/study_screens.py" in text and "scripts/bench_study.py" in text
    for name in SCREENS:
        assert f"]({name})" in text
        assert (REPO / "docs" / name).is_file()
        assert name in (REPO / "scripts" / "study_screens.py").read_text()
    for name in ("study_participant.png", "study_participant_3d.png"):
        block = REPO / "docs" / name
        # the chain (light grey), the hand (orange) and the target's ring (green)
        assert _count(block, (0xD0, 0xD4, 0xD8)) > 500
        assert _count(block, (0xF3, 0x9C, 0x12)) > 20
        assert _count(block, (0x2E, 0xCC, 0x71)) > 50
    # the operator's page with a marker not seen: its line in the warning's red
    assert _count(REPO / "docs" / "study_operator_markers.png", (0xB0, 0x00, 0x20), tol=16) > 1500
    # the 3-D page: the target's shadow on the floor (dark green)
    assert _count(REPO / "docs" / "study_participant_3d.png", (0x1E, 0x5E, 0x3B), tol=4) > 20
    rest = REPO / "docs" / "study_rest.png"
    # the rest screen: neither the hand nor the target
    assert _count(rest, (0xF3, 0x9C, 0x12)) == 0 and _count(rest, (0x2E, 0xCC, 0x71)) == 0


def test_the_documented_options_exist():
    from pinfollow.cli.app import build_parser

    parser = build_parser()
    study = parser._subparsers._group_actions[0].choices["study"]  # noqa: SLF001
    options = {o for a in study._actions for o in a.option_strings}  # noqa: SLF001
    for used in set(re.findall(r"(--[a-z][a-z-]+)", DOC.read_text())):
        if used in ("--from", "--fit", "--static"):
            continue  # experiment's, the benchmark's, pinfollow ik's
        assert used in options, used
