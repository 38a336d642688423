"""The monitors, their knobs, the frozen sweep grids and the scoring of the early-warning bench.

Kept apart from ``_early_warning_lib.py`` (scenarios and per-state quantities) so that the
per-state cache, keyed by that file, survives changes here. Frozen before the scoring run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from _early_warning_lib import Suite, _num, _unstable_value



def _grid(lo: float, hi: float, n: int) -> tuple[float, ...]:
    return tuple(float(x) for x in np.round(np.geomspace(lo, hi, n), 4))


@dataclass(frozen=True)
class Monitor:
    """A monitor's raw warning as a function of its one knob, on a suite's per-state arrays."""

    name: str
    knob: str
    grid: tuple[float, ...]
    description: str
    raw: Callable[[Suite, float], np.ndarray]
    on_delay: bool = False
    """The knob is the on-delay of the raw warning [s] (StabilityMonitor.unstable_delay)."""


def _predictive(s: Suite, horizon: float) -> np.ndarray:
    # the PREDICTIVE rule of region/assess.py: a static UNSTABLE stays UNSTABLE when the loss
    # is predicted within the horizon, or when the prediction is unknown (NaN)
    a = s.arrays
    return (a["level"] == _unstable_value()) & ~(a["time_to_loss"] > horizon)


MONITORS = (
    Monitor("vehstab_predictive", "prediction_horizon_s",
            (0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.25, 1.5, 1.75,
             2.0, 2.5, 3.0, 4.0, 5.0, 6.0),
            "level UNSTABLE under the PREDICTIVE rule (static UNSTABLE and time_to_loss_s <= "
            "horizon, or unknown), StabilityMonitor hysteresis 0.3 s", _predictive),
    Monitor("vehstab_static", "unstable_delay_s",
            (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0, 1.3, 1.6, 2.0, 2.5, 3.0),
            "level UNSTABLE under the STATIC rule, reported after the on-delay "
            "(StabilityMonitor.unstable_delay), hysteresis 0.3 s",
            lambda s, k: s.arrays["level"] == _unstable_value(), on_delay=True),
    Monitor("envelope", "threshold_scale", _grid(0.5, 6.0, 26),
            "production envelope: |r| > s 0.85 mu g / V_x or |2.49 dbeta/dt + 9.55 beta| >= s "
            "(s = 1: the sources' tuning), hysteresis 0.3 s",
            lambda s, k: (s.arrays["env_ratio"] > k) | (s.arrays["env_index"] >= k)),
    Monitor("stanford_envelope", "scale", _grid(0.5, 6.0, 26),
            "Stanford envelope (frozen sim/stanford_envelope.py): |r| > s mu g / V_x or "
            "|beta - l_r r / V_x| > s alpha_r,peak of the preset's rear tyre, hysteresis 0.3 s",
            lambda s, k: s.arrays["stanford_ratio"] > k),
)
"""The monitors scored and their knobs' sweep grids (frozen before the scoring run)."""

RATES_PER_HOUR = (1.0, 3.0, 10.0)
"""False-alarm rates of the operating-point table [1/h]."""


def warning(suite: Suite, monitor: Monitor, knob: float, layout) -> np.ndarray:
    """The reported warning (N,): raw, on-delay where the knob is one, then the hysteresis."""
    from vehstab_core.sim.evaluation import WARNING_HOLD_TIME, hold_warning_runs, on_delay_runs

    raw = monitor.raw(suite, knob)
    if monitor.on_delay:
        raw = on_delay_runs(raw, layout, knob)
    return hold_warning_runs(raw, layout, WARNING_HOLD_TIME)


def _events(suite: Suite, warn: np.ndarray, index: np.ndarray, layout, onset) -> dict:
    """Lead times of one event class (loss of control or plough), standing warnings apart."""
    from vehstab_core.sim.evaluation import lead_times_runs

    leads = lead_times_runs(warn, layout, index, onset)
    has = index >= 0
    detected = has & np.isfinite(leads)
    standing = detected & (onset[np.where(has, index, 0)] < suite.critical_index)
    scored = detected & ~standing
    lt = leads[scored]
    return {"events": int(has.sum()), "missed_events": int((has & ~detected).sum()),
            "standing_warnings": int(standing.sum()),
            "median_lead_time_s": _num(float(np.median(lt)) if lt.size else math.nan),
            "p10_lead_time_s": _num(float(np.percentile(lt, 10)) if lt.size else math.nan),
            "missed_runs": [int(j) for j in np.flatnonzero(has & ~detected)]}


def operating_point(suite: Suite, warn: np.ndarray, eligible: np.ndarray, hours: float,
                    layout) -> dict:
    """Lead times (losses, ploughs), misses and false alarms of one reported warning."""
    from vehstab_core.sim.evaluation import (false_alarm_count_runs, onset_index_runs,
                                             poisson_rate_interval)

    onset = onset_index_runs(warn, layout)
    fa = false_alarm_count_runs(warn, eligible, layout, onset=onset)
    lo, hi = poisson_rate_interval(fa, hours)
    loss = _events(suite, warn, suite.loss_index, layout, onset)
    plough = _events(suite, warn, suite.plough_index, layout, onset)
    return {"false_alarms": fa, "false_alarms_per_hour": round(fa / hours, 4),
            "false_alarms_per_hour_95ci": [round(lo, 4), round(hi, 4)],
            "warning_time_fraction": round(float(np.count_nonzero(warn & eligible))
                                           / max(int(np.count_nonzero(eligible)), 1), 5),
            **{k: v for k, v in loss.items()},
            "plough": {k: v for k, v in plough.items() if k != "missed_runs"}}


def sweep(suite: Suite, monitor: Monitor) -> list[dict]:
    """The monitor's operating-point curve over its frozen grid."""
    from vehstab_core.sim.evaluation import RunLayout

    layout = RunLayout(suite.starts, suite.time_step)
    eligible = suite.eligible()
    hours = suite.hours()
    return [{monitor.knob: k, **operating_point(suite, warning(suite, monitor, k, layout),
                                                 eligible, hours, layout)}
            for k in monitor.grid]


def at_rate(curve: list[dict], knob: str, rate: float, hours: float) -> dict:
    """The curve at a false-alarm rate: lead interpolated between the measured points that
    bracket it (never extrapolated); misses of the point at or below the rate (what that rate
    achieves); the rate's 95 % interval as for rate x hours alarms in the hours driven."""
    from vehstab_core.sim.evaluation import lead_at_rate, poisson_rate_interval

    rates = [p["false_alarms_per_hour"] for p in curve]
    leads = [np.nan if p["median_lead_time_s"] is None else p["median_lead_time_s"]
             for p in curve]
    lead, lo, hi = lead_at_rate(rates, leads, rate)
    pick = lambda p: {knob: p[knob], "false_alarms_per_hour": p["false_alarms_per_hour"],  # noqa
                      "false_alarms_per_hour_95ci": p["false_alarms_per_hour_95ci"],
                      "median_lead_time_s": p["median_lead_time_s"],
                      "missed_events": p["missed_events"], "events": p["events"]}
    if lo < 0:
        # never extrapolated; say what the curve does on the side it has
        below = [p for p in curve if p["false_alarms_per_hour"] <= rate]
        best = max(below, key=lambda p: (p["median_lead_time_s"] is not None,
                                         -p["missed_events"], p["median_lead_time_s"] or 0.0),
                   default=None)
        return {"reached": False, "false_alarms_per_hour": rate,
                "measured_range_per_hour": [min(rates), max(rates)],
                "median_lead_time_s": None, "missed_events": None,
                "best_measured_below": None if best is None else pick(best)}
    c_lo, c_hi = poisson_rate_interval(rate * hours, hours)
    return {"reached": True, "false_alarms_per_hour": rate,
            "false_alarms_per_hour_95ci": [round(c_lo, 4), round(c_hi, 4)],
            "median_lead_time_s": _num(lead), "missed_events": curve[lo]["missed_events"],
            "events": curve[lo]["events"], "plough_missed": curve[lo]["plough"]["missed_events"],
            "plough_median_lead_time_s": curve[lo]["plough"]["median_lead_time_s"],
            "measured_below": pick(curve[lo]), "measured_above": pick(curve[hi])}


