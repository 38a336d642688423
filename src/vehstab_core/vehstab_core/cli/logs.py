"""``vehstab rerun`` and ``vehstab log {info,check,recover}``: the log commands of the CLI.

Registered in :mod:`vehstab_core.cli.app`'s ``COMMANDS`` (module ``logs``) and added through
:func:`add_commands`. ``vehstab rerun --region FILE`` draws the overlays of a region file
(:class:`vehstab_core.viz.overlay.RegionFileOverlay`): boundary curves at ``--mu`` (default the
preset's road), the equilibria at each input and the stored basin edge. Every command prints one
line ``vehstab <command>: error: <message naming the file>`` on stderr and returns 2 for bad input;
``--json`` prints a machine-readable result on stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..errors import VehstabError
from ..logs.reader import open_log, recover_log, verify_log
from ..model.params import load_preset
from ..viz.rerun_view import add_rerun_arguments, main_rerun
from .common import JSON_HELP, emit_json, positive_number

__all__ = ["add_commands"]


def _fail(command: str, exc: BaseException) -> int:
    print(f"vehstab {command}: error: {exc}", file=sys.stderr)
    return 2


def _info(args: argparse.Namespace) -> dict[str, Any]:
    with open_log(args.log) as reader:
        s = reader.summary
    return {
        "path": str(s.path), "profile": s.profile, "library": s.library,
        "message_count": s.message_count, "duration_s": s.duration_s,
        "start_time_ns": s.start_time_ns, "end_time_ns": s.end_time_ns,
        "chunk_count": s.chunk_count, "metadata": {k: dict(v) for k, v in s.metadata.items()},
        "topics": {t: {"type": i.type_name, "messages": i.message_count,
                       "qos_profiles": [q.to_dict() for q in i.qos_profiles]}
                   for t, i in s.topics.items()},
    }


def main_log(args: argparse.Namespace) -> int:
    """Run ``vehstab log <action>`` for parsed ``args``; 0 on success, 1 if a check fails, 2 on error."""
    command = f"log {args.action}"
    try:
        if args.action == "info":
            result: dict[str, Any] = _info(args)
            text = (f"{result['path']}: {result['message_count']} messages, "
                    f"{result['duration_s']:.1f} s, topics: "
                    + ", ".join(f"{t} ({v['type']}, {v['messages']})"
                                for t, v in result["topics"].items()))
            status = 0
        elif args.action == "check":
            check = verify_log(args.log)
            result = {"success": check.success, "message": check.message,
                      "decoded_count": check.decoded_count}
            text, status = check.message, (0 if check.success else 1)
        else:
            rec = recover_log(args.log, args.output)
            result = {"success": rec.success, "message": rec.message,
                      "destination": str(rec.destination), "message_count": rec.message_count,
                      "source_complete": rec.source_complete, "valid_bytes": rec.valid_bytes,
                      "source_bytes": rec.source_bytes}
            text, status = rec.message, 0
    except VehstabError as exc:
        return _fail(command, exc)
    if args.json:
        # default=str for paths and the like; then the CLI's convention for NaN and infinities.
        emit_json(json.loads(json.dumps(result, default=str)))
    else:
        print(text, file=sys.stderr if status == 0 else sys.stdout)
    return status


def main_rerun_region(args: argparse.Namespace) -> int:
    """``vehstab rerun`` with the overlays of ``--region`` (if given); 0, or 2 with a message."""
    overlays = None
    if args.region is not None:
        try:
            from ..viz.overlay import load_overlay  # optional extra (viz): only with --region

            expected = None
            if args.config is not None:
                expected = load_preset(args.config).hash
            overlays = load_overlay(args.region, expected, args.mu)
        except VehstabError as exc:
            return _fail("rerun", exc)
        for note in overlays.notes:
            print(f"vehstab rerun: note: {note}", file=sys.stderr)
    elif args.mu is not None or args.config is not None:
        return _fail("rerun", VehstabError("--mu and --config need --region"))
    return main_rerun(args, overlays)


def add_commands(subparsers: Any) -> None:
    """Add ``rerun`` and ``log`` to the ``vehstab`` subcommands."""
    p = subparsers.add_parser("rerun", help="convert an MCAP log into a rerun recording / viewer")
    add_rerun_arguments(p)
    p.add_argument("--region", default=None, metavar="FILE.vsr",
                   help="region file (vehstab precompute) whose boundary curves, equilibria and "
                        "basin edge are drawn over the log")
    p.add_argument("--config", default=None, metavar="PRESET.yaml",
                   help="refuse a --region computed for other model parameters than this preset")
    p.add_argument("--mu", type=positive_number, default=None,
                   help="friction at which the boundary curves are drawn (default: the region's "
                        "preset road); also used for equilibria when a state's friction is NaN")
    p.set_defaults(func=main_rerun_region)

    p = subparsers.add_parser("log", help="inspect, check or recover an MCAP log")
    actions = p.add_subparsers(dest="action", required=True)
    for name, help_text in (("info", "topics, counts, QoS and metadata of a finished log"),
                            ("check", "decode every message; exit 1 if anything is wrong")):
        a = actions.add_parser(name, help=help_text)
        a.add_argument("log", help="MCAP log")
        a.add_argument("--json", action="store_true", help=JSON_HELP)
        a.set_defaults(func=main_log)
    a = actions.add_parser("recover", help="copy the complete chunks of an unfinished log "
                                           "(recorder killed) into a new finished file")
    a.add_argument("log", help="unfinished (or finished) MCAP log")
    a.add_argument("output", help="new file to write (must not exist)")
    a.add_argument("--json", action="store_true", help=JSON_HELP)
    a.set_defaults(func=main_log)
