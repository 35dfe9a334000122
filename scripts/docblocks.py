"""The generated blocks of README.md and docs/: every table and quoted output made by a script.

A block in a Markdown page is written as::

    <!-- made by: python scripts/NAME.py [ARGS] | BLOCK -->
    ...the table, the quoted output...
    <!-- end -->

(``made by (slow):`` for a script that takes more than a few seconds). The script, called
with its ARGS and ``--blocks DIR``, prints one JSON object ``{BLOCK: markdown, ...}`` on its
standard output and writes its figures (PNG) into DIR; the text between the two comments
is exactly that markdown, and a figure of DIR that docs/ holds under the same name has
the same pixels, so a reader sees what the code gives and the page names the command that
makes it. The tests
(``tests/test_docblocks.py``) run every fast script in CI and the slow ones in the slow
suite, so that a figure that drifted from the code fails instead of reaching readers.

    python scripts/docblocks.py              # check every block; exit 1 and a diff if one drifted
    python scripts/docblocks.py --fast       # only the fast blocks
    python scripts/docblocks.py --write      # rewrite the blocks (and docs/ figures) from the code
    python scripts/docblocks.py --list       # the blocks and their commands
"""

from __future__ import annotations

import argparse
import difflib
import json
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: The pages that may hold blocks.
PAGES = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))

BLOCK_RE = re.compile(
    r"<!-- made by(?P<slow> \(slow\))?: (?P<command>[^|>]+?) \| (?P<name>[\w.-]+) -->\n"
    r"(?P<body>.*?)"
    r"<!-- end -->",
    flags=re.S,
)


@dataclass(frozen=True)
class Block:
    """One generated block of a page.

    Attributes:
        page: The Markdown file.
        command: The command as written in the page (``python scripts/NAME.py ARGS``).
        name: The block's name among the script's blocks.
        body: The text between the two comments, as committed.
        slow: Whether the script is left to the slow suite.
    """

    page: Path
    command: str
    name: str
    body: str
    slow: bool

    @property
    def where(self) -> str:
        """``page: command | name`` for messages."""
        page = self.page.relative_to(ROOT) if self.page.is_relative_to(ROOT) else self.page
        return f"{page}: {self.command} | {self.name}"


def blocks_of(page: Path) -> list[Block]:
    """The blocks of one page, in order."""
    text = page.read_text(encoding="utf-8")
    return [
        Block(page, m["command"].strip(), m["name"], m["body"], bool(m["slow"]))
        for m in BLOCK_RE.finditer(text)
    ]


def all_blocks(pages: tuple[Path, ...] = PAGES) -> list[Block]:
    """The blocks of every page."""
    return [b for page in pages for b in blocks_of(page)]


def argv_of(command: str, workdir: Path) -> list[str]:
    """The command as an argument list run with this interpreter, from the repository root.

    Raises:
        ValueError: A command that is not ``python scripts/<name>.py ...`` of this repository.
    """
    parts = shlex.split(command)
    if len(parts) < 2 or parts[0] != "python" or not parts[1].startswith("scripts/"):
        raise ValueError(f"{command!r}: a block's command is `python scripts/<name>.py [ARGS]`")
    if not (ROOT / parts[1]).is_file():
        raise ValueError(f"{command!r}: no file {parts[1]} in the repository")
    return [sys.executable, *parts[1:], "--blocks", str(workdir)]


def generate(command: str, workdir: Path) -> dict[str, str]:
    """Run a block's script (figures into ``workdir``) and return its blocks ``{name: markdown}``.

    Raises:
        RuntimeError: The script failed or did not print a JSON object of strings.
    """
    proc = subprocess.run(
        argv_of(command, workdir), cwd=ROOT, capture_output=True, text=True, check=False
    )
    if proc.returncode != 0:
        raise RuntimeError(f"{command} --blocks failed ({proc.returncode}):\n{proc.stderr}")
    try:
        out = json.loads(proc.stdout)
    except json.JSONDecodeError as exc:
        raise RuntimeError(f"{command} --blocks printed no JSON object: {exc}") from None
    if not isinstance(out, dict) or not all(isinstance(v, str) for v in out.values()):
        raise RuntimeError(f"{command} --blocks: expected a JSON object of strings")
    return out


def expected_bodies(blocks: list[Block], workdir: Path) -> dict[tuple[str, str], str]:
    """What each block should hold today, running each script once (figures into ``workdir``)."""
    made: dict[str, dict[str, str]] = {}
    for i, b in enumerate(blocks):
        if b.command not in made:
            folder = workdir / f"{i:03d}"
            folder.mkdir(parents=True, exist_ok=True)
            made[b.command] = generate(b.command, folder)
    out = {}
    for b in blocks:
        if b.name not in made[b.command]:
            names = ", ".join(sorted(made[b.command]))
            raise RuntimeError(
                f"{b.where}: the script makes no block {b.name!r} (it makes {names})"
            )
        out[(b.command, b.name)] = made[b.command][b.name]
    return out


def body_of(markdown: str) -> str:
    """A script's markdown as it stands between the comments (one trailing newline)."""
    return markdown.rstrip("\n") + "\n"


def drift(block: Block, markdown: str) -> str:
    """A unified diff of the committed block against what the script makes ('' when equal)."""
    want = body_of(markdown)
    if block.body == want:
        return ""
    return "".join(
        difflib.unified_diff(
            block.body.splitlines(keepends=True),
            want.splitlines(keepends=True),
            fromfile=f"{block.where} (committed)",
            tofile=f"{block.where} (today)",
        )
    )


def figures_of(workdir: Path) -> list[Path]:
    """The figures the scripts wrote that docs/ holds under the same name."""
    return sorted(p for p in workdir.glob("*/*.png") if (ROOT / "docs" / p.name).is_file())


def same_pixels(a: Path, b: Path) -> bool:
    """Whether two PNG files show the same image (metadata aside)."""
    import matplotlib.image as mpimg
    import numpy as np

    x, y = mpimg.imread(a), mpimg.imread(b)
    return x.shape == y.shape and bool(np.array_equal(x, y))


def rewrite(page: Path, made: dict[tuple[str, str], str]) -> bool:
    """Rewrite a page's blocks from ``made``; True when the page changed."""
    text = page.read_text(encoding="utf-8")

    def fill(m: re.Match[str]) -> str:
        key = (m["command"].strip(), m["name"])
        if key not in made:
            return m[0]
        head = m[0][: m.start("body") - m.start()]
        return head + body_of(made[key]) + "<!-- end -->"

    new = BLOCK_RE.sub(fill, text)
    if new != text:
        page.write_text(new, encoding="utf-8")
    return new != text


def main(argv: list[str] | None = None) -> int:
    """Check (default), list or rewrite the blocks."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rewrite the blocks")
    ap.add_argument("--fast", action="store_true", help="only the blocks not marked slow")
    ap.add_argument("--list", action="store_true", help="list the blocks")
    ap.add_argument("--only", metavar="SCRIPT", help="only the blocks of this script")
    args = ap.parse_args(argv)
    blocks = all_blocks()
    if args.fast:
        blocks = [b for b in blocks if not b.slow]
    if args.only:
        blocks = [b for b in blocks if args.only in b.command]
    if args.list:
        for b in blocks:
            print(("slow  " if b.slow else "fast  ") + b.where)
        return 0
    with tempfile.TemporaryDirectory(prefix="docblocks-") as tmp:
        workdir = Path(tmp)
        made = expected_bodies(blocks, workdir)
        figures = figures_of(workdir)
        if args.write:
            for page in dict.fromkeys(b.page for b in blocks):
                if rewrite(page, made):
                    print(f"rewrote {page.relative_to(ROOT)}")
            for fig in figures:
                if not same_pixels(fig, ROOT / "docs" / fig.name):
                    shutil.copyfile(fig, ROOT / "docs" / fig.name)
                    print(f"rewrote docs/{fig.name}")
            return 0
        diffs = [d for b in blocks if (d := drift(b, made[(b.command, b.name)]))]
        diffs += [
            f"docs/{fig.name}: not the figure the script makes today\n"
            for fig in figures
            if not same_pixels(fig, ROOT / "docs" / fig.name)
        ]
    for d in diffs:
        sys.stdout.write(d)
    print(f"{len(blocks)} blocks, {len(figures)} figures, {len(diffs)} drifted")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
