"""``vehstab identify`` and ``vehstab estimate``: a preset from a driving log, and sideslip
estimates for a log.

``identify`` fits the tyres against a measured sideslip column when the log has one; without one
it identifies jointly with the estimator (:mod:`vehstab_core.estimation.joint`) and says that
this is much less reliable.

Registered in :mod:`vehstab_core.cli.app`'s ``COMMANDS`` (module ``estimation``) and added
through :func:`add_commands`. Errors print one line
``vehstab <command>: error: <message>`` on stderr and return 2.
"""

from __future__ import annotations

import argparse
import csv
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..model.params import Vehicle, load_preset, preset_dir
from ..estimation.estimator import run_estimator
from ..estimation.friction import FrictionEstimator
from ..estimation.identify import IdentifyOptions, identify
from ..estimation.joint import identify_joint
from ..estimation.logdata import GapPolicy, read_csv_log
from ..estimation.mcaplog import read_mcap_log
from ..estimation.presetfile import estimator_settings, write_preset
from ..estimation.sensitivity import sensitivities
from ..estimation.tuning import tune_estimator
from ..estimation.tyrefit import TyrePriors
from .common import emit_json, finite_number, positive_number

__all__ = ["add_commands", "main_identify", "main_estimate"]


def _read(args: argparse.Namespace, gaps: GapPolicy):
    if Path(args.input).suffix.lower() == ".mcap":
        if not args.imu_topic:
            raise InputError(f"{args.input}: an MCAP log needs --imu-topic (sensor_msgs/Imu: "
                             "VehicleState carries no lateral acceleration)")
        return read_mcap_log(args.input, args.imu_topic, args.state_topic, gaps=gaps)
    return read_csv_log(args.input, gaps=gaps)


def _report(idn, tuning, rows, preset_path: Path) -> dict:
    s = idn.samples
    return {
        "preset": str(preset_path),
        "front": idn.front.to_dict(), "rear": idn.rear.to_dict(),
        "rows": {"total": s.rows_total, "used": int(s.t.size), "low_speed": s.rows_low_speed,
                 "high_longitudinal_acceleration": s.rows_high_ax},
        "options": {"min_speed_mps": idn.options.min_speed,
                    "max_longitudinal_acceleration_mps2":
                        idn.options.max_longitudinal_acceleration,
                    "smoothing_window_s": idn.options.smoothing_window,
                    "derivative": "zero-phase Savitzky-Golay (smoothed, non-causal)",
                    "priors": {"c": idn.options.priors.c, "e": idn.options.priors.e}},
        "friction_reached": idn.friction_reached, "friction_implied": idn.friction_implied,
        "road_mu": idn.params.road.mu,
        "estimator_tuning": None if tuning is None else tuning.to_dict(),
        "sensitivities": [r.to_dict() for r in rows],
    }


def _template():
    return load_preset(preset_dir() / "vehicle.yaml")


def _identify_joint(args: argparse.Namespace, log, vehicle: Vehicle) -> int:
    """No measured sideslip: tyres jointly with the estimator (prediction error)."""
    res = identify_joint(log, vehicle, TyrePriors(c=args.c_prior, e=args.e_prior))
    name = args.name or Path(args.out).stem
    header = [f"vehstab preset {name!r}: identified by `vehstab identify` from {args.input}",
              "WITHOUT a measured sideslip angle: jointly with the estimator (prediction "
              "error); much less reliable (docs/real_run.md)"]
    write_preset(args.out, res.params, name, _template(), res.settings, header)
    report = {"preset": str(args.out), "mode": "joint (no measured sideslip)",
              "front": asdict(res.params.tyre_front), "rear": asdict(res.params.tyre_rear),
              "road_mu": res.params.road.mu, "innovation_cost": res.innovation_cost,
              "evaluations": res.evaluations,
              "warning": "no measured sideslip column: identified jointly with the estimator; "
                         "on the public run this is far worse than with a measured beta "
                         "(docs/real_run.md)"}
    if args.json:
        emit_json(report)
    else:
        print(f"warning: {report['warning']}")
        print(f"front {report['front']}\nrear {report['rear']}\nwrote {args.out}")
    return 0


def main_identify(args: argparse.Namespace) -> int:
    """Run ``vehstab identify``; 0 on success."""
    log = _read(args, GapPolicy.INTERPOLATE).window(args.t_start, args.t_end)
    vehicle = Vehicle(args.mass, args.yaw_inertia, args.front_axle_distance,
                      args.rear_axle_distance)
    if log.sideslip_angle is None:
        return _identify_joint(args, log, vehicle)
    opts = IdentifyOptions(max_longitudinal_acceleration=args.max_longitudinal_acceleration,
                           priors=TyrePriors(c=args.c_prior, e=args.e_prior),
                           bootstrap_replicates=args.bootstrap,
                           combined_slip=not args.no_combined_slip)
    idn = identify(log, vehicle, opts)
    start = idn.filter_settings()
    tuning = None if args.no_tune else tune_estimator(idn.params, log, start)
    settings = start if tuning is None else tuning.settings
    rows = [] if args.no_sensitivities else sensitivities(log, idn)
    name = args.name or Path(args.out).stem
    template = _template()
    header = [f"vehstab preset {name!r}: identified by `vehstab identify` from {args.input}",
              f"rows t in [{log.t[0]:g}, {log.t[-1]:g}] s; tyres: front {idn.front.mode.value}, "
              f"rear {idn.rear.mode.value}; mu = mu_ref = friction level reached",
              "node sections copied from the shipped default preset (docs/config.md)"]
    write_preset(args.out, idn.params, name, template, settings, header)
    report = _report(idn, tuning, rows, Path(args.out))
    if args.plots:
        from ..viz.fit_figures import plot_fit  # optional extra: matplotlib, only with --plots

        report["plots"] = [str(p) for p in plot_fit(idn, args.plots)]
    if args.json:
        emit_json(report)
        return 0
    for label, fit in (("front", idn.front), ("rear", idn.rear)):
        ci = "" if fit.interval is None else (f" (95 % {fit.interval.peak_force_low:.0f}.."
                                              f"{fit.interval.peak_force_high:.0f})")
        print(f"{label}: B={fit.tyre.b:.4g} C={fit.tyre.c:.4g} D={fit.tyre.d:.5g} "
              f"E={fit.tyre.e:.4g} [{fit.mode.value}] RMS residual {fit.rms_residual:.0f} N, "
              f"peak {fit.peak_force:.0f} N{ci} at {fit.peak_slip:.4f} rad, data reach "
              f"|alpha| {fit.slip_abs_p995:.4f} rad")
    print(f"friction reached {idn.friction_reached:.3f}, implied by the fit "
          f"{idn.friction_implied:.3f}; rows used {idn.samples.t.size}/{idn.samples.rows_total} "
          f"(low speed {idn.samples.rows_low_speed}, |a_x| high {idn.samples.rows_high_ax})")
    for r in rows:
        crit = ", ".join("none" if math.isinf(c) else f"{c:.4f}" for c in r.critical_steering_angles)
        print(f"  {r.variant:<18} critical delta at {r.speeds} m/s: {crit}")
    print(f"wrote {args.out}")
    return 0


def main_estimate(args: argparse.Namespace) -> int:
    """Run ``vehstab estimate``; 0 on success."""
    preset = load_preset(args.config)
    settings = estimator_settings(preset.nodes)
    log = _read(args, GapPolicy.KEEP)
    est = FrictionEstimator(preset.model, settings) if args.friction else None
    trace = run_estimator(preset.model, settings, log.t, log.steering_angle,
                          log.longitudinal_speed, log.yaw_rate, log.lateral_acceleration,
                          log.longitudinal_acceleration, estimator=est)
    try:
        with open(args.out, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t", "sideslip_angle", "sideslip_angle_stddev", "friction_coefficient",
                        "status", "friction_coefficient_stddev", "friction_status"])
            for i in range(trace.t.size):
                w.writerow([repr(float(trace.t[i])), repr(float(trace.sideslip_angle[i])),
                            repr(float(trace.sideslip_angle_stddev[i])),
                            repr(float(trace.friction_coefficient[i])), trace.status[i].value,
                            repr(float(trace.friction_coefficient_stddev[i])),
                            trace.friction_status[i].value])
    except OSError as exc:
        raise InputError(f"{args.out}: cannot write ({exc.strerror or exc})") from None
    counts = {s.value: trace.status.count(s) for s in set(trace.status)}
    friction = {s.value: trace.friction_status.count(s) for s in set(trace.friction_status)}
    summary = {"rows": int(trace.t.size), "out": args.out, "status_counts": counts,
               "friction_status_counts": friction,
               "step_us_p50": float(np.percentile(trace.step_seconds, 50) * 1e6),
               "step_us_p99": float(np.percentile(trace.step_seconds, 99) * 1e6)}
    if args.json:
        emit_json(summary)
    else:
        print(f"{summary['rows']} rows -> {args.out}; statuses {counts}; friction {friction}")
    return 0


def _add_mcap_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--imu-topic", default=None,
                   help="MCAP input: the sensor_msgs/Imu topic (yaw rate, lateral acceleration)")
    p.add_argument("--state-topic", default="/vehstab/state",
                   help="MCAP input: the VehicleState topic (default /vehstab/state)")


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``identify`` and ``estimate`` to the ``vehstab`` subcommands."""
    p = sub.add_parser("identify", help="identify a car's tyres from a driving log; write a preset")
    p.add_argument("--input", required=True,
                   help="CSV log (columns: docs/real_run.md) or MCAP log (.mcap)")
    _add_mcap_options(p)
    p.add_argument("--mass", type=positive_number, required=True, help="m [kg]")
    p.add_argument("--yaw-inertia", type=positive_number, required=True, help="I_z [kg m^2]")
    p.add_argument("--front-axle-distance", type=positive_number, required=True, help="l_f [m]")
    p.add_argument("--rear-axle-distance", type=positive_number, required=True, help="l_r [m]")
    p.add_argument("--name", default=None, help="preset name (default: the output file's stem)")
    p.add_argument("--out", required=True, help="preset YAML file to write")
    p.add_argument("--t-start", type=finite_number, default=None, help="first time used [s]")
    p.add_argument("--t-end", type=finite_number, default=None, help="rows before this time [s]")
    p.add_argument("--max-longitudinal-acceleration", type=positive_number, default=4.0,
                   help="exclude rows with |a_x| above this [m/s^2] (default 4)")
    p.add_argument("--c-prior", type=finite_number, default=TyrePriors.c,
                   help=f"shape factor C where an axle's peak is not reached (default {TyrePriors.c})")
    p.add_argument("--e-prior", type=finite_number, default=TyrePriors.e,
                   help=f"curvature factor E where an axle's peak is not reached (default {TyrePriors.e})")
    p.add_argument("--bootstrap", type=int, default=100, help="block-bootstrap replicates")
    p.add_argument("--no-combined-slip", action="store_true",
                   help="do not fit the axles' combined-slip coefficients (1 - c |a_x|)")
    p.add_argument("--no-tune", action="store_true",
                   help="keep the estimator's default noise levels")
    p.add_argument("--no-sensitivities", action="store_true",
                   help="skip the critical-angle sensitivities")
    p.add_argument("--plots", default=None, help="directory for the fit figures (PNG)")
    p.add_argument("--json", action="store_true", help="print the fit report as JSON")
    p.set_defaults(func=main_identify)

    p = sub.add_parser("estimate", help="causal sideslip estimates for each row of a log")
    p.add_argument("--config", required=True, help="preset YAML (model + estimator section)")
    p.add_argument("--input", required=True, help="CSV or MCAP log")
    _add_mcap_options(p)
    p.add_argument("--out", required=True, help="CSV to write (t, sideslip_angle, ...)")
    p.add_argument("--friction", action="store_true",
                   help="estimate friction too (a third filter state, reported only where an "
                   "axle works near its peak; docs/real_run.md)")
    p.add_argument("--json", action="store_true", help="print a summary as JSON")
    p.set_defaults(func=main_estimate)
