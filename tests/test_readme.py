"""The README and the docs agree with what the code prints and ships.

Its tables against the code (bundled configs, subcommands, extras, the trunk script's
header), every ``pinfollow`` command it shows against the CLI's parser, its getting-started
commands and Python examples run word for word from an empty folder, and every document
the repository cites is in the repository.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import re
import shlex
from pathlib import Path

import pytest
from conftest import REPO

from pinfollow.cli import build_parser, main
from pinfollow.models import bundled

README = (REPO / "README.md").read_text()


def table_after(text: str, heading: str) -> list[list[str]]:
    """The cells of the first Markdown table after ``heading`` (header and rule left out)."""
    start = text.index(heading)
    lines = text[start:].splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("|"))
    rows = []
    for line in lines[first + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]])
    return rows


def code_blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def subcommands() -> set[str]:
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return set(action.choices)


def test_the_configs_table_lists_every_bundled_config():
    names = [re.sub(r"[`*]", "", row[0]) for row in table_after(README, "## Configs")]
    assert sorted(names) == bundled.config_names()
    assert names[0] == bundled.DEFAULT_CONFIG_NAME


def test_the_command_table_lists_every_subcommand():
    rows = table_after(README, "## Command line")
    shown = {shlex.split(row[0].strip("`"))[1] for row in rows}
    assert shown == subcommands()


def test_the_extras_table_lists_every_extra():
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    rows = table_after(README, "| extra | adds | for |")
    assert {row[0].strip("`") for row in rows} == set(extras)


def test_the_trunk_table_header_is_what_the_script_prints():
    spec = importlib.util.spec_from_file_location(
        "trunk_table", REPO / "scripts" / "trunk_table.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    start = README.index("## Trunk use")
    lines = README[start:].splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("|"))
    assert tuple(lines[first : first + 2]) == module.HEADER
    rows = table_after(README, "## Trunk use")
    assert [(r[0], r[1]) for r in rows] == list(module.ROWS)


def _commands(text: str) -> list[str]:
    """Every ``pinfollow ...`` command of the text's code blocks and command table."""
    out = []
    for block in code_blocks(text, "bash") + code_blocks(text, "sh"):
        for line in block.splitlines():
            for part in line.split("#", 1)[0].split("&&"):
                part = part.split(">", 1)[0].strip()
                if part.startswith("pinfollow "):
                    out.append(part)
    for row in table_after(text, "## Command line"):
        out.append(re.sub(r"\[[^\]]*\]", "", row[0].strip("`")))
    return out


@pytest.mark.parametrize(
    "doc", ["README.md", "docs/viewer.md", "docs/reproduction.md", "docs/models.md"]
)
def test_every_command_shown_parses(doc):
    text = (REPO / doc).read_text()
    if "## Command line" not in text:
        text += "\n## Command line\n\n| c |\n|---|\n"
    commands = _commands(text)
    assert commands or doc != "README.md"
    parser = build_parser()
    for command in commands:
        try:
            parser.parse_args(shlex.split(command)[1:])
        except SystemExit:
            pytest.fail(f"{doc}: {command!r} does not parse")


def _getting_started() -> list[str]:
    block = code_blocks(README[README.index("Then, from any folder") :], "bash")[0]
    return [line.split("  #", 1)[0].strip() for line in block.splitlines() if line.strip()]


def test_the_getting_started_commands_run_word_for_word(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    lines = _getting_started()
    assert [shlex.split(line)[1] for line in lines] == [
        "configs",
        "run",
        "view",
        "configs",
        "check",
        "run",
    ]
    for line in lines:
        words = shlex.split(line)
        if words[1] == "view" and importlib.util.find_spec("meshcat") is None:
            continue  # the viz extra
        target = None
        if ">" in words:
            target = tmp_path / words[words.index(">") + 1]
            words = words[: words.index(">")]
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            code = main(words[1:])
        assert code == 0, (line, capsys.readouterr().err)
        if target is not None:
            target.write_text(out.getvalue())
    assert (tmp_path / "runs" / "paper_3link" / "trajectory.png").is_file()
    assert (tmp_path / "runs" / "my_robot" / "metrics.json").is_file()


def test_the_python_examples_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in code_blocks(README, "python"):
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - the README's own examples
    printed = capsys.readouterr().out.splitlines()
    assert 0 <= float(printed[0]) < 1e-3  # paper_3link with alpha = 20 reaches its target
    assert namespace["controller"].summary()["ticks"] == 1
    assert namespace["qdot_F"].shape == (1,)


def _markdown_files() -> list[Path]:
    return [
        REPO / "README.md",
        REPO / "CONTRIBUTING.md",
        REPO / "CHANGELOG.md",
        *sorted((REPO / "docs").glob("*.md")),
    ]


def test_every_document_cited_is_in_the_repository():
    """Links of the Markdown files, and ``docs/*.md`` named in code, resolve; nothing cites a SPEC."""
    for path in _markdown_files():
        text = path.read_text()
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if "://" in target:
                continue
            assert (path.parent / target).exists(), f"{path.name}: link to {target}"
    sources = [*(REPO / "pinfollow").rglob("*.py"), *(REPO / "scripts").glob("*.py"),
               *(REPO / "tests").rglob("*.py"), *(REPO / "configs").glob("*.yaml")]  # fmt: skip
    for path in sources + _markdown_files():
        text = path.read_text()
        for doc in re.findall(r"docs/[\w.-]+\.md", text):
            assert (REPO / doc).is_file(), f"{path.name} cites {doc}"
        if path.name != "test_readme.py":
            assert "SPEC" not in text, f"{path.name} cites a document the repository lacks"


def test_the_site_has_every_page_and_the_api_reference_every_module():
    """mkdocs.yml's nav holds every page of docs/; docs/api.md every public module."""
    yaml = pytest.importorskip("yaml")
    config = yaml.safe_load((REPO / "mkdocs.yml").read_text())
    pages = {next(iter(item.values())) for item in config["nav"]}
    assert pages == {p.name for p in (REPO / "docs").glob("*.md")}
    api = (REPO / "docs" / "api.md").read_text()
    documented = set(re.findall(r"^::: (pinfollow[\w.]*)$", api, flags=re.M))
    package = REPO / "pinfollow"
    modules = set()
    for path in package.rglob("*.py"):
        parts = list(path.relative_to(REPO).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if len(parts) > 1 and not any(p.startswith("_") for p in parts):
            modules.add(".".join(parts))
    assert modules - documented == set(), "modules without a section in docs/api.md"
    assert documented - modules == set(), "sections of docs/api.md without a module"
