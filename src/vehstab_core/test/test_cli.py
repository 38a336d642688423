"""The `vehstab` command's subcommand registry (cli/app.py's COMMANDS): every subcommand listed
by `vehstab --help`, the registry in step with the modules' parsers, and an import of the CLI that
loads no subcommand module (so no scipy and no analysis) until a subcommand runs."""
from __future__ import annotations

import argparse
import subprocess
import sys

from vehstab_core.cli import app


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, str]:
    """name -> help of the subcommands of ``parser``, as its --help lists them."""
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return {a.dest: a.help for a in sub._choices_actions}


def test_help_lists_every_subcommand_with_its_help():
    run = subprocess.run([sys.executable, "-m", "vehstab_core.cli", "--help"],
                         capture_output=True, text=True, check=True)
    listing = " ".join(run.stdout.split())  # argparse wraps the help texts
    for name, command in app.COMMANDS.items():
        assert f"{name} {' '.join(command.help.split())}" in listing, name


def test_the_registry_names_what_the_modules_add():
    """The full parser (every module loaded) has exactly the registry's subcommands, each with
    the registry's help, and each added by the module the registry names."""
    full = _subcommands(app.build_parser())
    assert full == {name: c.help for name, c in app.COMMANDS.items()}
    for module in {c.module for c in app.COMMANDS.values()}:
        sub = argparse.ArgumentParser().add_subparsers()
        app.command_module(module).add_commands(sub)
        assert set(sub.choices) == {n for n, c in app.COMMANDS.items() if c.module == module}


def test_a_subcommand_gets_its_own_parser_and_the_others_their_names():
    parser = app.build_parser(["limits", "--speed", "20"])
    args = parser.parse_args(["limits", "--speed", "20"])
    assert args.func.__module__ == "vehstab_core.cli.limits" and args.speed == [20.0]
    assert set(_subcommands(parser)) == set(app.COMMANDS)
    assert _subcommands(app.build_parser(["--help"])) == \
        {name: c.help for name, c in app.COMMANDS.items()}


def test_importing_the_cli_loads_no_subcommand_module_and_no_scipy():
    code = """
import sys
import vehstab_core.cli.app
heavy = ("vehstab_core.analysis", "vehstab_core.numerics", "vehstab_core.estimation",
         "vehstab_core.precompute", "vehstab_core.phaseplane")
light = ("vehstab_core.cli", "vehstab_core.cli.app", "vehstab_core.cli.common")
print(" ".join(m for m in sys.modules if m.split(".")[0] in ("scipy", "matplotlib", "rerun", "dask")
               or m.startswith(heavy) or m.startswith("vehstab_core.cli") and m not in light))
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == []
