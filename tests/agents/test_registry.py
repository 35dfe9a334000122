"""Agent types are declared once, in their class: the registry, SCHEMA and the docs follow.

Adding a follower type to the package is one file: it is found by itself, its keys are
valid config keys, its table row is generated.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import REPO

import pinfollow as pf
from pinfollow.agents.registry import TypeRegistry, declared_parameters
from pinfollow.config import SCHEMA, docs_tables
from pinfollow.errors import AgentTypeError
from pinfollow.followers import CONDITIONS, FOLLOWER_KEYS, FOLLOWERS
from pinfollow.leaders import LEADER_KEYS, LEADERS

PACKAGE = REPO / "pinfollow"


def declared_in_source(folder: Path) -> dict[str, str]:
    """``type_name = "..."`` assignments in class bodies of a folder's modules, read as text."""
    out = {}
    for path in sorted(folder.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                for stmt in node.body:
                    if (
                        isinstance(stmt, ast.Assign)
                        and [getattr(t, "id", None) for t in stmt.targets] == ["type_name"]
                        and isinstance(stmt.value, ast.Constant)
                        and stmt.value.value is not None
                    ):
                        out[stmt.value.value] = f"{path.stem}:{node.name}"
    return out


@pytest.mark.parametrize(("registry", "folder"), [(FOLLOWERS, "followers"), (LEADERS, "leaders")])
def test_every_type_declared_in_the_package_is_registered(registry, folder):
    declared = declared_in_source(PACKAGE / folder)
    types = registry.types()
    assert sorted(types) == sorted(declared)
    for name, cls in types.items():
        assert f"{cls.__module__.rsplit('.', 1)[1]}:{cls.__name__}" == declared[name]


def test_the_papers_conditions_are_followers_once_each_and_come_first():
    conditions = [cls.condition for cls in FOLLOWERS.types().values()]
    assert conditions[: len(CONDITIONS)] == list(CONDITIONS)
    assert all(c is None for c in conditions[len(CONDITIONS) :])  # other types, after them
    assert FOLLOWERS.names()[0] == "intent-filter"


def test_schema_keys_are_the_declared_ones():
    for section, registry, common in (
        ("follower", FOLLOWERS, FOLLOWER_KEYS),
        ("leader", LEADERS, LEADER_KEYS),
    ):
        declared = {p.name for c in registry.types().values() for p in declared_parameters(c)}
        assert set(SCHEMA[section]) == set(common) | declared


def test_unknown_types_suggest_among_the_declared_names():
    with pytest.raises(pf.ConfigError) as info:
        pf.load_config(REPO / "configs" / "paper_3link.yaml", {"follower.type": "linear-synergi"})
    msg = str(info.value)
    assert info.value.key == "follower.type" and "Did you mean 'linear-synergy'" in msg
    assert all(name in msg for name in FOLLOWERS.names()) and "package.module:Class" in msg


def _site_hooks():
    """``scripts/docs_hooks.py``, the documentation site's hooks (mkdocs.yml)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("docs_hooks", REPO / "scripts" / "docs_hooks.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _page(src_uri: str):
    from types import SimpleNamespace

    return SimpleNamespace(file=SimpleNamespace(src_uri=src_uri))


def test_the_site_generates_the_agent_tables_of_config_md():
    """The page the site shows has every declared type, however stale the committed one."""
    hooks = _site_hooks()
    text = docs_tables.CONFIG_DOC.read_text()
    stale = text.replace("| `fixed` | FE |", "| `fixed` | ?? |")
    assert stale != text
    shown = hooks.on_page_markdown(stale, page=_page("config.md"), config=None, files=None)
    assert shown == docs_tables.render(text)
    for name in (*FOLLOWERS.names(), *LEADERS.names()):
        assert f"| `{name}` |" in shown
    assert hooks.on_page_markdown(stale, page=_page("safety.md"), config=None, files=None) == stale
    with pytest.raises(ValueError, match="no generated block"):
        docs_tables.render("no markers here")
    mkdocs = (REPO / "mkdocs.yml").read_text()
    assert "- scripts/docs_hooks.py" in mkdocs.split("hooks:", 1)[1].split("\n\n", 1)[0]


def test_the_check_command_reports_a_stale_table(tmp_path):
    doc = tmp_path / "config.md"
    doc.write_text(
        docs_tables.CONFIG_DOC.read_text().replace("| `fixed` | FE |", "| `fixed` | ?? |")
    )
    assert docs_tables.main(["--check", "--file", str(doc)]) == 1
    assert docs_tables.main(["--write", "--file", str(doc)]) == 0
    assert docs_tables.main(["--check", "--file", str(doc)]) == 0
    assert doc.read_text() == docs_tables.CONFIG_DOC.read_text()


def make_package(tmp_path: Path, files: dict[str, str]) -> str:
    name = f"agents_{abs(hash(tmp_path)) % 10**8}"
    pkg = tmp_path / name
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for file, text in files.items():
        (pkg / file).write_text(textwrap.dedent(text))
    sys.path.insert(0, str(tmp_path))
    return name


WOBBLE = """
    import numpy as np
    import pinfollow as pf

    class Wobble(pf.Follower):
        '''The elbow wobbles at ``amp`` rad/s, whatever the leader does.'''

        type_name = "wobble"
        parameters = (pf.Parameter("amp", "number", "Amplitude [rad/s].", default=0.1),)

        def __init__(self, model, partition, task, posture, amp):
            super().__init__(model, partition, task, posture)
            self.amp = amp

        def step(self, q, xdot, dt):
            return np.full(self.partition.n_follower, self.amp)
"""


def test_a_file_with_a_declared_class_is_a_type_by_itself(tmp_path):
    name = make_package(tmp_path, {"wobble.py": WOBBLE, "helpers.py": "X = 1\n"})
    try:
        registry = TypeRegistry(pf.Follower, name, "follower", FOLLOWER_KEYS)
        assert registry.names() == ["wobble"] and registry.parameter_names() == ["amp"]
        table = docs_tables.type_table(registry, conditions=True)
        assert "| `wobble` | — | `amp` | The elbow wobbles at `amp` rad/s" in table
    finally:
        sys.path.remove(str(tmp_path))


def test_two_classes_with_one_name_are_refused(tmp_path):
    twin = WOBBLE.replace("class Wobble", "class Wobble2")
    name = make_package(tmp_path, {"a.py": WOBBLE, "b.py": twin})
    try:
        with pytest.raises(
            AgentTypeError, match="'wobble' is declared by both .*Wobble.* and .*Wobble2"
        ):
            TypeRegistry(pf.Follower, name, "follower", FOLLOWER_KEYS).types()
    finally:
        sys.path.remove(str(tmp_path))


def test_parameter_declarations_are_checked():
    with pytest.raises(pf.PinfollowError, match="kind must be one of"):
        pf.Parameter("x", "float", "doc")  # type: ignore[arg-type]
    with pytest.raises(pf.PinfollowError, match="identifier"):
        pf.Parameter("max-speed", "number", "doc")
    with pytest.raises(pf.PinfollowError, match="needs its choices"):
        pf.Parameter("mode", "choice", "doc")
    with pytest.raises(pf.PinfollowError, match="not one of its choices"):
        pf.Parameter("mode", "choice", "doc", default="c", choices=("a", "b"))
    with pytest.raises(pf.PinfollowError, match="document what it means"):
        pf.Parameter("x", "number", "")


def test_adding_a_follower_file_to_the_package_is_all_it_takes(tmp_path):
    """A copy of the package with one new file: a config type, a SCHEMA key, a row on the site."""
    copy = tmp_path / "src"
    shutil.copytree(PACKAGE, copy / "pinfollow", ignore=shutil.ignore_patterns("__pycache__"))
    inside = WOBBLE.replace(
        "import pinfollow as pf\n",
        "from ..agents.parameters import Parameter\n    from .base import Follower\n",
    )
    inside = inside.replace("pf.Follower", "Follower").replace("pf.Parameter", "Parameter")
    (copy / "pinfollow" / "followers" / "wobble.py").write_text(textwrap.dedent(inside))
    script = textwrap.dedent(f"""
        import pinfollow as pf
        from pinfollow.config import docs_tables
        from pinfollow.config import SCHEMA
        from pinfollow.followers import FOLLOWERS
        assert pf.__file__.startswith({str(copy)!r}), pf.__file__
        assert "wobble" in FOLLOWERS.names() and "amp" in SCHEMA["follower"]
        s = pf.load_config({str(REPO / "configs" / "paper_3link.yaml")!r},
                           {{"follower.type": "wobble", "follower.amp": 0.2,
                             "simulation.duration": 0.1, "limits.enabled": False}})
        traj = pf.simulate(s)
        assert (traj.qdot[:, 2] == 0.2).all()
        assert s.config["follower"]["amp"] == 0.2
        assert "| `wobble` | — | `amp` |" in docs_tables.tables()["follower"]
        import importlib.util, types
        hooks_file = {str(REPO / "scripts" / "docs_hooks.py")!r}
        spec = importlib.util.spec_from_file_location("docs_hooks", hooks_file)
        hooks = importlib.util.module_from_spec(spec); spec.loader.exec_module(hooks)
        page = types.SimpleNamespace(file=types.SimpleNamespace(src_uri="config.md"))
        committed = open({str(docs_tables.CONFIG_DOC)!r}).read()
        assert "`wobble`" not in committed
        assert "| `wobble` | — | `amp` |" in hooks.on_page_markdown(committed, page=page)
        try:
            pf.load_config({str(REPO / "configs" / "paper_3link.yaml")!r}, {{"follower.type": "wobbel"}})
        except pf.ConfigError as exc:
            assert "Did you mean 'wobble'" in str(exc), exc
        print("ok")
    """)
    env = {**os.environ, "PYTHONPATH": str(copy), "PINFOLLOW_NO_JIT": "1"}
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=env, cwd=tmp_path, timeout=300)  # fmt: skip
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr
