"""Agent types by name: the built-in ones found in their package, a user's by import path.

A built-in follower (leader) type is a class in a module of :mod:`pinfollow.followers`
(:mod:`pinfollow.leaders`) that sets its own ``type_name``: adding the file is enough, no
list names it. A user's type is named by an import path ``package.module:Class`` (the
form of Python's entry points): the module is imported from ``sys.path`` (installed
packages, ``PYTHONPATH``), or else from the given search folders (a config's
``module_path``, by default the config's own folder), which are then appended to
``sys.path`` of the process; the class must subclass the contract's base class
(:class:`pinfollow.Follower`, :class:`pinfollow.Leader`).
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any, Generic, TypeVar

from ..errors import AgentTypeError, suggest
from .parameters import Parameter

T = TypeVar("T")


def is_import_path(spec: str) -> bool:
    """Whether a type name is an import path (``package.module:Class``) rather than a name."""
    return ":" in spec


class TypeRegistry(Generic[T]):
    """The types of one kind of agent: built-in by name, a user's by import path.

    Args:
        base: The contract every type subclasses (``Follower``, ``Leader``).
        package: The package whose modules hold the built-in types.
        what: ``"follower"`` or ``"leader"`` (for messages).
        common_keys: The keys every section of this kind has (``type``, ``weights`` …):
            no type may declare a parameter of that name.
        order: Sort key of the built-in types (default: by name).
    """

    def __init__(
        self,
        base: type[T],
        package: str,
        what: str,
        common_keys: Sequence[str],
        order: Callable[[type[T]], Any] | None = None,
    ):
        self.base = base
        self.package = package
        self.what = what
        self.common_keys = tuple(common_keys)
        self._order = order
        self._types: dict[str, type[T]] | None = None

    # -- built-in types --------------------------------------------------------------------

    def types(self) -> dict[str, type[T]]:
        """The built-in types by name, found once by importing every module of the package.

        Raises:
            AgentTypeError: Two classes declare the same name, or a declaration is invalid.
        """
        if self._types is None:
            pkg = importlib.import_module(self.package)
            found: dict[str, type[T]] = {}
            for info in pkgutil.iter_modules(pkg.__path__):
                module = importlib.import_module(f"{self.package}.{info.name}")
                for cls in self._declared_in(module):
                    name = type_name(cls)
                    if name in found:
                        raise AgentTypeError(
                            f"{self.what} type {name!r} is declared by both "
                            f"{qualified(found[name])} and {qualified(cls)}"
                        )
                    self.check_declaration(cls)
                    found[name] = cls
            ordered = sorted(found.values(), key=self._order or type_name)
            self._types = {type_name(cls): cls for cls in ordered}
        return self._types

    def _declared_in(self, module: ModuleType) -> list[type[T]]:
        """Classes defined in ``module`` that subclass the base and name themselves."""
        out = []
        for obj in vars(module).values():
            if (
                isinstance(obj, type)
                and issubclass(obj, self.base)
                and obj.__module__ == module.__name__
                and obj.__dict__.get("type_name")
            ):
                out.append(obj)
        return out

    def names(self) -> list[str]:
        """The built-in type names, in order."""
        return list(self.types())

    def parameter_names(self) -> list[str]:
        """Every parameter a built-in type declares (the keys a section may keep)."""
        out: dict[str, None] = {}
        for cls in self.types().values():
            out.update((p.name, None) for p in declared_parameters(cls))
        return list(out)

    # -- lookup ----------------------------------------------------------------------------

    def resolve(self, spec: str, search: Sequence[Path] = ()) -> type[T]:
        """The type named ``spec``: a built-in name or an import path.

        Args:
            spec: ``intent-filter`` or ``package.module:Class``.
            search: Folders to import an import path's module from when ``sys.path``
                does not have it.

        Raises:
            AgentTypeError: An unknown name (with the valid ones and a suggestion), or an
                import path that does not lead to a usable subclass of the base.
        """
        if is_import_path(spec):
            return self.load(spec, search)
        types = self.types()
        if spec in types:
            return types[spec]
        raise AgentTypeError(
            f"expected one of {', '.join(types)}, or an import path 'package.module:Class' "
            f"of your own {self.base.__name__} subclass; got {spec!r}.{suggest(spec, types)}"
        )

    def load(self, spec: str, search: Sequence[Path] = ()) -> type[T]:
        """The class of an import path ``package.module:Class`` (see the module docstring).

        Raises:
            AgentTypeError: A malformed path, a module that cannot be imported (or fails
                while importing), a missing attribute, an object that is not a concrete
                subclass of the base, or an invalid declaration.
        """
        module_name, _, attr = spec.partition(":")
        parts = module_name.split(".")
        if not all(p.isidentifier() for p in parts) or not all(
            a.isidentifier() for a in attr.split(".")
        ):
            raise AgentTypeError(f"expected an import path 'package.module:Class', got {spec!r}")
        module = import_module(module_name, search)
        obj: Any = module
        for part in attr.split("."):
            try:
                obj = vars(obj)[part] if isinstance(obj, ModuleType) else obj.__dict__[part]
            except (KeyError, TypeError, AttributeError):
                defined = [
                    n
                    for n, v in vars(module).items()
                    if isinstance(v, type) and issubclass(v, self.base)
                ]
                raise AgentTypeError(
                    f"module {module_name!r} ({module.__file__}) has no {attr!r}."
                    f"{suggest(attr, defined)} {self.base.__name__} subclasses there: "
                    f"{', '.join(defined) or 'none'}"
                ) from None
        base = self.base
        if not isinstance(obj, type) or not issubclass(obj, base):
            what = (
                f"the class {obj.__name__}" if isinstance(obj, type) else f"a {type(obj).__name__}"
            )
            raise AgentTypeError(f"{spec} is {what}, not a subclass of pinfollow.{base.__name__}")
        if obj in self.types().values():  # a built-in type named by its import path
            return obj
        if inspect.isabstract(obj):
            abstract: frozenset[str] = vars(obj)["__abstractmethods__"]
            missing = ", ".join(sorted(abstract))
            raise AgentTypeError(
                f"{spec} does not implement {missing} (abstract in {base.__name__})"
            )
        self.check_declaration(obj, plugin=True)
        return obj

    def check_declaration(self, cls: type, *, plugin: bool = False) -> None:
        """A type's declarations are usable: parameters are :class:`Parameter` with own names.

        Raises:
            AgentTypeError: Parameters that are not a tuple of Parameter, a repeated name,
                a name every section already has, or (for a user's class) a paper condition.
        """
        params = cls.__dict__.get("parameters", None)
        params = declared_parameters(cls) if params is None else params
        if not isinstance(params, tuple) or not all(isinstance(p, Parameter) for p in params):
            raise AgentTypeError(
                f"{qualified(cls)}.parameters must be a tuple of pinfollow.Parameter"
            )
        names = [p.name for p in params]
        for name in names:
            if names.count(name) > 1:
                raise AgentTypeError(f"{qualified(cls)} declares parameter {name!r} twice")
            if name in self.common_keys:
                raise AgentTypeError(
                    f"{qualified(cls)} declares parameter {name!r}, a key every {self.what} "
                    f"section has ({', '.join(self.common_keys)})"
                )
        if plugin and cls.__dict__.get("condition") is not None:
            raise AgentTypeError(
                f"{qualified(cls)} declares condition {cls.__dict__['condition']!r}: the paper's "
                "conditions are its built-in followers'; leave it None"
            )


def type_name(cls: type) -> str:
    """The config name of a class: its declared ``type_name``."""
    return str(cls.__dict__["type_name"])


def declared_parameters(cls: type) -> tuple[Parameter, ...]:
    """The parameters a class declares (inherited ones included)."""
    for klass in cls.__mro__:
        if "parameters" in klass.__dict__:
            return tuple(klass.__dict__["parameters"])
    return ()


def qualified(cls: type) -> str:
    """``module:Class``, the import path of a class."""
    return f"{cls.__module__}:{cls.__qualname__}"


#: Folders :func:`import_module` put on ``sys.path`` for users' modules (``module_path``).
_PLUGIN_FOLDERS: list[str] = []


def import_module(name: str, search: Sequence[Path] = ()) -> ModuleType:
    """Import a user's module from ``sys.path``, else from one of the ``search`` folders.

    A folder that holds the module (``name.py`` or a package folder of its first part) is
    appended to ``sys.path``, so that the module's own imports and worker processes
    building the same config find it too. In one process that builds configs of several
    studies in turn (a notebook, a test session), a module of the same name that an
    earlier study's folder loaded is never reused: modules loaded from another study's
    folder whose names this folder also holds are forgotten, and this folder is searched
    before the other studies' (:func:`_prefer_folder`).

    Raises:
        AgentTypeError: No such module, or importing it failed (its error is named).
    """
    top = name.split(".")[0]
    home = next((Path(f).resolve() for f in search if _holds(Path(f), top)), None)
    if home is not None:
        _prefer_folder(home)
    try:
        return _import(name)
    except ModuleNotFoundError as exc:
        if not _is_the_module(exc, name):
            raise AgentTypeError(f"importing module {name!r} failed: {exc}") from exc
    folders = [Path(f) for f in search]
    if home is not None:
        try:
            return _import(name)
        except ModuleNotFoundError as exc:
            raise AgentTypeError(f"importing module {name!r} failed: {exc}") from exc
    where = ", ".join(str(f) for f in folders) or "no other folder"
    raise AgentTypeError(
        f"no module named {name!r} on sys.path (installed packages, PYTHONPATH) nor in {where}"
    )


def _holds(folder: Path, top: str) -> bool:
    """Whether ``folder`` holds the module or package ``top``."""
    return (folder / f"{top}.py").is_file() or (folder / top / "__init__.py").is_file()


def _prefer_folder(home: Path) -> None:
    """Make ``home`` the first folder of users' modules on ``sys.path``.

    Modules loaded from another folder of :data:`_PLUGIN_FOLDERS` under a name that
    ``home`` also holds are dropped from ``sys.modules`` (the next import reads ``home``'s);
    the installed packages and ``PYTHONPATH`` keep their place before every such folder.
    """
    others = [Path(f) for f in _PLUGIN_FOLDERS if Path(f) != home]
    if _PLUGIN_FOLDERS[:1] == [str(home)] and str(home) in sys.path:
        return  # already the first: nothing else was loaded since
    for name, module in list(sys.modules.items()) if others else ():
        spec = getattr(module, "__spec__", None)
        origin = spec.origin if spec is not None else None
        if not origin:
            continue
        path = Path(origin).resolve()
        if any(path.is_relative_to(f) for f in others) and _holds(home, name.split(".")[0]):
            del sys.modules[name]
    for folder in [str(home), *map(str, others)]:
        if folder in sys.path:
            sys.path.remove(folder)
    sys.path.extend([str(home), *map(str, others)])
    _PLUGIN_FOLDERS[:] = [str(home), *map(str, others)]
    importlib.invalidate_caches()


def _import(name: str) -> ModuleType:
    """``importlib.import_module``, with any error but a missing module as AgentTypeError."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError:
        raise
    except Exception as exc:  # the user's module failed while being imported
        where = f" ({exc.filename}, line {exc.lineno})" if isinstance(exc, SyntaxError) else ""
        raise AgentTypeError(
            f"importing module {name!r} failed{where}: {type(exc).__name__}: {exc}"
        ) from exc


def _is_the_module(exc: ModuleNotFoundError, name: str) -> bool:
    """Whether the missing module is ``name`` (or a package above it), not one it imports."""
    missing = exc.name or ""
    return name == missing or name.startswith(missing + ".")
