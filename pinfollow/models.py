"""Named models: the bundled ``urdf/`` files and other sources by name."""

from __future__ import annotations

from pathlib import Path

from .errors import ModelError


def resolve_named_model(spec: str) -> Path:
    """Resolve ``SOURCE:NAME`` to a URDF path.

    Raises:
        ModelError: When the source or the name is unknown.
    """
    from .robot import BUNDLED_URDF_DIR

    source, _, name = spec.partition(":")
    if source == "bundled":
        path = BUNDLED_URDF_DIR / f"{name}.urdf"
        if path.is_file():
            return path.resolve()
        names = sorted(p.stem for p in BUNDLED_URDF_DIR.glob("*.urdf"))
        raise ModelError(f"{spec}: no bundled model {name!r}. Bundled models: {', '.join(names)}")
    raise ModelError(f"{spec}: unknown model source {source!r}. Known sources: bundled")
