"""MeshCat viewer: live view of a run, replay of a saved run, self-contained HTML export.

Needs the optional ``viz`` extra (``pip install "pinfollow[viz]"``, or ``pip install -e
".[viz]"`` in a checkout); everything else of
pinfollow works without it. Importing this package does not import meshcat: the
functions below do, and raise :class:`ViewerUnavailableError` with the install command
when it is missing.

Layer: an application; imports :mod:`pinfollow.config` and everything below it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..errors import ViewerError, ViewerUnavailableError
from ._deps import INSTALL_HINT, require_meshcat

if TYPE_CHECKING:
    from .live import LiveViewer, live_viewer
    from .playback import export_html, view_run
    from .server import ViewerServer

__all__ = [
    "INSTALL_HINT",
    "LiveViewer",
    "ViewerError",
    "ViewerServer",
    "ViewerUnavailableError",
    "export_html",
    "live_viewer",
    "require_meshcat",
    "view_run",
]

_LAZY = {
    "LiveViewer": "live",
    "live_viewer": "live",
    "export_html": "playback",
    "view_run": "playback",
    "ViewerServer": "server",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        require_meshcat()
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
