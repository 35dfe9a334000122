"""The ``pinfollow`` command line: one module per command.

The commands: ``run``, ``check``, ``configs``, ``models``, ``view``, ``sweep``,
``experiment``, ``fit``, ``serve``, ``device``, ``ik``, ``study``. A command module has
``add_parser(sub)`` (its arguments and its handler) and the handler itself; what several
commands share is in :mod:`pinfollow.cli.common`.

Layer: the top; it wires the others together and may import any of them.
"""

from .app import build_parser, main

__all__ = ["build_parser", "main"]
