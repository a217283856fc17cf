"""Subcommand modules; importing this package registers them all."""

from bimapper.cli.commands import bench, config, demo, prepare_gt, rigs, synth, viz

__all__ = ["bench", "config", "demo", "prepare_gt", "rigs", "synth", "viz"]
