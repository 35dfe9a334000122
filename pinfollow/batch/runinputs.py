"""The files a run reads: found from its config, hashed for its name, carried with its task.

A run reads the model's URDF (``model.urdf``: a path or a model name), the URDF of each
attached device (``model.attach[i].urdf``), every file-valued parameter of its agents
(declared ``kind="path"``, such as ``leader.recording``) and the Python modules of a
user's follower or leader (``follower.type: package.module:Class``: the class's module,
its packages, and every module loaded from the section's ``module_path`` folders). A
headless run reads no mesh.

* :func:`find_inputs` lists them from the config, without building the scenario, by the
  same resolution the scenario builder uses;
* :class:`InputReader` reads each file once and hashes its bytes: the digests go into
  the run's name (:func:`pinfollow.batch.sweep.run_id`), so a changed file is run again;
* :func:`pack` makes a :class:`RunConfig`: the config, its folder and its inputs, with
  the bytes when the task travels to a worker that may not have the client's paths;
* :meth:`RunConfig.open` (on the worker) writes those bytes into a folder of the worker,
  once per content, and returns the config with its paths pointing there; a task without
  the bytes checks instead that the files still hold what its name was computed from.
"""

from __future__ import annotations

import atexit
import copy
import hashlib
import importlib
import shutil
import sys
import sysconfig
import tempfile
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

from ..errors import InputChangedError, PinfollowError

#: Where a key of the config sits: ``("model", "attach", 0, "urdf")``.
KeyPath = tuple[str | int, ...]


@dataclass(frozen=True)
class InputFile:
    """One file a run reads.

    Attributes:
        role: What it is, as the config names it (``model.urdf``, ``leader.recording``,
            ``module my_followers``): the run's name hashes the digest under this role.
        path: The file on the client (absolute).
        digest: SHA-256 of its bytes (hex), or ``unreadable: <reason>``.
        key: Where the config names it (``None`` for a module).
        module: The dotted name of a Python module (``None`` for a data file).
        package: The module is a package (the file is its ``__init__.py``).
    """

    role: str
    path: str
    digest: str
    key: KeyPath | None = None
    module: str | None = None
    package: bool = False


@dataclass(frozen=True)
class RunInputs:
    """The files of one run, and their bytes when the run travels.

    Attributes:
        files: Every file the run reads.
        data: Digest → bytes of every file (``None``: the worker reads the client's paths).
    """

    files: tuple[InputFile, ...] = ()
    data: Mapping[str, bytes] | None = None

    def digests(self) -> dict[str, str]:
        """Role → digest of every file (what the run's name hashes)."""
        return {f.role: f.digest for f in self.files}


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _excluded_roots() -> list[Path]:
    """Folders of the interpreter and its installed packages (never shipped as a user's module)."""
    paths = sysconfig.get_paths()
    roots = {paths[k] for k in ("stdlib", "platstdlib", "purelib", "platlib") if k in paths}
    roots.add(str(Path(__file__).resolve().parents[1]))  # pinfollow itself
    return [Path(r).resolve() for r in roots]


def _module_file(module: ModuleType) -> Path | None:
    """The ``.py`` file of a module, or ``None`` (built-in, namespace, compiled)."""
    spec = module.__spec__
    origin = spec.origin if spec is not None else None
    if not origin or not origin.endswith(".py"):
        return None
    return Path(origin).resolve()


def plugin_modules(cls: type, search: Sequence[Path]) -> list[tuple[str, Path]]:
    """The modules a user's class needs, as files to hash and to ship.

    They are its module, the packages above it, and every module loaded from the
    ``search`` folders (its helpers), outside the interpreter's installed packages.

    Returns:
        ``(dotted name, file)`` pairs, sorted by name.
    """
    found: dict[str, Path] = {}
    parts = cls.__module__.split(".")
    for i in range(1, len(parts) + 1):
        module = sys.modules.get(".".join(parts[:i]))
        path = _module_file(module) if module is not None else None
        if path is not None:
            found[".".join(parts[:i])] = path
    folders = [Path(f).resolve() for f in search]
    excluded = _excluded_roots()
    for name, module in list(sys.modules.items()):
        if name in found or not isinstance(module, ModuleType):
            continue
        path = _module_file(module)
        if path is None or any(path.is_relative_to(r) for r in excluded):
            continue
        if any(path.is_relative_to(f) for f in folders):
            found[name] = path
    return sorted(found.items())


@dataclass(frozen=True)
class InputRef:
    """A file a run reads, before it is read: its role, its path, where the config names it."""

    role: str
    path: Path
    key: KeyPath | None = None
    module: str | None = None


#: A cache of :func:`plugin_modules` by (class, search folders).
ModuleCache = dict[tuple[type, tuple[Path, ...]], list[tuple[str, Path]]]


def find_inputs(
    cfg: Mapping[str, Any],
    base_dir: str | Path,
    file: str | None = None,
    modules: ModuleCache | None = None,
) -> list[InputRef]:
    """Every file a run of ``cfg`` reads (see the module docstring).

    A reference that does not resolve (a missing file, an unknown type) is left out: the
    run itself then fails and says why.

    Args:
        cfg: The run's config (overrides applied).
        base_dir: The folder its relative paths resolve against.
        file: The config's file (for messages).
        modules: A cache of the modules of users' classes, shared by the runs of a batch.
    """
    from ..agents.parameters import REQUIRED
    from ..agents.registry import declared_parameters
    from ..config.agents import DEFAULT_FOLLOWER, DEFAULT_LEADER, agent_type
    from ..config.reader import Reader
    from ..followers.registry import FOLLOWERS
    from ..leaders.registry import LEADERS
    from ..models.attach import parse_attachments
    from ..models.robot import resolve_urdf_path

    base = Path(base_dir)
    out: list[InputRef] = []

    def urdf(role: str, spec: Any, key: KeyPath) -> None:
        if not isinstance(spec, str):
            return
        try:
            out.append(InputRef(role, resolve_urdf_path(spec, base), key))
        except PinfollowError:
            pass

    model = cfg.get("model")
    if isinstance(model, Mapping):
        urdf("model.urdf", model.get("urdf"), ("model", "urdf"))
        try:
            attachments = parse_attachments(model.get("attach"))
        except PinfollowError:
            attachments = []
        for i, a in enumerate(attachments):
            urdf(f"model.attach[{i}].urdf", a.urdf, ("model", "attach", i, "urdf"))
    reader = Reader(cfg, file)
    for section, registry, default in (
        ("follower", FOLLOWERS, DEFAULT_FOLLOWER),
        ("leader", LEADERS, DEFAULT_LEADER),
    ):
        try:
            sec = reader.section(section, required=False)
            agent = agent_type(reader, section, sec, registry, default, base)
        except PinfollowError:
            continue
        for p in declared_parameters(agent.cls):
            value = sec.get(p.name)
            if value is None and p.default is not REQUIRED:
                value = p.default
            if p.kind == "path" and isinstance(value, str):
                path = (base / value).resolve()
                if path.is_file():
                    out.append(InputRef(f"{section}.{p.name}", path, (section, p.name)))
        if agent.plugin:
            found = modules if modules is not None else {}
            slot = (agent.cls, tuple(agent.search))
            if slot not in found:
                found[slot] = plugin_modules(agent.cls, agent.search)
            for name, path in found[slot]:
                out.append(InputRef(f"module {name}", path, None, name))
    return out


class InputReader:
    """Reads and hashes the input files of many runs, each file once.

    Args:
        keep_data: Keep the bytes (for tasks that travel to other machines).
    """

    def __init__(self, keep_data: bool = False):
        self.keep_data = keep_data
        self.modules: ModuleCache = {}
        self._files: dict[Path, tuple[str, bytes | None]] = {}

    def read(self, path: Path) -> tuple[str, bytes | None]:
        """The digest of a file (``unreadable: ...`` when it cannot be read) and its bytes."""
        if path not in self._files:
            try:
                data: bytes | None = path.read_bytes()
            except OSError as exc:
                self._files[path] = (f"unreadable: {exc.strerror or exc}", None)
            else:
                assert data is not None
                self._files[path] = (_digest(data), data if self.keep_data else None)
        return self._files[path]

    def inputs(self, refs: Sequence[InputRef]) -> RunInputs:
        """The :class:`RunInputs` of these files (bytes included with ``keep_data``)."""
        files = []
        data: dict[str, bytes] = {}
        for ref in refs:
            digest, content = self.read(ref.path)
            files.append(
                InputFile(
                    ref.role,
                    str(ref.path),
                    digest,
                    ref.key,
                    ref.module,
                    ref.module is not None and ref.path.name == "__init__.py",
                )
            )
            if content is not None:
                data[digest] = content
        return RunInputs(tuple(files), data if self.keep_data else None)


@dataclass(frozen=True)
class RunConfig:
    """A run's config with everything it reads: it builds the same scenario on any worker.

    Attributes:
        config: The config mapping (overrides applied).
        base_dir: The folder its relative paths resolve against, on the client.
        inputs: The files it reads (with their bytes when it travels).
    """

    config: dict[str, Any]
    base_dir: str
    inputs: RunInputs = field(default_factory=RunInputs)

    def open(self) -> tuple[dict[str, Any], str]:
        """The config and folder to build the scenario from, here.

        With the bytes: they are written into this process's input folder and the config
        points there (:func:`materialise`). Without: the client's files are read where
        they are, after checking that they still hold what the run's name hashed.

        Raises:
            InputChangedError: A file changed since the run was named, or its bytes do
                not match their digest.
        """
        if self.inputs.data is not None:
            return materialise(self.config, self.inputs)
        verify(self.inputs)
        return self.config, self.base_dir


def pack(
    cfg: Mapping[str, Any],
    base_dir: str | Path,
    file: str | None = None,
    *,
    carry: bool = True,
    reader: InputReader | None = None,
) -> RunConfig:
    """The :class:`RunConfig` of a config: its inputs found, read and hashed.

    Args:
        cfg: The config (overrides applied).
        base_dir: The folder its relative paths resolve against.
        file: The config's file (for messages).
        carry: Carry the files' bytes (for a worker that may not have the client's paths).
        reader: Reads files once across many runs (default: a new one).
    """
    reader = reader or InputReader(keep_data=carry)
    inputs = reader.inputs(find_inputs(cfg, base_dir, file, reader.modules))
    if not carry:
        inputs = RunInputs(inputs.files, None)
    return RunConfig(copy.deepcopy(dict(cfg)), str(base_dir), inputs)


def verify(inputs: RunInputs) -> None:
    """Check that the data files of a run still hold the bytes its name hashed.

    Modules are not re-read: a worker runs the code its process imported.

    Raises:
        InputChangedError: Naming the file and its role.
    """
    for f in inputs.files:
        if f.module is not None or f.digest.startswith("unreadable"):
            continue
        try:
            now = _digest(Path(f.path).read_bytes())
        except OSError as exc:
            raise InputChangedError(
                f"{f.role}: {f.path} can no longer be read ({exc.strerror or exc})"
            ) from None
        if now != f.digest:
            raise InputChangedError(
                f"{f.role}: {f.path} changed after the run was named; run the command again "
                "so that its record matches the file"
            )


# --- the worker's side -------------------------------------------------------------------

_LOCK = threading.Lock()
_ROOT: list[Path] = []  # this process's input folder, made on first use
_ACTIVE: list[str] = []  # module folders this process put on sys.path


def input_root() -> Path:
    """This process's folder of materialised inputs (removed when the process exits)."""
    if not _ROOT:
        root = Path(tempfile.mkdtemp(prefix="pinfollow-inputs-"))
        atexit.register(shutil.rmtree, root, True)
        _ROOT.append(root)
    return _ROOT[0]


def _write_once(path: Path, data: bytes) -> None:
    from ..files.atomic import write_bytes

    if not path.is_file():
        write_bytes(path, data)


def _set_key(cfg: dict[str, Any], key: KeyPath, value: Any) -> None:
    """Set ``cfg[a][b]... = value``; a missing section (a default path parameter's) is made."""
    node: Any = cfg
    for part in key[:-1]:
        if isinstance(part, str) and node.get(part) is None:
            node[part] = {}
        node = node[part]
    node[key[-1]] = value


def materialise(cfg: Mapping[str, Any], inputs: RunInputs) -> tuple[dict[str, Any], str]:
    """Write a run's files into this process's input folder; the config pointing there.

    Data files go to ``files/<digest>/<name>``, modules to ``modules/<digest of the
    set>/<package>/<module>.py``, each written once per content. The config's keys that
    name the files get those paths, a user's agent section gets the modules' folder as its
    ``module_path``, and ``package_dirs`` (meshes only) are dropped. A module of the same
    name loaded by an earlier task from another folder is unloaded first, so each task runs
    the code its name hashed.

    Raises:
        InputChangedError: Bytes that do not match their digest, or a file the client
            could not read.
    """
    assert inputs.data is not None
    root = input_root()
    out = copy.deepcopy(dict(cfg))
    modules = [f for f in inputs.files if f.module is not None]
    for f in inputs.files:
        if f.digest not in inputs.data:
            raise InputChangedError(
                f"{f.role}: {f.path} could not be read on the client: {f.digest}"
            )
        if _digest(inputs.data[f.digest]) != f.digest:
            raise InputChangedError(f"{f.role}: the bytes received do not match their digest")
    with _LOCK:
        for f in inputs.files:
            if f.module is None:
                dest = root / "files" / f.digest / Path(f.path).name
                _write_once(dest, inputs.data[f.digest])
                if f.key is not None:
                    _set_key(out, f.key, str(dest))
        if modules:
            bundle = _digest("".join(f"{f.module}={f.digest};" for f in modules).encode())
            folder = root / "modules" / bundle[:32]
            for f in modules:
                assert f.module is not None
                rel = Path(*f.module.split("."))
                dest = (
                    folder / rel / "__init__.py" if f.package else folder / rel.with_suffix(".py")
                )
                _write_once(dest, inputs.data[f.digest])
            _use_modules(folder, root / "modules", [str(f.module) for f in modules])
            for section in ("follower", "leader"):
                sec = out.get(section)
                if isinstance(sec, dict) and ":" in str(sec.get("type", "")):
                    sec["module_path"] = [str(folder)]
        model = out.get("model")
        if isinstance(model, dict):
            model.pop("package_dirs", None)
            for entry in model.get("attach") or []:
                if isinstance(entry, dict):
                    entry.pop("package_dirs", None)
        base = root / "base"
        base.mkdir(parents=True, exist_ok=True)
    return out, str(base)


def _use_modules(folder: Path, modules_root: Path, names: Sequence[str]) -> None:
    """Make ``folder`` the place the task's modules import from (see :func:`materialise`)."""
    for old in list(_ACTIVE):
        if old != str(folder):
            if old in sys.path:
                sys.path.remove(old)
            _ACTIVE.remove(old)
    for name, module in list(sys.modules.items()):
        path = _module_file(module) if isinstance(module, ModuleType) else None
        stale_copy = path is not None and path.is_relative_to(modules_root)
        if (stale_copy or name in names) and not (path and path.is_relative_to(folder)):
            del sys.modules[name]
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
        _ACTIVE.append(str(folder))
    importlib.invalidate_caches()
