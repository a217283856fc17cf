"""Subcommand modules; importing this package registers them all."""

from bimapper.cli.commands import config, demo, rigs

__all__ = ["config", "demo", "rigs"]
