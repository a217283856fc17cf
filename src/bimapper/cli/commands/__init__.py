"""Subcommand modules; importing this package registers them all."""

from bimapper.cli.commands import bench, config, demo, rigs

__all__ = ["bench", "config", "demo", "rigs"]
