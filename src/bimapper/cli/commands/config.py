"""``bimapper config``: print (or save) the resolved, validated config."""

from __future__ import annotations

import argparse

from bimapper.cli.commands.common import add_config_arguments, config_from_args
from bimapper.cli.registry import command
from bimapper.config import config_to_yaml, save_config


def _arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--out", help="also write DIR/config.yaml")


@command("config", "Validate a config with overrides and print it resolved", _arguments)
def run(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    print(config_to_yaml(cfg), end="")
    if args.out:
        print(f"# written to {save_config(cfg, args.out)}")
    return 0
