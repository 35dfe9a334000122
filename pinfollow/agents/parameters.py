"""What an agent type declares about its config, and what it is built from.

Every follower and leader class declares its config parameters once, as a tuple of
:class:`Parameter` (name, kind, default, range, meaning). The config reader validates a
section against that declaration, ``SCHEMA`` lists its keys, the "Did you mean" messages
suggest among them and the tables of ``docs/config.md`` are generated from it. The class
is then built from an :class:`~pinfollow.agents.base.AgentContext` (the model, the task,
the agent's weights …) and the validated parameters, by its ``from_config`` class method.

This module knows nothing of YAML: it holds the declarations only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from ..errors import PinfollowError


class _Required:
    """The marker of a parameter without a default."""

    def __repr__(self) -> str:
        return "REQUIRED"


#: The default of a parameter that must be given.
REQUIRED: Any = _Required()

#: What a parameter's value may be (validated by the config reader):
#: ``number`` (a float; ``positive``, ``minimum``, ``allow_inf``), ``integer`` (an integer
#: ≥ 0), ``flag`` (true/false), ``string``, ``choice`` (one of ``choices``), ``mapping``,
#: ``numbers`` (a list of numbers) and ``path`` (a file path, relative to the config;
#: read as an absolute path).
Kind = Literal["number", "integer", "flag", "string", "choice", "mapping", "numbers", "path"]
KINDS: tuple[str, ...] = (
    "number", "integer", "flag", "string", "choice", "mapping", "numbers", "path",
)  # fmt: skip

#: The YAML type each kind is checked as by ``SCHEMA``.
SCHEMA_TYPES: dict[str, type] = {
    "number": float,
    "integer": int,
    "flag": bool,
    "string": str,
    "choice": str,
    "mapping": dict,
    "numbers": list,
    "path": str,
}


@dataclass(frozen=True)
class Parameter:
    """One config parameter of an agent type, declared once on its class.

    Attributes:
        name: The key in the agent's section (``alpha`` for ``follower.alpha``).
        kind: What the value is (see :data:`Kind`).
        doc: What it means, with the unit in brackets (one sentence or two).
        default: The value of an absent (or null) key; :data:`REQUIRED` when the key must
            be given; ``None`` for "nothing" (then ``default_doc`` says what that means).
        positive: For ``number``: the value must be > 0.
        minimum: For ``number``: the smallest value allowed.
        allow_inf: For ``number``: ``±inf`` is allowed (YAML ``.inf`` or ``"inf"``).
        choices: For ``choice``: the allowed strings.
        default_doc: How the docs show a default that is not a plain value (``"zeros"``).
        resolve: Applied to the validated value: its resolved form (e.g. a mapping with
            every default filled in), written to the resolved config and given to
            ``from_config``. A :class:`~pinfollow.errors.PinfollowError` it raises is
            reported at the key.
    """

    name: str
    kind: Kind
    doc: str
    default: Any = REQUIRED
    positive: bool = False
    minimum: float | None = None
    allow_inf: bool = False
    choices: tuple[str, ...] = ()
    default_doc: str | None = None
    resolve: Callable[[Any], Any] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise PinfollowError(f"parameter name must be an identifier, got {self.name!r}")
        if self.kind not in KINDS:
            raise PinfollowError(
                f"parameter {self.name!r}: kind must be one of {', '.join(KINDS)}, "
                f"got {self.kind!r}"
            )
        if self.kind == "choice" and not self.choices:
            raise PinfollowError(f"parameter {self.name!r}: a choice needs its choices")
        if self.kind == "choice" and self.default not in (REQUIRED, None, *self.choices):
            raise PinfollowError(
                f"parameter {self.name!r}: default {self.default!r} is not one of its choices"
            )
        if not self.doc:
            raise PinfollowError(f"parameter {self.name!r}: document what it means (doc=...)")

    @property
    def required(self) -> bool:
        """Whether the key must be given."""
        return self.default is REQUIRED

    def type_doc(self) -> str:
        """The value's type as the docs show it (``number > 0``)."""
        if self.kind == "number":
            if self.positive:
                return "number > 0"
            if self.minimum is not None:
                return f"number ≥ {self.minimum:g}"
            return "number"
        if self.kind == "integer":
            return "integer ≥ 0"
        if self.kind == "flag":
            return "bool"
        if self.kind == "choice":
            return ", ".join(f"`{c}`" for c in self.choices)
        if self.kind == "numbers":
            return "list of numbers"
        if self.kind == "path":
            return "path"
        return self.kind

    def default_text(self) -> str:
        """The default as the docs show it."""
        if self.required:
            return "**required**"
        if self.default_doc is not None:
            return self.default_doc
        value = self.default
        if isinstance(value, bool):
            return f"`{str(value).lower()}`"
        if isinstance(value, float) and math.isinf(value):
            return "`.inf`" if value > 0 else "`-.inf`"
        if isinstance(value, str):
            return f"`{value}`"
        return f"`{value!r}`"
