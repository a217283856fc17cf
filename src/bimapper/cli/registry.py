"""The subcommand registry: command modules register here, :mod:`bimapper.cli.app` reads it.

Kept apart from the app so that ``app -> commands -> registry`` has no cycle.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass

from bimapper.registry import Registry

__all__ = ["Command", "COMMANDS", "command"]


@dataclass(frozen=True)
class Command:
    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int | None]


COMMANDS: Registry[Command] = Registry("command")


def command(name: str, help: str, arguments: Callable[[argparse.ArgumentParser], None] | None = None):
    """Register the decorated ``run(args) -> exit code | None`` as subcommand ``name``."""

    def register(run: Callable[[argparse.Namespace], int | None]):
        COMMANDS.register(name, Command(name, help, arguments or (lambda parser: None), run))
        return run

    return register
