"""Argument helpers shared by subcommands."""

from __future__ import annotations

import argparse

from bimapper.config import Config, load_config


def add_config_arguments(parser: argparse.ArgumentParser, required: bool = False) -> None:
    """``--config NAME|PATH`` and repeatable ``--set key=value``."""
    parser.add_argument(
        "--config", required=required, help="config file or name under configs/ (default: built-in defaults)"
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value, e.g. --set grid.xbound=[-30,30,0.3] (repeatable)",
    )


def config_from_args(args: argparse.Namespace) -> Config:
    return load_config(args.config, args.overrides)
