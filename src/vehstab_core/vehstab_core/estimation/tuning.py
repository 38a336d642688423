"""Tune the estimator's noise levels on a log with a measured sideslip angle.

Nelder-Mead (scipy) over the logarithms of the four noise levels (beta and r process noise, r and
a_y measurement noise), minimising the RMS beta error over the log; then the reported 1-sigma is
calibrated: ``sideslip_stddev_scale`` is set so that 95 % of the log's errors lie within 2 sigma
(the filter's own covariance does not know the model's errors). Use the tuning part of a run only;
score on other data.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from ..errors import InputError
from ..model.params import ModelParams
from .estimator import EstimatorSettings, run_estimator
from .logdata import DrivingLog

__all__ = ["TuningResult", "tune_estimator"]

_TUNED = ("sideslip_process_stddev", "yaw_rate_process_stddev", "yaw_rate_stddev",
          "lateral_acceleration_stddev")


@dataclass(frozen=True)
class TuningResult:
    """The tuned settings and what they reach on the tuning log."""

    settings: EstimatorSettings
    rmse: float
    """RMS beta error on the tuning log [rad]."""
    evaluations: int

    def to_dict(self) -> dict:
        """Plain dict for JSON."""
        return {"settings": self.settings.to_dict(), "tuning_beta_rmse_rad": self.rmse,
                "evaluations": self.evaluations}


def _errors(params: ModelParams, settings: EstimatorSettings, log: DrivingLog):
    trace = run_estimator(params, settings, log.t, log.steering_angle, log.longitudinal_speed,
                          log.yaw_rate, log.lateral_acceleration, log.longitudinal_acceleration)
    ok = np.isfinite(trace.sideslip_angle) & np.isfinite(log.sideslip_angle)
    return trace.sideslip_angle[ok] - log.sideslip_angle[ok], trace.sideslip_angle_stddev[ok]


def tune_estimator(params: ModelParams, log: DrivingLog,
                   start: EstimatorSettings = EstimatorSettings(), max_evaluations: int = 60
                   ) -> TuningResult:
    """Tune ``start``'s noise levels on ``log`` (see the module docstring)."""
    if log.sideslip_angle is None:
        raise InputError(f"{log.source}: tuning needs a measured sideslip column")

    def settings_of(x: np.ndarray) -> EstimatorSettings:
        return replace(start, **dict(zip(_TUNED, np.exp(x).tolist())))

    def rmse(x: np.ndarray) -> float:
        err, _ = _errors(params, settings_of(x), log)
        return float(np.sqrt(np.mean(err ** 2))) if err.size else np.inf

    x0 = np.log([getattr(start, k) for k in _TUNED])
    sol = minimize(rmse, x0, method="Nelder-Mead",
                   options={"maxfev": max_evaluations, "xatol": 0.05, "fatol": 1e-6})
    tuned = replace(settings_of(sol.x), sideslip_stddev_scale=1.0)
    err, sd = _errors(params, tuned, log)
    scale = float(np.percentile(np.abs(err) / np.maximum(sd, 1e-12), 95.0) / 2.0)
    tuned = replace(tuned, sideslip_stddev_scale=max(scale, 1e-3))
    return TuningResult(tuned, float(np.sqrt(np.mean(err ** 2))), int(sol.nfev))
