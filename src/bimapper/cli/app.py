"""The ``bimapper`` command line: the parser built from the command registry, and the entry point.

A subcommand module under ``bimapper/cli/commands/`` registers itself with
:func:`bimapper.cli.registry.command` and is listed in that package's ``__init__``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from bimapper import __version__
from bimapper.cli.registry import COMMANDS, Command, command
from bimapper.errors import BimapperError

__all__ = ["Command", "COMMANDS", "command", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    import bimapper.cli.commands  # noqa: F401  (registers the subcommands)

    parser = argparse.ArgumentParser(
        prog="bimapper",
        description="Bi-Mapper: BEV semantic road maps from surround-view cameras.",
    )
    parser.add_argument("--version", action="version", version=f"bimapper {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        cmd = COMMANDS.get(name)
        cmd.add_arguments(sub.add_parser(name, help=cmd.help, description=cmd.help))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; user errors print ``error: ...`` on stderr and return 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        code = COMMANDS.get(args.command).run(args)
    except BimapperError as exc:
        print(f"bimapper {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return int(code or 0)
