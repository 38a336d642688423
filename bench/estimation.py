#!/usr/bin/env python3
"""Bench of identification and sideslip estimation on the real run: bench/results/estimation.json.

    python3 bench/estimation.py RUN_DIR [--bootstrap N] [--no-figures] [--attempts] [--joint]
    VEHSTAB_SIDESLIP_RUN=RUN_DIR python3 bench/estimation.py

RUN_DIR holds ``run_150_425s.csv`` (the public run of MBDS/sideslip-angle-vehicle-estimation,
MIT licence; docs/real_run.md). Held-out protocol: the car is identified and every estimator
setting (noise levels, the 1-sigma calibration) is tuned on t in [150, 300) s only; the figures
are scored on t in [300, 425) s. The estimator runs causally over the whole file (the held-out
part starts from the state the tuning part left, as a car's estimator would); the frozen
baseline (estimation/baseline.py, the source's linear Kalman filter, noise by the source's rule
computed on the tuning part) runs over the same rows.

Figures: ``beta_rmse_rad``, ``beta_max_error_rad``, ``beta_within_1sigma``,
``beta_within_2sigma`` (held-out), ``baseline_beta_rmse_rad`` (held-out), ``estimate_us_p50`` /
``estimate_us_p99`` (time.perf_counter around each step over the held-out rows), the identified
tyres (with their combined-slip coefficients) and the fit report; the chosen settings without
the measured a_x (what the estimator node does without an a_x input); the friction state on
the run (where it is observable); with ``--attempts`` the first-round filter (no combined slip) re-identified and
re-tuned the same way. Targets (issue 15): rmse <= 0.005 rad and <= baseline / 3,
within_2sigma >= 0.9, p99 <= 100 us; nothing asserts on them. Figures go to docs/img/real_run/.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import platform
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "vehstab_core"))

from vehstab_core.estimation.baseline import baseline_noise, run_baseline  # noqa: E402
from vehstab_core.estimation.estimator import run_estimator  # noqa: E402
from vehstab_core.estimation.friction import FrictionEstimator  # noqa: E402
from vehstab_core.estimation.identify import IdentifyOptions, identify  # noqa: E402
from vehstab_core.estimation.logdata import read_csv_log  # noqa: E402
from vehstab_core.estimation.sensitivity import sensitivities  # noqa: E402
from vehstab_core.estimation.joint import identify_joint  # noqa: E402
from vehstab_core.estimation.tuning import tune_estimator  # noqa: E402
from vehstab_core.estimation.tyrefit import TyrePriors  # noqa: E402
from vehstab_core.model.params import Vehicle  # noqa: E402
from vehstab_core.model.single_track import tyre_force  # noqa: E402

TUNE = (150.0, 300.0)
SCORE = (300.0, 425.0)
# The source's car data (the run's README): I_z is its box-formula guess m/12 (1.7^2 + 4.09^2).
VEHICLE = Vehicle(mass=982.0, yaw_inertia=982.0 / 12.0 * (1.7 ** 2 + 4.09 ** 2),
                  front_axle_distance=1.33, rear_axle_distance=1.07)


def _finite_json(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_json(v) for v in obj]
    return obj


def _joint(args, tune, log, held, idn) -> dict:
    """Identify without beta (prediction error, estimation/joint.py) and score like the main run."""
    t0 = time.perf_counter()
    res = identify_joint(tune, VEHICLE, idn.options.priors)
    trace = run_estimator(res.params, res.settings, log.t, log.steering_angle,
                          log.longitudinal_speed, log.yaw_rate, log.lateral_acceleration,
                          log.longitudinal_acceleration)
    err = trace.sideslip_angle[held] - log.sideslip_angle[held]
    out = {"seconds": time.perf_counter() - t0, "evaluations": res.evaluations,
           "beta_rmse_rad": float(np.sqrt(np.mean(err ** 2))),
           "tyres": {"front": asdict(res.params.tyre_front), "rear": asdict(res.params.tyre_rear)}}
    for name, fit, tyre, a, f in (("front", idn.front, res.params.tyre_front,
                                   idn.samples.alpha_front, idn.samples.force_front),
                                  ("rear", idn.rear, res.params.tyre_rear,
                                   idn.samples.alpha_rear, idn.samples.force_rear)):
        out[f"{name}_rms_force_residual_n"] = float(np.sqrt(np.mean((tyre_force(tyre, a) - f) ** 2)))
    return out


def _scores(log, held, trace) -> dict:
    """RMS beta error on the tuning part and on the held-out part, 2-sigma share held out."""
    err = trace.sideslip_angle - log.sideslip_angle
    tuning = (log.t >= TUNE[0]) & (log.t < TUNE[1])
    return {"tuning_part_beta_rmse_rad": float(np.sqrt(np.mean(err[tuning] ** 2))),
            "beta_rmse_rad": float(np.sqrt(np.mean(err[held] ** 2))),
            "beta_within_2sigma": float(np.mean(np.abs(err[held]) <=
                                                2 * trace.sideslip_angle_stddev[held]))}


def _friction(log, held, idn, settings) -> dict:
    """The friction state on the real run (estimation/friction.py): where is it observable?"""
    est = FrictionEstimator(idn.params, settings)
    trace = run_estimator(idn.params, settings, log.t, log.steering_angle,
                          log.longitudinal_speed, log.yaw_rate, log.lateral_acceleration,
                          log.longitudinal_acceleration, estimator=est)
    counts = {s.value: trace.friction_status.count(s) for s in set(trace.friction_status)}
    finite = np.isfinite(trace.friction_coefficient)
    err = trace.sideslip_angle[held] - log.sideslip_angle[held]
    return {"friction_status_counts": counts, "rows_reported": int(finite.sum()),
            "held_out_beta_rmse_rad": float(np.sqrt(np.mean(err ** 2))),
            "estimate_us_p50": float(np.percentile(trace.step_seconds[held], 50) * 1e6),
            "estimate_us_p99": float(np.percentile(trace.step_seconds[held], 99) * 1e6),
            "settings": asdict(est.friction)}


def _without_combined_slip(log, tune, held, opts) -> dict:
    """The attempt before combined slip (identified and tuned the same way, c = 0)."""
    idn = identify(tune, VEHICLE, replace(opts, combined_slip=False, bootstrap_replicates=0))
    tuning = tune_estimator(idn.params, tune, idn.filter_settings())
    return {**_scores(log, held, run_estimator(
        idn.params, tuning.settings, log.t, log.steering_angle, log.longitudinal_speed,
        log.yaw_rate, log.lateral_acceleration, log.longitudinal_acceleration)),
        "settings": tuning.settings.to_dict()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir", nargs="?", default=os.environ.get("VEHSTAB_SIDESLIP_RUN"))
    ap.add_argument("--bootstrap", type=int, default=200)
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--max-longitudinal-acceleration", type=float, default=10.0,
                    help="identification excludes |a_x| above this [m/s^2] (chosen on the "
                         "tuning part, docs/real_run.md)")
    ap.add_argument("--c-prior", type=float, default=1.3)
    ap.add_argument("--e-prior", type=float, default=0.3,
                    help="E prior (chosen on the tuning part, docs/real_run.md)")
    ap.add_argument("--joint", action="store_true",
                    help="also identify without the measured beta (minutes)")
    ap.add_argument("--attempts", action="store_true",
                    help="also re-identify and re-tune without combined slip (minutes)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "estimation.json"))
    args = ap.parse_args(argv)
    if not args.run_dir:
        ap.error("give the run's folder (argument or VEHSTAB_SIDESLIP_RUN)")
    log = read_csv_log(Path(args.run_dir) / "run_150_425s.csv")
    tune, score = log.window(*TUNE), log.window(*SCORE)

    t0 = time.perf_counter()
    opts = IdentifyOptions(max_longitudinal_acceleration=args.max_longitudinal_acceleration,
                           priors=TyrePriors(c=args.c_prior, e=args.e_prior),
                           bootstrap_replicates=args.bootstrap)
    idn = identify(tune, VEHICLE, opts)
    identify_s = time.perf_counter() - t0
    sens = sensitivities(tune, idn)
    t0 = time.perf_counter()
    tuning = tune_estimator(idn.params, tune, idn.filter_settings())
    tune_s = time.perf_counter() - t0

    trace = run_estimator(idn.params, tuning.settings, log.t, log.steering_angle,
                          log.longitudinal_speed, log.yaw_rate, log.lateral_acceleration,
                          log.longitudinal_acceleration)
    held = (log.t >= SCORE[0]) & (log.t < SCORE[1])
    err = trace.sideslip_angle[held] - log.sideslip_angle[held]
    sd = trace.sideslip_angle_stddev[held]
    no_ax = _scores(log, held, run_estimator(
        idn.params, tuning.settings, log.t, log.steering_angle, log.longitudinal_speed,
        log.yaw_rate, log.lateral_acceleration))
    noise = baseline_noise(tune.steering_angle, tune.yaw_rate, tune.lateral_acceleration)
    base = run_baseline(log.t, log.steering_angle, log.longitudinal_speed, log.yaw_rate,
                        log.lateral_acceleration, noise)
    base_err = base[held] - log.sideslip_angle[held]
    steps_us = trace.step_seconds[held] * 1e6
    rmse = float(np.sqrt(np.mean(err ** 2)))
    base_rmse = float(np.sqrt(np.mean(base_err ** 2)))
    result = {
        "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "machine": platform.platform(),
        "protocol": {"identify_and_tune_on_s": list(TUNE), "score_on_s": list(SCORE),
                     "note": "car identified and every estimator setting (noise levels, the "
                             "1-sigma calibration) tuned on the tuning part only; the estimator "
                             "runs causally over the whole file and is scored on the held-out "
                             "part; the baseline's noise levels by the source's rule on the "
                             "tuning part"},
        "beta_rmse_rad": rmse,
        "beta_max_error_rad": float(np.max(np.abs(err))),
        "beta_within_1sigma": float(np.mean(np.abs(err) <= sd)),
        "beta_within_2sigma": float(np.mean(np.abs(err) <= 2 * sd)),
        "baseline_beta_rmse_rad": base_rmse,
        "baseline_beta_max_error_rad": float(np.max(np.abs(base_err))),
        "rmse_ratio_to_baseline": rmse / base_rmse,
        "reference_beta_rms_rad": float(np.sqrt(np.mean(log.sideslip_angle[held] ** 2))),
        "tuning_part_beta_rmse_rad": tuning.rmse,
        "estimate_us_p50": float(np.percentile(steps_us, 50)),
        "estimate_us_p99": float(np.percentile(steps_us, 99)),
        "held_out_rows": int(held.sum()),
        "status_counts": {s.value: [trace.status[i] for i in np.flatnonzero(held)].count(s)
                          for s in set(trace.status)},
        "targets": {"beta_rmse_rad": 0.005, "rmse_ratio_to_baseline": 1 / 3,
                    "beta_within_2sigma": 0.9, "estimate_us_p99": 100.0},
        "tyres": {"front": idn.front.to_dict(), "rear": idn.rear.to_dict()},
        "fit_report": {
            "rows": {"total": idn.samples.rows_total, "used": int(idn.samples.t.size),
                     "low_speed": idn.samples.rows_low_speed,
                     "high_longitudinal_acceleration": idn.samples.rows_high_ax},
            "max_longitudinal_acceleration_mps2": idn.options.max_longitudinal_acceleration,
            "priors": {"c": idn.options.priors.c, "e": idn.options.priors.e},
            "friction_reached": idn.friction_reached, "friction_implied": idn.friction_implied,
            "road_mu": idn.params.road.mu, "yaw_inertia": VEHICLE.yaw_inertia,
            "sensitivities": [r.to_dict() for r in sens],
            "identify_s": identify_s, "tune_s": tune_s},
        "estimator_settings": tuning.settings.to_dict(),
        "baseline_noise": {"steering_stddev": noise.steering_stddev,
                           "lateral_acceleration_stddev": noise.lateral_acceleration_stddev,
                           "yaw_rate_stddev": noise.yaw_rate_stddev},
        "without_measured_longitudinal_acceleration": {
            **no_ax, "note": "the chosen settings, a_x from the causal low-passed dV_x/dt (what "
                             "the estimator node does without an a_x input)"},
        "friction_state": _friction(log, held, idn, tuning.settings),
        "without_combined_slip": _without_combined_slip(log, tune, held, opts) if args.attempts
        else "not run (bench/estimation.py --attempts)",
        "joint_identification_without_sideslip": _joint(args, tune, log, held, idn) if args.joint
        else "not run (bench/estimation.py --joint)",
    }
    if not args.no_figures:
        from vehstab_core.viz.fit_figures import plot_fit, plot_sideslip

        img = ROOT / "docs" / "img" / "real_run"
        plot_fit(idn, img)
        plot_sideslip(log.t[held], log.sideslip_angle[held], trace.sideslip_angle[held], sd,
                      base[held], img / "sideslip_held_out.png",
                      f"held-out part: EKF RMS {rmse:.4f} rad, baseline {base_rmse:.4f} rad")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(_finite_json(result), indent=2) + "\n")
    for k in ("beta_rmse_rad", "beta_max_error_rad", "baseline_beta_rmse_rad",
              "rmse_ratio_to_baseline", "beta_within_1sigma", "beta_within_2sigma",
              "estimate_us_p50", "estimate_us_p99", "tuning_part_beta_rmse_rad"):
        print(f"{k:<28} {result[k]:.6g}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
