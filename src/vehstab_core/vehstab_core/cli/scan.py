"""``vehstab scan``: many logs through the batch monitor on Dask, one table of episodes."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError
from ..inputs.profiles import PROFILE_NAMES
from ..model.params import load_preset
from ..region.table import RegionGrid, load_region
from .common import emit_json
from .progress import terminal_progress

__all__ = ["add_commands"]


def _progress(json_out: bool):
    bar = terminal_progress(not json_out)
    if bar is not None:
        return lambda done, total, path: bar(done / total, f"{done}/{total} {Path(path).name}")
    if json_out:
        return None
    return lambda done, total, path: print(f"scan: {done}/{total} logs ({Path(path).name})",
                                           file=sys.stderr, flush=True)


def _region_path(args: argparse.Namespace) -> tuple[str, str | None]:
    if args.region:
        expected = load_preset(args.config).hash if args.config else None
        return args.region, expected
    if not args.config:
        raise ConfigError("give --region R.vsr or --config P.yaml")
    from ..fleet.sweep import region_for_config  # reason: fleet is an optional extra

    return region_for_config(args.config, Path(args.out).parent), load_preset(args.config).hash


def _options(args: argparse.Namespace, region: str):
    """The scan's options: with ``--profile`` (or a preset whose monitor/estimator inputs name
    another stack's profile) every log is read through that input profile."""
    from ..fleet.scanlog import ScanOptions  # reason: fleet is an optional extra (dask)
    from ..fleet.stacklog import stack_inputs  # reason: fleet is an optional extra (dask)

    preset = load_preset(args.config) if args.config else None
    if args.profile is None and preset is None:
        return ScanOptions()
    model = preset.model if preset is not None else load_region(region).params
    return ScanOptions(inputs=stack_inputs(args.profile, preset,
                                           model.vehicle.rear_axle_distance))


def _cmd_scan(args: argparse.Namespace) -> int:
    from ..fleet.cluster import connect  # reason: fleet is an optional extra (dask)
    from ..fleet.scan import scan  # reason: fleet is an optional extra (dask)
    from ..fleet.table import write_table  # reason: fleet is an optional extra (dask)

    region, expected = _region_path(args)
    options = _options(args, region)
    with connect(args.scheduler, args.workers) as cluster:
        result = scan(args.paths, region, cluster, options, _progress(args.json), expected)
    out = write_table(result.rows, args.out)
    if args.report:
        from ..viz.fleet_figures import write_report  # reason: viz is an optional extra (matplotlib)

        write_report(result, region, args.report)
    summaries = [r for r in result.rows if getattr(r, "states", None) is not None]
    info = {"out": str(out), "logs": result.logs, "states": result.states,
            "episodes": sum(1 for r in result.rows if not hasattr(r, "states")),
            "errors": sum(1 for r in summaries if r.status == "unreadable"),
            "recovered": sum(1 for r in summaries if r.status == "truncated_recovered"),
            "seconds": result.seconds, "tasks": result.tasks,
            "profile": options.inputs.profile if options.inputs is not None else "vehstab"}
    if args.json:
        emit_json(info)
    else:
        print(f"wrote {out}: {info['logs']} logs, {info['states']} states, {info['episodes']} "
              f"episodes, {info['errors']} unreadable, {info['recovered']} recovered "
              f"(profile {info['profile']}, {info['seconds']:.1f} s)")
    return 0


def precompute_many(args: argparse.Namespace) -> int:
    """``vehstab precompute --config a.yaml b.yaml ... --out-dir DIR``: one Dask task per preset,
    then the critical steering angle of every variant in one figure."""
    from ..fleet.cluster import connect  # reason: fleet is an optional extra (dask)
    from ..fleet.sweep import QUICK_GRID, precompute_variants  # reason: optional extra (dask)
    from ..viz.fleet_figures import plot_critical_angles  # reason: viz is optional (matplotlib)

    if not args.out_dir:
        raise ConfigError("several presets: give --out-dir DIR (not --out)")
    grid = QUICK_GRID if args.quick else RegionGrid()
    if args.no_basins:
        grid = RegionGrid(**{**vars(grid), "basins": False})
    with connect(args.scheduler, args.workers) as cluster:
        variants = precompute_variants(args.config, args.out_dir, cluster, grid)
    figure = plot_critical_angles([(v.preset, load_region(v.region)) for v in variants],
                                  Path(args.out_dir) / "critical_angles.png")
    info = {"regions": [vars(v) for v in variants], "figure": str(figure)}
    if args.json:
        emit_json(info)
    else:
        for v in variants:
            print(f"wrote {v.region} for preset {v.preset} ({v.seconds:.1f} s)")
        print(f"wrote {figure}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``scan``."""
    p = sub.add_parser("scan", help="scan many MCAP logs for warning episodes (Dask)")
    p.add_argument("paths", nargs="+", help="MCAP files or directories (searched recursively)")
    p.add_argument("--region", default=None, help="region file from `vehstab precompute`")
    p.add_argument("--config", default=None,
                   help="preset: checks --region against it, or finds/computes its region")
    p.add_argument("--profile", default=None, choices=PROFILE_NAMES,
                   help="read rosbag2 logs of another stack through this input profile "
                        "(docs/integration.md; default: the preset's monitor/estimator inputs "
                        "profile if it names one, else vehstab = our VehicleState logs)")
    p.add_argument("--out", required=True, help="table to write: EVENTS.csv or EVENTS.parquet")
    p.add_argument("--scheduler", default=None,
                   help="tcp://HOST:PORT of a running Dask scheduler (default: a local cluster; "
                        "the paths must be the same on every worker)")
    p.add_argument("--workers", type=int, default=None,
                   help="local cluster: worker processes (default: one per core)")
    p.add_argument("--report", default=None, help="also write a Markdown report to this dir")
    p.add_argument("--json", action="store_true", help="machine-readable summary on stdout")
    p.set_defaults(func=_cmd_scan)
