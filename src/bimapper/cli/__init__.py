"""The ``bimapper`` command line (entry point :func:`main`)."""

from bimapper.cli.app import COMMANDS, command, main

__all__ = ["COMMANDS", "command", "main"]
