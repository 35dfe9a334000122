"""The optional ``viz`` extra: import MeshCat only when the viewer is asked for."""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType

from ..errors import ViewerUnavailableError


def install_hint() -> str:
    """The command that installs the viewer's dependencies, for where pinfollow runs from.

    From a source checkout (an editable install: the package's folder sits beside the
    project's ``pyproject.toml``) it is ``pip install -e ".[viz]"`` run in the checkout;
    from an installed wheel ``pip install "pinfollow[viz]"``.
    """
    root = Path(__file__).resolve().parents[2]
    pyproject = root / "pyproject.toml"
    try:
        checkout = pyproject.is_file() and 'name = "pinfollow"' in pyproject.read_text("utf-8")
    except (OSError, UnicodeDecodeError):
        checkout = False
    if checkout:
        return f'pip install -e ".[viz]" (in {root})'
    return 'pip install "pinfollow[viz]"'


#: The install command of the viewer's dependencies (:func:`install_hint`).
INSTALL_HINT = install_hint()


def require_meshcat() -> ModuleType:
    """Import and return :mod:`meshcat`.

    Raises:
        ViewerUnavailableError: When meshcat (or one of its own dependencies) is missing,
            with the install command.
    """
    try:
        return importlib.import_module("meshcat")
    except ImportError as exc:
        raise ViewerUnavailableError(
            f"the viewer needs the optional 'viz' dependencies ({exc}); "
            f"install them with: {INSTALL_HINT}"
        ) from exc
