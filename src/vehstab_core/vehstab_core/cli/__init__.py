"""The `vehstab` command: every subcommand and all argument parsing live here.

Each module registers its subcommands with ``add_commands(subparsers)`` and has them listed in
``app.COMMANDS``, which imports a module only when one of its subcommands runs; :func:`main` is
the console entry point.
"""
from .app import build_parser, main

__all__ = ["main", "build_parser"]
