"""The package's import graph: its layers, no cycles, imports that only point down.

Every ``import`` statement of every module counts, at the top or inside a function (a
lazy import is still a dependency), and under ``if TYPE_CHECKING:`` too (a type-only
import is still a dependency of the reader's picture of the design). Importing ``a.b.c``
imports the package ``a.b`` too, so that is an edge as well (unless ``a.b`` holds the
importing module: it is being imported already); the root package ``pinfollow`` (whose
``__init__`` gathers the public API) is left out.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "pinfollow"
ROOT = "pinfollow"


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imported(name: str, path: Path, known: set[str]) -> set[str]:
    """The package's modules that ``name`` imports (with their parent packages)."""
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets.add(mod)
            targets.update(f"{mod}.{a.name}" for a in node.names)  # `from . import kernels`
    own_packages = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
    out = set()
    for target in targets:
        parts = target.split(".")
        for i in range(2, len(parts) + 1):  # the module and the packages above it
            candidate = ".".join(parts[:i])
            # a package that holds this module is already being imported: not an edge
            if candidate in known and candidate != name and candidate not in own_packages:
                out.add(candidate)
    return out


#: The layers, lowest first (docs/api.md and each subpackage's docstring): a module may
#: import its own layer and those below it, never one above.
LAYERS = (
    "errors", "fast", "files", "models", "law", "agents", "followers", "leaders", "control",
    "sim", "config", "batch", "viz", "bridge", "mocap", "fit", "study", "cli", "__main__",
)  # fmt: skip


def layer_of(module: str) -> int:
    """The rank of a module's layer (``pinfollow.law.task`` → that of ``law``)."""
    top = module.split(".")[1]
    assert top in LAYERS, f"{module} lies in no layer: add its folder to LAYERS"
    return LAYERS.index(top)


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {name: imported(name, path, known) for name, path in mods.items() if name != ROOT}


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph as a list of modules (first = last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_package_has_no_import_cycle():
    cycle = find_cycle(graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_type_only_imports_count_as_edges(tmp_path):
    code = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .b import B\n"
    (tmp_path / "a.py").write_text(code)
    assert imported("pinfollow.a", tmp_path / "a.py", {"pinfollow.b"}) == {"pinfollow.b"}


def test_the_top_level_holds_only_the_face_and_the_layers():
    flat = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert flat == ["__init__.py", "__main__.py", "errors.py"]
    folders = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file())
    assert set(folders) <= set(LAYERS), set(folders) - set(LAYERS)


def upward(edges: dict[str, set[str]]) -> list[str]:
    """The imports of ``edges`` from a lower layer up to a higher one."""
    return sorted(f"{a} -> {b}" for a, bs in edges.items() for b in bs if layer_of(b) > layer_of(a))


def test_imports_only_point_down_the_layers():
    found = upward(graph())
    assert found == [], "imports from a lower layer up to a higher one:\n" + "\n".join(found)


def test_an_upward_import_is_found():
    edges = {"pinfollow.law.task": {"pinfollow.sim.trajectory", "pinfollow.fast.kernels"}}
    assert upward(edges) == ["pinfollow.law.task -> pinfollow.sim.trajectory"]


def test_each_layer_says_what_it_may_import():
    for folder in PACKAGE.iterdir():
        init = folder / "__init__.py"
        if init.is_file():
            doc = ast.get_docstring(ast.parse(init.read_text())) or ""
            assert "Layer:" in doc, f"{init}: its docstring does not say what the layer may import"


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


@pytest.mark.parametrize(
    ("name", "allowed"),
    [
        ("pinfollow.fast.kernels", set()),
        ("pinfollow.errors", set()),
        # its failures are OutputErrors; its JSON is strict JSON (NumPy and the stdlib only)
        ("pinfollow.files.atomic", {"pinfollow.errors", "pinfollow.files.strictjson"}),
        ("pinfollow.files.strictjson", set()),
    ],
)
def test_the_lowest_modules_import_nothing_of_the_package(name, allowed):
    assert graph()[name] <= allowed


def test_math_modules_know_nothing_of_io_or_config():
    edges = graph()
    io = {
        m
        for m in edges
        if m.startswith(("pinfollow.config", "pinfollow.viz", "pinfollow.batch.sweep"))
    }
    io |= {"pinfollow.cli", "pinfollow.batch.experiment"}
    for name in ("pinfollow.law.inverse", "pinfollow.law.kinematics", "pinfollow.law.task",
                 "pinfollow.law.posture", "pinfollow.law.partition", "pinfollow.law.limits",
                 "pinfollow.followers.base", "pinfollow.control.guard", "pinfollow.sim.loop"):  # fmt: skip
        reach = set()
        todo = [name]
        while todo:
            for nxt in edges[todo.pop()]:
                if nxt not in reach:
                    reach.add(nxt)
                    todo.append(nxt)
        assert not reach & io, f"{name} reaches {sorted(reach & io)}"
