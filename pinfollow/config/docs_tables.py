"""The agent tables of ``docs/config.md``, generated from the classes' declarations.

Each follower and leader class declares its config name, the paper's condition and its
parameters once (:mod:`pinfollow.agents.parameters`); the tables of the ``follower:`` and
``leader:`` sections are written from those declarations between marker lines::

    python -m pinfollow.config.docs_tables --write     # regenerate the tables in docs/config.md
    python -m pinfollow.config.docs_tables --check     # exit 1 when the committed tables are stale

The documentation site fills the blocks afresh each time it is built (``mkdocs.yml``'s
hook ``scripts/docs_hooks.py``), so adding a type to the package needs no edit of the
page; ``--write`` refreshes the committed page for readers of the repository.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..agents.parameters import Parameter
from ..agents.registry import TypeRegistry, declared_parameters
from ..files.atomic import write_text
from ..followers.registry import FOLLOWER_KEYS, FOLLOWERS
from ..leaders.registry import LEADER_KEYS, LEADERS

#: ``docs/config.md`` of a source checkout.
CONFIG_DOC = Path(__file__).resolve().parents[2] / "docs" / "config.md"

#: The keys every agent section has: type, default, meaning.
COMMON_KEYS: dict[str, dict[str, tuple[str, str, str]]] = {
    "follower": {
        "type": (
            "a type below, or `package.module:Class`",
            "`intent-filter`",
            "The follower's law: a built-in type, or the import path of your own "
            "`pinfollow.Follower` subclass ([agents.md](agents.md)).",
        ),
        "weights": ("{joint: weight}", "`{}`", "The follower's own `W`, over `weights`."),
        "module_path": (
            "list of folders",
            "the config's folder",
            "Folders the module of an import-path `type` is imported from when it is not on "
            "`sys.path` (relative to the config); see "
            "[agents.md](agents.md#where-the-module-is-found).",
        ),
    },
    "leader": {
        "type": (
            "a type below, or `package.module:Class`",
            "`paper`",
            "The leader: a built-in type, or the import path of your own `pinfollow.Leader` "
            "subclass ([agents.md](agents.md)).",
        ),
        "weights": ("{joint: weight}", "`{}`", "The leader's own `W`, over `weights`."),
        "module_path": (
            "list of folders",
            "the config's folder",
            "As `follower.module_path`.",
        ),
    },
}


def _md(text: str) -> str:
    """Docstring text for a Markdown cell: double backquotes as single ones, one line."""
    return re.sub(r"``(.+?)``", r"`\1`", " ".join(text.split())).replace("|", "\\|")


def _users(registry: TypeRegistry[Any], name: str) -> list[str]:
    return [t for t, cls in registry.types().items() if name in _names(cls)]


def _names(cls: type) -> list[str]:
    return [p.name for p in declared_parameters(cls)]


def _parameters(registry: TypeRegistry[Any]) -> dict[str, Parameter]:
    out: dict[str, Parameter] = {}
    for cls in registry.types().values():
        for p in declared_parameters(cls):
            out.setdefault(p.name, p)
    return out


def key_table(section: str, registry: TypeRegistry[Any], common: Sequence[str]) -> str:
    """The table of a section's keys: those every agent has, then each declared parameter."""
    lines = ["| key | type | default | used by | meaning |", "|---|---|---|---|---|"]
    for key in common:
        kind, default, doc = COMMON_KEYS[section][key]
        lines.append(f"| `{key}` | {kind} | {default} | every type | {doc} |")
    for name, p in _parameters(registry).items():
        users = ", ".join(f"`{t}`" for t in _users(registry, name))
        lines.append(f"| `{name}` | {p.type_doc()} | {p.default_text()} | {users} | {_md(p.doc)} |")
    return "\n".join(lines)


def type_table(registry: TypeRegistry[Any], *, conditions: bool) -> str:
    """The table of the built-in types: name, (condition), parameters, what it does."""
    head = (
        "| type | condition | parameters | law |" if conditions else "| type | parameters | what |"
    )
    lines = [head, "|---|---|---|---|" if conditions else "|---|---|---|"]
    for name, cls in registry.types().items():
        params = ", ".join(f"`{n}`" for n in _names(cls)) or "—"
        cells = [f"`{name}`"]
        if conditions:
            cells.append(cls.condition or "—")
        cells += [params, _md(cls.description())]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def tables() -> dict[str, str]:
    """Every generated block of ``docs/config.md``, by marker name."""
    return {
        "follower": key_table("follower", FOLLOWERS, FOLLOWER_KEYS)
        + "\n\nTypes:\n\n"
        + type_table(FOLLOWERS, conditions=True),
        "leader": key_table("leader", LEADERS, LEADER_KEYS)
        + "\n\nTypes:\n\n"
        + type_table(LEADERS, conditions=False),
    }


def _begin(name: str) -> str:
    return f"<!-- BEGIN GENERATED {name}: python -m pinfollow.config.docs_tables --write -->"


def _end(name: str) -> str:
    return f"<!-- END GENERATED {name} -->"


def render(text: str) -> str:
    """``text`` (``docs/config.md``) with every generated block replaced by a fresh one.

    Raises:
        ValueError: A block's markers are missing.
    """
    for name, body in tables().items():
        begin, end = _begin(name), _end(name)
        if begin not in text or end not in text:
            raise ValueError(f"no generated block {name!r}: expected the lines {begin} ... {end}")
        start = text.index(begin) + len(begin)
        stop = text.index(end)
        text = text[:start] + "\n" + body + "\n" + text[stop:]
    return text


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``--write`` the tables into the docs, or ``--check`` them."""
    parser = argparse.ArgumentParser(
        prog="python -m pinfollow.config.docs_tables", description=__doc__
    )
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", action="store_true", help="regenerate the tables in place")
    mode.add_argument("--check", action="store_true", help="exit 1 when they are stale")
    parser.add_argument("--file", type=Path, default=CONFIG_DOC, help="the docs file")
    args = parser.parse_args(argv)
    if not args.file.is_file():
        print(f"{args.file}: not found (the docs live in a source checkout; see --file)")
        return 2
    text = args.file.read_text()
    fresh = render(text)
    if args.check:
        if fresh != text:
            print(
                f"{args.file}: the agent tables are stale; run python -m pinfollow.config.docs_tables --write"
            )
            return 1
        print(f"{args.file}: the agent tables are up to date")
        return 0
    if fresh != text:
        write_text(args.file, fresh)
        print(f"{args.file}: agent tables regenerated")
    else:
        print(f"{args.file}: the agent tables were up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
