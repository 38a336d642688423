"""The ``vehstab`` command line: analysis, precomputation, assessment, reports and log views.

Every subcommand takes ``--json`` for machine-readable output on stdout, and prints text without
it (progress and diagnostics go to stderr). JSON follows one convention for non-finite numbers
(:func:`vehstab_core.cli.common.json_ready`: NaN is null, +inf / -inf the strings "Infinity" /
"-Infinity"). Errors print one line on stderr and exit with
status 2 (bad input or files) without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from dataclasses import dataclass
from types import ModuleType
from typing import Sequence

from .. import __version__
from ..errors import PresetNameWarning, VehstabError
from .common import JSON_CONVENTION

__all__ = ["main", "build_parser"]


@dataclass(frozen=True)
class Command:
    """A subcommand of ``vehstab``: the module of this package that adds its parser
    (``add_commands(subparsers)``, whose parsers ``set_defaults(func=...)``) and its one-line help
    (the same text as the module's ``add_parser(help=...)``; test_cli.py holds them equal)."""

    module: str
    help: str


# The subcommand registry, in the order of `vehstab --help`. A module is imported only when one
# of its subcommands runs (importing them all costs 1.5-2 s: scipy, the estimation, the
# continuation), so `vehstab --help` and a light command start fast.
COMMANDS: dict[str, Command] = {
    "equilibria": Command("analysis", "all equilibria for one input"),
    "bifurcations": Command("analysis", "one-parameter bifurcation diagram (LP and H points)"),
    "boundary": Command("analysis", "two-parameter stability boundary and codim-2 points"),
    "phase": Command("phase", "phase portrait: trajectories, equilibria, separatrices"),
    "precompute": Command("region", "compute the stability region file of a preset (several "
                          "presets: on Dask, with a figure of their critical angles)"),
    "assess": Command("region", "assess states against a region file"),
    "rerun": Command("logs", "convert an MCAP log into a rerun recording / viewer"),
    "log": Command("logs", "inspect, check or recover an MCAP log"),
    "report": Command("report", "reproduction report of the paper (Markdown + PNG)"),
    "identify": Command("estimation",
                        "identify a car's tyres from a driving log; write a preset"),
    "estimate": Command("estimation", "causal sideslip estimates for each row of a log"),
    "limits": Command("limits", "critical steering angles, grip limit and critical speeds of a "
                      "preset (no region file needed)"),
    "scan": Command("scan", "scan many MCAP logs for warning episodes (Dask)"),
}


def command_module(module: str) -> ModuleType:
    """The subcommand module ``vehstab_core.cli.<module>``, imported on first use."""
    return importlib.import_module(f"{__package__}.{module}")  # lazy: the registry, COMMANDS


def _requested(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv``: its first positional word (the top-level parser has no
    option that takes a value), or None (none given, or not a subcommand: argparse says so)."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in COMMANDS else None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser of ``vehstab``. ``argv`` given: only the module of the subcommand it
    names is imported, every other subcommand is listed by its name and help (enough for
    ``--help`` and to parse ``argv``); ``argv`` None: every subcommand's full parser."""
    parser = argparse.ArgumentParser(prog="vehstab", description=__doc__.split("\n")[0],
                                     epilog=JSON_CONVENTION)
    parser.add_argument("--version", action="version", version=f"vehstab {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    if argv is None:
        wanted = {c.module for c in COMMANDS.values()}
    else:
        name = _requested(argv)
        wanted = set() if name is None else {COMMANDS[name].module}
    added: set[str] = set()
    for name, command in COMMANDS.items():
        if command.module not in wanted:
            sub.add_parser(name, help=command.help)
        elif command.module not in added:
            command_module(command.module).add_commands(sub)
            added.add(command.module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``vehstab``; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv).parse_args(argv)

    def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
        print(f"vehstab {args.command}: warning: {message}", file=sys.stderr)

    try:
        # Warnings (e.g. a preset key that differs from its file name) as one line on stderr.
        with warnings.catch_warnings():
            warnings.simplefilter("always", PresetNameWarning)
            warnings.showwarning = show_warning
            return int(args.func(args) or 0)
    except VehstabError as exc:
        print(f"vehstab {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"vehstab {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
