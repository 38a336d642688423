"""``vehstab equilibria``, ``bifurcations`` and ``boundary``: the analysis of one preset."""

from __future__ import annotations

import argparse

from ..analysis.boundary import stability_boundary
from ..analysis.branches import BoundaryType, bifurcation_diagram
from ..analysis.equilibria import find_equilibria
from ..errors import VehstabError
from ..model.params import Preset, load_preset
from .common import add_config, emit_json, finite_number
from .progress import terminal_progress

__all__ = ["add_commands"]


def _preset(args: argparse.Namespace) -> Preset:
    return load_preset(args.config)


def _cmd_equilibria(args: argparse.Namespace) -> int:
    preset = _preset(args)
    res = find_equilibria(preset.model, args.steering_angle, args.speed, args.mu)
    rows = [e.to_dict() for e in res.equilibria]
    if args.json:
        emit_json(rows)
        return 0
    print(f"{len(rows)} equilibria at delta = {args.steering_angle:g} rad, "
          f"V_x = {args.speed:g} m/s, mu = {res.mu:g} ({preset.name}):")
    for e in res.equilibria:
        ev = ", ".join(f"{z.real:+.4f}{z.imag:+.4f}j" for z in e.eigenvalues)
        print(f"  beta = {e.sideslip_angle:+.5f} rad  r = {e.yaw_rate:+.5f} rad/s  "
              f"{e.kind.value:<15} eig = [{ev}]  util f/r = {e.front_utilisation:.3f}/"
              f"{e.rear_utilisation:.3f}")
    return 0


def _cmd_bifurcations(args: argparse.Namespace) -> int:
    preset = _preset(args)
    rng = None if args.range is None else tuple(args.range)
    if args.vary == "steering_angle":
        if args.speed is None:
            raise VehstabError("--vary steering_angle needs --speed")
        diag = bifurcation_diagram(preset.model, "steering_angle", longitudinal_speed=args.speed,
                                   mu=args.mu, parameter_range=rng)
    else:
        if args.steering_angle is None:
            raise VehstabError("--vary longitudinal_speed needs --steering-angle")
        diag = bifurcation_diagram(preset.model, "longitudinal_speed",
                                   steering_angle=args.steering_angle, mu=args.mu,
                                   parameter_range=rng)
    out = {"vary": diag.vary.value, "parameter_range": list(diag.parameter_range),
           "mu": diag.mu, "points": [p.to_dict() for p in diag.points],
           "branches": len(diag.branches), "success": diag.success, "message": diag.message}
    if args.plot:
        from ..viz.figures import plot_diagram  # optional extra: matplotlib loads only to plot

        plot_diagram(diag, args.plot, title=preset.name)
    if args.json:
        emit_json(out)
        return 0
    print(f"{len(diag.points)} bifurcation points on {len(diag.branches)} branches "
          f"({preset.name}, vary {diag.vary.value}):")
    for p in diag.points:
        extra = ""
        if p.type is BoundaryType.HOPF:
            extra = (f"  l1 = {p.lyapunov_coefficient:+.4g} ({p.verdict}), "
                     f"omega = {p.frequency:.4f} rad/s, stable {p.stable_side}")
        bounds = ("bounds a stable set" if p.bounds_stability else
                  "bounds no stable set (no stable equilibrium meets here)")
        print(f"  {p.type.label:<2} delta = {p.steering_angle:+.5f} rad  "
              f"V_x = {p.longitudinal_speed:7.3f} m/s  beta = {p.sideslip_angle:+.5f}  "
              f"r = {p.yaw_rate:+.5f}  joins {p.joins[0]}+{p.joins[1]}: {bounds}{extra}")
    if diag.points:
        print("  (the critical steering angles of the stable set are in `vehstab limits`)")
    return 0


def _cmd_boundary(args: argparse.Namespace) -> int:
    preset = _preset(args)
    b = stability_boundary(preset.model, progress=terminal_progress(not args.json))
    if args.plot:
        from ..viz.figures import plot_boundary  # optional extra: matplotlib loads only to plot

        plot_boundary(b, preset.model, args.plot, title=preset.name)
    if args.json:
        emit_json(b.to_dict())
        return 0
    print(f"stability boundary of {preset.name} over V_eff in {b.speed_range} m/s, "
          f"|delta| <= {b.max_steering_angle} rad: {len(b.curves)} curves")
    for c in b.curves:
        print(f"  {c.type.label:<2} {c.steering_angle.size:4d} points, delta in "
              f"[{c.steering_angle.min():+.4f}, {c.steering_angle.max():+.4f}] rad, V_eff in "
              f"[{c.speed_eff.min():.2f}, {c.speed_eff.max():.2f}] m/s, bounds stability on "
              f"{100 * c.bounds_stability.mean():.0f} % of it")
    if not b.points:
        print("  no codimension-2 point inside the table")
    for p in b.points:
        print(f"  {p.type:<2} delta = {p.steering_angle:+.5f} rad  V_eff = {p.speed_eff:.4f} m/s")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``equilibria``, ``bifurcations`` and ``boundary``."""
    p = sub.add_parser("equilibria", help="all equilibria for one input")
    add_config(p)
    p.add_argument("--steering-angle", type=finite_number, required=True, help="delta [rad]")
    p.add_argument("--speed", type=finite_number, required=True, help="V_x [m/s]")
    p.add_argument("--mu", type=finite_number, default=None,
                   help="road friction [-]; default preset's")
    p.set_defaults(func=_cmd_equilibria)

    p = sub.add_parser("bifurcations", help="one-parameter bifurcation diagram (LP and H points)")
    add_config(p)
    p.add_argument("--vary", choices=["steering_angle", "longitudinal_speed"], required=True)
    p.add_argument("--steering-angle", type=finite_number, default=None, help="fixed delta [rad]")
    p.add_argument("--speed", type=finite_number, default=None, help="fixed V_x [m/s]")
    p.add_argument("--mu", type=finite_number, default=None, help="road friction [-]")
    p.add_argument("--range", type=finite_number, nargs=2, metavar=("LOW", "HIGH"), default=None,
                   help="range of the varied parameter (default -0.3 0.3 rad or 5 50 m/s)")
    p.add_argument("--plot", default=None, help="write the diagram to this PNG")
    p.set_defaults(func=_cmd_bifurcations)

    p = sub.add_parser("boundary", help="two-parameter stability boundary and codim-2 points")
    add_config(p)
    p.add_argument("--plot", default=None, help="write the (delta, V_x) region to this PNG")
    p.set_defaults(func=_cmd_boundary)
