"""``vehstab limits``: where a car's limits are, from its preset alone (no region file).

For each ``--speed``: the critical steering angles of the stable set through delta = 0 on both
sides with their boundary type, the grip limit (largest steady lateral acceleration, where it
peaks, plough or stability, the first axle to saturate), the stable intervals and the
subcritical bands. For each ``--steering-angle``: the critical speed of the low-speed
equilibrium. See :mod:`vehstab_core.analysis.limits`.
"""

from __future__ import annotations

import argparse
import math

from ..analysis.limits import (CriticalSpeed, SteeringLimits, critical_speeds, steering_limits)
from ..errors import InputError
from ..model.params import ModelParams, load_preset
from ..phaseplane.cycles import cycle_end
from .common import add_config, emit_json, finite_number

__all__ = ["add_commands"]

DEFAULT_SPEEDS = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
G = 9.80665  # standard gravity, for a_y in g [m/s^2]


def _band_end(ref: ModelParams, speed_eff: float) -> float:
    """Where the subcritical cycle ends at V_eff [m/s]: the phase plane's homoclinic loop."""
    end = cycle_end(ref, speed_eff)
    return end.steering_angle if end.success else math.nan


def _angle(value: float) -> str:
    if math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "+inf" if value > 0 else "-inf"
    return f"{value:+.4f} rad"


def _print_speed(name: str, lim: SteeringLimits) -> None:
    g = lim.grip_left
    print(f"{name} at V_x = {lim.longitudinal_speed:g} m/s, mu = {lim.mu:g} "
          f"(|delta| <= {lim.max_steering_angle:g} rad):")
    for side, sl in (("left", lim.left), ("right", lim.right)):
        print(f"  critical steering angle {side:<5} {_angle(sl.steering_angle):>12}  "
              f"({sl.boundary.name.lower()})")
    if math.isnan(g.max_lateral_acceleration):
        print("  grip limit: n/a (driving straight is not stable)")
    else:
        axle = g.limiting_axle.name.lower() if g.limiting_axle else "n/a"
        print(f"  grip limit: a_y = {g.max_lateral_acceleration:.3f} m/s^2 "
              f"({g.max_lateral_acceleration / G:.3f} g) at delta = +/-{g.steering_angle:.4f} rad,"
              f" {g.kind.value}; {axle} axle saturates first (utilisation front "
              f"{g.front_utilisation:.3f}, rear {g.rear_utilisation:.3f})")
    spans = ", ".join(f"[{s.low:+.4f}, {s.high:+.4f}] ({s.boundary_low.name.lower()}/"
                      f"{s.boundary_high.name.lower()})" for s in lim.stable_intervals)
    print(f"  stable intervals in delta: {spans or 'none'}")
    bands = [b for b in lim.subcritical_bands if b.hopf_steering_angle > 0]
    for b in bands:
        print(f"  subcritical band: |delta| from {b.hopf_steering_angle:.4f} to "
              f"{_angle(b.end_steering_angle)} (l1 = {b.lyapunov_coefficient:+.3g})")
    if not bands:
        print("  subcritical band: none")
    if not lim.success:
        print(f"  warning: continuation incomplete: {lim.message}")


def _print_delta(cs: CriticalSpeed) -> None:
    up = ("+inf (none)" if math.isinf(cs.upper) else
          f"{cs.upper:.3f} m/s ({cs.boundary_upper.name.lower()})")
    if math.isnan(cs.lower):
        print(f"  delta = {cs.steering_angle:+.4f} rad: not stable at {cs.speed_range[0]:g} m/s")
        return
    print(f"  delta = {cs.steering_angle:+.4f} rad: stable from {cs.lower:g} m/s, critical "
          f"speed {up}")


def _cmd_limits(args: argparse.Namespace) -> int:
    preset = load_preset(args.config)
    model = preset.model
    dmax = model.region.steering_angle_max if args.max_steering_angle is None \
        else args.max_steering_angle
    if dmax <= 0 or dmax >= math.pi / 2:
        raise InputError("--max-steering-angle must be in (0, pi/2) rad")
    speeds = args.speed if args.speed else ([] if args.steering_angle else list(DEFAULT_SPEEDS))
    for v in speeds:
        if v <= 0:
            raise InputError(f"--speed must be > 0 m/s, got {v:g}")
    band = None if args.no_bands else _band_end
    rows = [steering_limits(model, v, args.mu, max_steering_angle=dmax,
                            band_end=band) for v in speeds]
    deltas = [critical_speeds(model, d, args.mu, speed_range=tuple(args.speed_range))
              for d in (args.steering_angle or [])]
    if args.plot:
        if len(rows) < 2:
            raise InputError("--plot needs at least two speeds")
        from ..viz.limits import plot_limits  # optional extra (viz): only with --plot

        plot_limits(rows, args.plot, title=preset.name)
    if args.json:
        emit_json({"preset": preset.name, "model_hash": preset.hash,
                   "speeds": [r.to_dict() for r in rows],
                   "steering_angles": [c.to_dict() for c in deltas]})
        return 0
    for r in rows:
        _print_speed(preset.name, r)
    if deltas:
        lo, hi = args.speed_range
        print(f"{preset.name}: critical speeds (V_x in [{lo:g}, {hi:g}] m/s, "
              f"mu = {deltas[0].mu:g}):")
        for c in deltas:
            _print_delta(c)
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``limits``."""
    p = sub.add_parser("limits", help="critical steering angles, grip limit and critical speeds "
                                      "of a preset (no region file needed)")
    add_config(p)
    p.add_argument("--speed", type=finite_number, nargs="+", default=None, metavar="V",
                   help="V_x [m/s] (default 5 10 ... 40 unless --steering-angle is given)")
    p.add_argument("--steering-angle", type=finite_number, nargs="+", default=None, metavar="D",
                   help="delta [rad]: report the critical speed at each")
    p.add_argument("--mu", type=finite_number, default=None, help="road friction [-]; default preset's")
    p.add_argument("--max-steering-angle", type=finite_number, default=None,
                   help="steering range searched, |delta| <= this [rad] (default: the preset's "
                        "model.region.steering_angle_max, 0.3 unless set)")
    p.add_argument("--speed-range", type=finite_number, nargs=2, default=(2.5, 90.0),
                   metavar=("LOW", "HIGH"), help="V_x range for critical speeds [m/s]")
    p.add_argument("--no-bands", action="store_true",
                   help="skip locating the end of each subcritical band (faster)")
    p.add_argument("--plot", default=None, metavar="PNG",
                   help="write the limits against speed to this PNG")
    p.set_defaults(func=_cmd_limits)
