"""``pinfollow models``: the models a config can name as ``model.urdf``."""

from __future__ import annotations

import argparse

from .common import add_debug


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``models`` to the subcommands of ``pinfollow``."""
    models = sub.add_parser("models", help="list the models a config can name as model.urdf")
    add_debug(models)
    models.set_defaults(handler=cmd_models)


def cmd_models(args: argparse.Namespace) -> int:
    """``pinfollow models``: the bundled and example-robot-data models, by name."""
    from ..models.catalog import format_model_list, list_models

    print(format_model_list(list_models()))
    return 0
