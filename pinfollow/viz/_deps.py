"""The optional ``viz`` extra: import MeshCat only when the viewer is asked for."""

from __future__ import annotations

import importlib
from types import ModuleType

from ..errors import PinfollowError

INSTALL_HINT = "pip install 'pinfollow[viz]'"


class ViewerUnavailableError(PinfollowError, ImportError):
    """The viewer's optional dependencies are not installed."""


class ViewerError(PinfollowError, RuntimeError):
    """The viewer server cannot be started, reached or stopped."""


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
