"""The tables, figures and quoted outputs of README.md and docs/ are what their scripts make today.

Each is a block ``<!-- made by: python scripts/NAME.py ARGS | BLOCK -->`` (scripts/docblocks.py):
the fast scripts run here in CI, the slow ones (the paper's figures, whole experiments) in
the slow suite, so that a number that drifted from the code fails a test.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest
from conftest import REPO

_spec = importlib.util.spec_from_file_location("docblocks", REPO / "scripts" / "docblocks.py")
assert _spec is not None and _spec.loader is not None
docblocks = importlib.util.module_from_spec(_spec)
sys.modules["docblocks"] = docblocks
_spec.loader.exec_module(docblocks)

BLOCKS = docblocks.all_blocks()
FAST = sorted({b.command for b in BLOCKS if not b.slow})
SLOW = sorted({b.command for b in BLOCKS if b.slow})
#: A figure in a page is followed (or preceded), within this many lines, by its command.
NEAR = 4


def check_command(command: str, workdir: Path) -> None:
    """Every block of ``command`` holds what the script makes; its figures match docs/."""
    mine = [b for b in BLOCKS if b.command == command]
    made = docblocks.expected_bodies(mine, workdir)
    drifted = [d for b in mine if (d := docblocks.drift(b, made[(b.command, b.name)]))]
    assert not drifted, (
        "blocks that drifted from the code (python scripts/docblocks.py --write):\n"
        + "".join(drifted)
    )
    for fig in docblocks.figures_of(workdir):
        assert docblocks.same_pixels(fig, REPO / "docs" / fig.name), (
            f"docs/{fig.name} is not what `{command}` makes today"
        )


def test_every_block_comment_is_a_block_with_a_script_of_the_repository(tmp_path):
    for page in docblocks.PAGES:
        text = page.read_text(encoding="utf-8")
        opened = text.count("<!-- made by")
        assert opened == len(docblocks.blocks_of(page)), f"{page.name}: a block comment not closed"
    for b in BLOCKS:
        docblocks.argv_of(b.command, tmp_path)  # raises for a command outside scripts/


def test_the_pages_have_blocks_for_the_figures_that_drifted_before():
    """The figures issue 23 found drifted are generated now (README speed, config examples, fig. 5)."""
    where = {(b.page.name, b.name) for b in BLOCKS}
    assert {
        ("README.md", "readme"),
        ("config.md", "minimal"),
        ("config.md", "did_you_mean"),
    } <= where
    assert {("reproduction.md", n) for n in ("table", "claims", "limits", "khip")} <= where


HEAD = "<!-- made by: python scripts/doc_examples.py | did_you_mean -->"


def test_a_drifted_block_is_found_and_rewritten(tmp_path):
    """The checker itself: a page whose block differs from the script is reported and rewritten."""
    page = tmp_path / "page.md"
    page.write_text(f"before\n{HEAD}\nstale\n<!-- end -->\nafter\n")
    (block,) = docblocks.blocks_of(page)
    made = {"did_you_mean": "fresh text"}
    assert "-stale" in docblocks.drift(block, made["did_you_mean"])
    assert docblocks.rewrite(page, {(block.command, block.name): "fresh text"})
    assert page.read_text() == (f"before\n{HEAD}\nfresh text\n<!-- end -->\nafter\n")
    assert docblocks.drift(docblocks.blocks_of(page)[0], "fresh text") == ""


def test_every_figure_of_the_pages_names_the_command_that_makes_it():
    for page in docblocks.PAGES:
        lines = page.read_text(encoding="utf-8").splitlines()
        for i, line in enumerate(lines):
            for fig in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", line):
                near = "\n".join(lines[max(0, i - NEAR) : i + NEAR + 1])
                assert re.search(r"scripts/\w+\.py|pinfollow \w+|python -m pinfollow", near), (
                    f"{page.name}: {fig} without the command that makes it within {NEAR} lines"
                )


@pytest.mark.parametrize("command", FAST)
def test_fast_blocks_hold_what_the_code_gives(command, tmp_path):
    check_command(command, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("command", SLOW)
def test_slow_blocks_hold_what_the_code_gives(command, tmp_path):
    check_command(command, tmp_path)
