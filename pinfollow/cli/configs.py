"""``pinfollow configs [NAME]``: the bundled configs, or one's YAML to start from."""

from __future__ import annotations

import argparse

from .common import add_debug


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``configs`` to the subcommands of ``pinfollow``."""
    configs = sub.add_parser("configs", help="list the bundled configs, runnable by name")
    configs.add_argument(
        "name",
        nargs="?",
        help="print this bundled config's YAML (to start your own: pinfollow configs NAME > my.yaml)",
    )
    add_debug(configs)
    configs.set_defaults(handler=cmd_configs)


def cmd_configs(args: argparse.Namespace) -> int:
    """``pinfollow configs [NAME]``: the bundled configs with their descriptions, or one's YAML.

    A printed config names its model and data by name or by an absolute path, so a copy of
    it (``pinfollow configs ur5_base_leader > my.yaml``) runs from any folder.
    """
    from ..config.catalog import bundled_configs, format_config_list, portable_text

    if args.name is None:
        print(format_config_list(bundled_configs()))
    else:
        print(portable_text(args.name), end="")
    return 0
