r"""Judging a stability monitor by the simulated trajectory alone: ground truth, warnings, metrics.

Used by ``bench/early_warning.py`` to compare the vehstab monitor (:mod:`vehstab_core.region.assess`)
with the production envelope (:mod:`vehstab_core.sim.envelope`). Nothing here looks at a region, a
basin or an equilibrium to decide what *happened*; only the warnings come from the monitors.

Ground truth (defined once here, and in ``docs/early_warning.md``)
-------------------------------------------------------------------
* **Loss of control** (spin): the first sample at which the simulated (true, noise-free)
  ``|beta| > 0.3 rad`` (17 deg, :data:`LOSS_OF_CONTROL_SIDESLIP_ANGLE`). Far beyond what a
  driver recovers from on a wet road, and half the simulator's spin-out bound
  (:data:`vehstab_core.model.planar.SPIN_OUT_SIDESLIP_ANGLE`, 0.6 rad, where the model's domain ends), so
  the event is timed well inside the model's domain; the simulator's 0.6 rad spin-out is
  reported beside it.
* **Terminal understeer** (plough), a separate event class: the front axle saturated, i.e.
  front utilisation ``|F_yf| / max |F_yf| >= 0.98`` (:data:`TERMINAL_UNDERSTEER_UTILISATION`)
  *or* the front slip angle at or past the slip angle of the force peak (this tyre's force falls
  past its peak, to 0.77 of it at 0.33 rad, so a steady plough sits at a utilisation of
  0.77-0.91 and the utilisation test alone would never see it), *and* the yaw rate far below
  the driver's intended kinematic yaw rate,
  ``|r| < 0.5 |V_x delta / L|`` (:data:`TERMINAL_UNDERSTEER_YAW_FRACTION`, L the wheelbase), both
  holding without a break for at least 0.5 s (:data:`TERMINAL_UNDERSTEER_MIN_DURATION`). The
  event time is the start of that interval. The utilisation is the simulated vehicle's own
  (its true tyres), a property of the trajectory. The two classes are disjoint: an interval
  that starts less than 5 s (:data:`TERMINAL_UNDERSTEER_LOSS_GUARD`) before a loss of control
  is the beginning of that spin, not a plough (at high speed the yaw rate is far below
  V_x delta / L, and the front past its peak, while a spin develops).

Warnings
--------
A monitor's raw warning (a boolean per sample) becomes its reported warning with the
:class:`~vehstab_core.region.assess.StabilityMonitor`'s hysteresis: on at once, off only after the
raw warning has been off for ``hold_time`` (0.3 s, :data:`WARNING_HOLD_TIME`). An *episode* is a
run of reported warning; its *onset* is its first sample.

* **Lead time** of a detected event: event time minus the onset of the episode in progress at
  the event. An event is **missed** when no episode is in progress at its time (a warning that
  starts after the event is late, i.e. missed).
* **False alarm**: an episode that starts in driving that does not lose control (or more than
  :data:`FALSE_ALARM_GUARD` s before a loss of control); the rate is per hour of such driving.
  An episode counts once per started :data:`FALSE_ALARM_REARM` s (10 s) of its length, so that
  a warning that stays on is not cheaper than one that flickers (counted per episode alone, a
  monitor that warns all the time would score almost no false alarms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import chi2

from ..region.assess import (AssessOptions, GripState, Level, assess, decision_flags, grip_state,
                             steering_reference)
from ..errors import InputError
from ..model.single_track import slip_angles, utilisations
from ..model.loss import LOSS_OF_CONTROL_SIDESLIP_ANGLE
from ..model.params import ModelParams, Tyre

__all__ = [
    "LOSS_OF_CONTROL_SIDESLIP_ANGLE",
    "TERMINAL_UNDERSTEER_UTILISATION",
    "TERMINAL_UNDERSTEER_YAW_FRACTION",
    "TERMINAL_UNDERSTEER_MIN_DURATION",
    "TERMINAL_UNDERSTEER_LOSS_GUARD",
    "WARNING_HOLD_TIME",
    "FALSE_ALARM_GUARD",
    "FALSE_ALARM_REARM",
    "loss_of_control_time",
    "peak_slip_angle",
    "terminal_understeer_time",
    "path_curvature_deficit_time",
    "ground_truth",
    "hold_warning",
    "episode_onsets",
    "lead_times",
    "false_alarm_count",
    "AssessmentTrace",
    "assess_trace",
    "trace_levels",
    "WARNING_LEVELS",
    "RunLayout",
    "hold_warning_runs",
    "on_delay_runs",
    "onset_index_runs",
    "lead_times_runs",
    "false_alarm_count_runs",
    "poisson_rate_interval",
    "lead_at_rate",
]

Array = NDArray[np.float64]

TERMINAL_UNDERSTEER_UTILISATION: float = 0.98
"""Front utilisation [-] at or above which the front axle counts as saturated."""
TERMINAL_UNDERSTEER_YAW_FRACTION: float = 0.5
"""|r| below this fraction of |V_x delta / L| is 'far below the intended yaw rate' [-]."""
TERMINAL_UNDERSTEER_MIN_DURATION: float = 0.5
"""Both conditions must hold this long without a break [s]."""
TERMINAL_UNDERSTEER_LOSS_GUARD: float = 5.0
"""A terminal-understeer interval must start at least this long before a loss of control [s]."""
WARNING_HOLD_TIME: float = 0.3
"""Hysteresis: a warning ends only after it has been off this long [s] (StabilityMonitor's)."""
FALSE_ALARM_GUARD: float = 10.0
"""Warnings within this time before a loss of control are not false alarms [s]."""
FALSE_ALARM_REARM: float = 10.0
"""A false warning episode counts once per started interval of this length [s]."""


def _time(time: ArrayLike) -> Array:
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size < 1 or np.any(~np.isfinite(t)):
        raise InputError("time must be a finite 1-D array")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise InputError("time must be strictly increasing")
    return t


def _first_time(time: Array, mask: NDArray[np.bool_]) -> Array:
    """Time of the first True along axis 0 per batch element, NaN where none."""
    any_ = mask.any(axis=0)
    idx = np.argmax(mask, axis=0)
    return np.where(any_, time[idx], np.nan)


def loss_of_control_time(time: ArrayLike, sideslip_angle: ArrayLike,
                         bound: float = LOSS_OF_CONTROL_SIDESLIP_ANGLE) -> Array:
    """First time [s] at which ``|beta| > bound``, per batch element (NaN if never).

    ``sideslip_angle`` is the simulated (true) beta [rad], shape (T, ...).
    """
    t = _time(time)
    b = np.asarray(sideslip_angle, dtype=float)
    if b.shape[:1] != t.shape:
        raise InputError("sideslip_angle must have time on axis 0")
    return _first_time(t, np.abs(b) > bound)


def peak_slip_angle(tyre: Tyre) -> float:
    """|alpha| [rad] of the magic formula's force peak; inf if the force never peaks (C <= 1).

    The peak is where C atan(u) = pi/2, u = B a - E (B a - atan(B a)); u is monotone in a for
    E < 1, so the root is unique (bisection to machine precision).
    """
    if tyre.c <= 1.0:
        return math.inf
    target = math.tan(math.pi / (2.0 * tyre.c))
    u = lambda a: (1.0 - tyre.e) * tyre.b * a + tyre.e * math.atan(tyre.b * a)
    lo, hi = 0.0, 1.0
    while u(hi) < target:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if u(mid) < target:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    return 0.5 * (lo + hi)


def terminal_understeer_time(time: ArrayLike, params: ModelParams, sideslip_angle: ArrayLike,
                             yaw_rate: ArrayLike, steering_angle: ArrayLike,
                             longitudinal_speed: ArrayLike,
                             utilisation: float = TERMINAL_UNDERSTEER_UTILISATION,
                             yaw_fraction: float = TERMINAL_UNDERSTEER_YAW_FRACTION,
                             min_duration: float = TERMINAL_UNDERSTEER_MIN_DURATION,
                             before: ArrayLike | None = None) -> Array:
    """Start [s] of the first terminal-understeer interval per batch element (NaN if none).

    Parameters
    ----------
    time : sample times [s], shape (T,).
    params : the *simulated* vehicle's parameters (its tyres give the utilisation).
    sideslip_angle, yaw_rate, steering_angle, longitudinal_speed : the simulated trajectory,
        shape (T, ...).
    utilisation, yaw_fraction, min_duration : the definition's constants.
    before : only intervals that start before this time count (e.g. the loss of control),
        shape of the batch; NaN = no limit.
    """
    t = _time(time)
    b = np.asarray(sideslip_angle, dtype=float)
    r = np.asarray(yaw_rate, dtype=float)
    d = np.asarray(steering_angle, dtype=float)
    v = np.asarray(longitudinal_speed, dtype=float)
    shape = np.broadcast_shapes(b.shape, r.shape, d.shape, v.shape)
    if shape[:1] != t.shape:
        raise InputError("trajectory arrays must have time on axis 0")
    x = np.stack(np.broadcast_arrays(b, r), axis=-1)
    uf, _ = utilisations(params, x, d, v)
    alpha_f, _ = slip_angles(params, x, d, v)
    saturated = (uf >= utilisation) | (np.abs(alpha_f) >= peak_slip_angle(params.tyre_front))
    intended = np.abs(v * d) / params.vehicle.wheelbase
    cond = saturated & (np.abs(r) < yaw_fraction * intended)
    return _held_interval_start(t, np.broadcast_to(cond, shape), min_duration, before)


def _held_interval_start(t: Array, cond: NDArray[np.bool_], min_duration: float,
                         before: ArrayLike | None) -> Array:
    """Start [s] of the first run of True along axis 0 lasting >= min_duration (NaN if none)."""
    n = t.size
    idx = np.arange(n).reshape((-1,) + (1,) * (cond.ndim - 1))
    starts = np.where(cond, -1, idx)  # last False index before each sample
    last_false = np.maximum.accumulate(starts, axis=0)
    run_start = last_false + 1  # index where the current run began
    run_start_c = np.clip(run_start, 0, n - 1)
    held = cond & (t.reshape(idx.shape) - t[run_start_c] >= min_duration - 1e-9)
    start_time = np.where(held, t[run_start_c], np.inf).min(axis=0)
    start_time = np.where(np.isfinite(start_time), start_time, np.nan)
    if before is not None:
        lim = np.asarray(before, dtype=float)
        start_time = np.where(np.isfinite(lim) & ~(start_time < lim), np.nan, start_time)
    return start_time


def path_curvature_deficit_time(time: ArrayLike, front_saturated: ArrayLike,
                                path_curvature: ArrayLike, steering_angle: ArrayLike,
                                wheelbase: float,
                                curvature_fraction: float = TERMINAL_UNDERSTEER_YAW_FRACTION,
                                min_duration: float = TERMINAL_UNDERSTEER_MIN_DURATION,
                                before: ArrayLike | None = None) -> Array:
    """Terminal understeer of any plant: a path-curvature deficit at a saturated front axle.

    The plough class for a plant whose tyres this module does not know (the independent plant,
    :mod:`vehstab_core.sim.plant_commonroad`): from its trajectory, the front axle saturated
    (``front_saturated``, e.g. its front slip angle at or past its tyre's force peak) *and* the
    path curving less than ``curvature_fraction`` of what the steering asks,
    ``kappa sign(delta) < fraction |tan(delta)| / L`` with the path curvature
    ``kappa = a_y / V^2`` [1/m] (signed like the steering; a car running the other way counts
    as a deficit), both without a break for ``min_duration`` [s]. Same constants, interval rule
    and ``before`` guard as :func:`terminal_understeer_time`; the path curvature replaces the
    yaw rate so that a car sliding sideways (r large, path straight) is not "turning".

    Returns the start [s] of the first such interval per batch element (NaN if none).
    """
    t = _time(time)
    sat = np.asarray(front_saturated, dtype=bool)
    kappa = np.asarray(path_curvature, dtype=float)
    d = np.asarray(steering_angle, dtype=float)
    shape = np.broadcast_shapes(sat.shape, kappa.shape, d.shape)
    if shape[:1] != t.shape:
        raise InputError("trajectory arrays must have time on axis 0")
    if not (math.isfinite(wheelbase) and wheelbase > 0):
        raise InputError(f"wheelbase must be finite and > 0 m, got {wheelbase!r}")
    intended = np.abs(np.tan(d)) / wheelbase
    cond = sat & (kappa * np.sign(d) < curvature_fraction * intended) & (d != 0)
    return _held_interval_start(t, np.broadcast_to(cond, shape), min_duration, before)


def ground_truth(time: ArrayLike, params: ModelParams, sideslip_angle: ArrayLike,
                 yaw_rate: ArrayLike, steering_angle: ArrayLike, longitudinal_speed: ArrayLike
                 ) -> tuple[Array, Array]:
    """(loss-of-control time, terminal-understeer time) per batch element [s], NaN if none.

    The module's definitions, applied to a simulated trajectory (T, ...) of the vehicle with
    parameters ``params``: terminal understeer only where it starts at least
    :data:`TERMINAL_UNDERSTEER_LOSS_GUARD` before the loss of control (the classes are disjoint).
    """
    loss = loss_of_control_time(time, sideslip_angle)
    under = terminal_understeer_time(time, params, sideslip_angle, yaw_rate, steering_angle,
                                     longitudinal_speed,
                                     before=loss - TERMINAL_UNDERSTEER_LOSS_GUARD)
    return loss, under


def hold_warning(raw: ArrayLike, time: ArrayLike, hold_time: float = WARNING_HOLD_TIME
                 ) -> NDArray[np.bool_]:
    """Reported warning from a raw one: on at once, off after ``hold_time`` [s] without raw warning.

    ``raw`` has shape (T, ...) on a uniform time grid ``time`` (T,). Sample k is reported when
    any raw sample in the last ``round(hold_time / dt)`` steps (k included) warned, which is
    the :class:`~vehstab_core.region.assess.StabilityMonitor` rule for a two-valued level.
    """
    t = _time(time)
    w = np.asarray(raw, dtype=bool)
    if w.shape[:1] != t.shape:
        raise InputError("raw must have time on axis 0")
    if t.size < 2 or hold_time <= 0:
        return w.copy()
    dt = np.diff(t)
    if np.ptp(dt) > 1e-6 * dt.mean():
        raise InputError("hold_warning needs a uniform time grid")
    k = int(round(hold_time / dt.mean()))
    c = np.cumsum(w, axis=0, dtype=np.int64)
    lagged = np.zeros_like(c)
    lagged[k + 1:] = c[:-k - 1]
    return (c - lagged) > 0


def episode_onsets(warn: ArrayLike) -> NDArray[np.bool_]:
    """True at the first sample of each warning episode (rising edges; sample 0 if warning)."""
    w = np.asarray(warn, dtype=bool)
    out = w.copy()
    out[1:] &= ~w[:-1]
    return out


def lead_times(warn: ArrayLike, time: ArrayLike, event_time: ArrayLike) -> Array:
    """Event time minus the onset of the episode in progress at it [s]; NaN if missed or no event.

    ``warn`` is the reported warning (T, ...), ``event_time`` of the batch shape (NaN = none).
    The sample at the event is the first sample with time >= event_time.
    """
    t = _time(time)
    w = np.asarray(warn, dtype=bool)
    ev = np.asarray(event_time, dtype=float)
    if w.shape[:1] != t.shape or np.broadcast_shapes(ev.shape, w.shape[1:]) != w.shape[1:]:
        raise InputError("warn must be (T, ...) and event_time of its batch shape")
    ev = np.broadcast_to(ev, w.shape[1:])
    n = t.size
    idx = np.arange(n).reshape((-1,) + (1,) * (w.ndim - 1))
    last_off = np.maximum.accumulate(np.where(w, -1, idx), axis=0)  # last non-warning index
    onset_idx = last_off + 1
    k = np.searchsorted(t, np.where(np.isfinite(ev), ev, t[-1]), side="left")
    k = np.clip(k, 0, n - 1)
    take = lambda a: np.take_along_axis(a, k[None, ...].astype(np.int64), axis=0)[0]
    warning_at = take(w.astype(np.int8)).astype(bool)
    onset = t[np.clip(take(onset_idx), 0, n - 1)]
    return np.where(np.isfinite(ev) & warning_at, ev - onset, np.nan)


def false_alarm_count(warn: ArrayLike, eligible: ArrayLike | None = None,
                      time: ArrayLike | None = None, rearm: float | None = None) -> int:
    """False alarms in ``warn`` (T, ...): episodes that start where ``eligible`` is True.

    With ``time`` and ``rearm`` [s], an episode counts ``ceil(length / rearm)`` times, its
    length measured while it is eligible (the definition of the module docstring uses
    :data:`FALSE_ALARM_REARM`); without them, once.
    """
    w = np.asarray(warn, dtype=bool)
    el = np.ones_like(w) if eligible is None else np.broadcast_to(np.asarray(eligible, bool),
                                                                   w.shape)
    if rearm is None:
        return int((episode_onsets(w) & el).sum())
    t = _time(time)
    if w.shape[:1] != t.shape or t.size < 2:
        raise InputError("warn must have time on axis 0 (at least two samples)")
    dt = float(np.mean(np.diff(t)))
    cols = w.reshape(t.size, -1)
    els = el.reshape(t.size, -1)
    total = 0
    for c in range(cols.shape[1]):
        x, e = cols[:, c], els[:, c]
        edges = np.diff(np.concatenate([[0], x.astype(np.int8), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        for a, b in zip(starts.tolist(), ends.tolist()):
            if not e[a]:
                continue
            length = float(np.count_nonzero(e[a:b])) * dt
            total += max(1, math.ceil(length / rearm - 1e-9))
    return total


# ----------------------------------------------------------------------------------------------
# The vehstab monitor along a trajectory
# ----------------------------------------------------------------------------------------------

WARNING_LEVELS: dict[str, tuple[Level, ...]] = {
    "low_margin": (Level.LOW_MARGIN, Level.SUBCRITICAL, Level.UNSTABLE),
    "unstable": (Level.UNSTABLE,),
}
"""Levels that count as a warning: ``low_margin`` (level >= LOW_MARGIN) or ``unstable``."""


@dataclass(frozen=True)
class AssessmentTrace:
    """:func:`~vehstab_core.region.assess.assess` at every sample, flattened to arrays (shape (N,))."""

    level: NDArray[np.int8]
    """Level value per sample."""
    steering_margin: Array
    """[rad]."""
    speed_margin: Array
    """[m/s]."""
    basin_distance: Array
    """[rad, scaled state]; NaN without basin data or equilibrium."""
    in_basin: NDArray[np.bool_]
    in_subcritical_region: NDArray[np.bool_]
    has_equilibrium: NDArray[np.bool_]
    """A stable equilibrium exists at the input (False: UNSTABLE whatever the thresholds)."""
    has_basins: bool
    """Whether the region had basin data."""
    steering_reference: Array | None = None
    """Magnitude of the nearer critical steering angle [rad] (what the steering margin is
    relative to); None: unknown (relative steering thresholds then never fire)."""
    basin_depth: Array | None = None
    """The equilibrium's own distance to its basin edge [rad, scaled state]; None: unknown."""
    steering_abs: Array | None = None
    """|delta| [rad] (the plough rule's "past the a_y peak"); None: grip not traced."""
    grip: GripState | None = None
    """The grip margin of each sample (arrays; region/assess.grip_state at the friction the
    level was found at); None: not traced (the grip criterion then never fires)."""


def assess_trace(region, steering_angle: ArrayLike, longitudinal_speed: ArrayLike,
                 sideslip_angle: ArrayLike, yaw_rate: ArrayLike, mu: ArrayLike,
                 options: AssessOptions = AssessOptions()) -> AssessmentTrace:
    """Call :func:`assess` once per sample (inputs broadcast together and flattened)."""
    d, v, b, r, m = (np.asarray(a, dtype=float).ravel() for a in
                     np.broadcast_arrays(steering_angle, longitudinal_speed, sideslip_angle,
                                         yaw_rate, mu))
    n = d.size
    level = np.empty(n, np.int8)
    sm, vm, bd, ref, dep = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    ib, sub, eq = np.empty(n, bool), np.empty(n, bool), np.empty(n, bool)
    dl, vl, bl, rl, ml = d.tolist(), v.tolist(), b.tolist(), r.tolist(), m.tolist()
    grips = []
    mu_ref = region.params.road.mu_ref
    for i in range(n):
        a = assess(region, dl[i], vl[i], bl[i], rl[i], ml[i], 0.0, options)
        level[i] = a.level
        sm[i], vm[i], bd[i] = a.steering_margin, a.speed_margin, a.basin_distance
        ref[i] = steering_reference(a.critical_steering_angle_left,
                                    a.critical_steering_angle_right, dl[i])
        dep[i] = a.basin_depth
        ib[i], sub[i] = a.in_basin, a.in_subcritical_region
        eq[i] = not math.isnan(a.equilibrium_sideslip_angle)
        grips.append(_traced_grip(region, vl[i], rl[i], a.mu_used, mu_ref))
    grip = GripState(*(np.array(x, dtype=float) for x in zip(*grips))) if n else None
    return AssessmentTrace(level, sm, vm, bd, ib, sub, eq, bool(region.has_basins), ref, dep,
                           np.abs(d), grip)


def _traced_grip(region, v: float, r: float, mu: float, mu_ref: float) -> tuple:
    """``grip_state``'s fields of one sample at the friction its level was found at (kind NONE
    where that friction or the speed is not usable: an INVALID or out-of-table sample)."""
    if not (math.isfinite(mu) and mu > 0 and math.isfinite(v) and v > 0 and math.isfinite(r)):
        return (math.nan, math.nan, math.nan, 0, 0)
    g = grip_state(region, v / math.sqrt(mu / mu_ref), v, r, mu / mu_ref)
    return (g.limit, g.margin, g.peak_steering_angle, int(g.kind), int(g.axle))


def trace_levels(trace: AssessmentTrace, options: AssessOptions) -> NDArray[np.int8]:
    """The levels :func:`assess` would give with other thresholds, from one trace.

    Applies assess's decision rule (region/assess.decision_flags) to the stored margins: UNSTABLE
    without a stable equilibrium or outside the basin, else SUBCRITICAL in the band, else
    LOW_MARGIN when a margin (steering, speed, basin, grip) is below its threshold, else STABLE.
    INVALID and NOT_APPLICABLE are kept.
    """
    lv = trace.level.copy()
    keep = (lv == Level.INVALID) | (lv == Level.NOT_APPLICABLE)
    n = lv.size
    unknown = np.full(n, np.nan)
    grip = trace.grip if trace.grip is not None else GripState(unknown, unknown, unknown,
                                                               np.zeros(n), np.zeros(n))
    with np.errstate(invalid="ignore"):
        f = decision_flags(  # the one level rule of assess (docs/design.md section 6)
            options, trace.has_basins, trace.in_basin, trace.in_subcritical_region,
            trace.steering_margin,
            unknown if trace.steering_reference is None else trace.steering_reference,
            trace.speed_margin, trace.basin_distance,
            unknown if trace.basin_depth is None else trace.basin_depth,
            unknown if trace.steering_abs is None else trace.steering_abs, grip)
    unstable = ~trace.has_equilibrium | f.outside
    low = f.low_steering | f.low_speed | f.low_basin | f.low_grip
    new = np.where(unstable, Level.UNSTABLE,
                   np.where(f.subcritical, Level.SUBCRITICAL,
                            np.where(low, Level.LOW_MARGIN, Level.STABLE))).astype(np.int8)
    return np.where(keep, lv, new).astype(np.int8)


# ----------------------------------------------------------------------------------------------
# Many runs laid end to end: the operating-point sweep on flat arrays
# ----------------------------------------------------------------------------------------------
#
# The bench computes every per-state quantity once per suite and then sweeps a monitor's knob
# over hundreds of values; per run and per knob, the functions above would cost a Python loop
# each. The functions below do the same on the runs concatenated along one axis, a run being
# the samples starts[j]:starts[j + 1]; a window never reaches across a run's first sample.
# A test checks them against the per-run functions (and the hysteresis against
# StabilityMonitor through region/series.run_monitor).


@dataclass(frozen=True)
class RunLayout:
    """Where each run sits in the concatenated arrays (R runs, N samples in all)."""

    starts: NDArray[np.int64]
    """First sample of each run, and N at the end: shape (R + 1,), non-decreasing."""
    time_step: float
    """Uniform sampling period of every run [s]."""

    def __post_init__(self) -> None:
        s = np.asarray(self.starts, dtype=np.int64)
        if s.ndim != 1 or s.size < 1 or s[0] != 0 or np.any(np.diff(s) < 0):
            raise InputError("starts must be 0, ..., N (non-decreasing)")
        if not (math.isfinite(self.time_step) and self.time_step > 0):
            raise InputError("time_step must be finite and > 0 s")
        object.__setattr__(self, "starts", s)

    @property
    def runs(self) -> int:
        """R."""
        return int(self.starts.size - 1)

    @property
    def samples(self) -> int:
        """N."""
        return int(self.starts[-1])

    def run_start_of_sample(self) -> NDArray[np.int64]:
        """The first sample of each sample's run, shape (N,) (computed once per layout)."""
        cached = self.__dict__.get("_run_start")
        if cached is None:
            cached = np.repeat(self.starts[:-1], np.diff(self.starts))
            object.__setattr__(self, "_run_start", cached)
        return cached


def _window_count(raw: NDArray[np.bool_], layout: RunLayout, k: int) -> NDArray[np.int64]:
    """Raw samples among the last k + 1 of each sample's run (k >= 0)."""
    c = np.concatenate([[0], np.cumsum(raw, dtype=np.int64)])
    i = np.arange(raw.size)
    lo = np.maximum(i - k, layout.run_start_of_sample())
    return c[i + 1] - c[lo]


def hold_warning_runs(raw: ArrayLike, layout: RunLayout,
                      hold_time: float = WARNING_HOLD_TIME) -> NDArray[np.bool_]:
    """:func:`hold_warning` of each run of the concatenated ``raw`` (N,), at once."""
    w = np.asarray(raw, dtype=bool)
    if w.shape != (layout.samples,):
        raise InputError("raw must have one sample per layout sample")
    k = int(round(hold_time / layout.time_step)) if hold_time > 0 else 0
    return _window_count(w, layout, k) > 0


def on_delay_runs(raw: ArrayLike, layout: RunLayout, delay: float) -> NDArray[np.bool_]:
    """Raw warning counted only once it has been on for ``delay`` [s] without a break (the
    StabilityMonitor's ``unstable_delay``), per run of the concatenated ``raw`` (N,)."""
    w = np.asarray(raw, dtype=bool)
    k = int(round(delay / layout.time_step))
    if k <= 0:
        return w.copy()
    return _window_count(w, layout, k) == k + 1


def onset_index_runs(warn: ArrayLike, layout: RunLayout) -> NDArray[np.int64]:
    """Index of the first sample of the warning episode in progress at each sample (N,);
    meaningless where ``warn`` is off. Episodes end at a run's end."""
    w = np.asarray(warn, dtype=bool)
    idx = np.arange(w.size)
    off = np.where(w, -1, idx)
    first = layout.starts[:-1][np.diff(layout.starts) > 0]
    off[first] = np.where(w[first], first - 1, first)  # a run's first sample starts afresh
    return np.maximum.accumulate(off) + 1 if w.size else idx


def lead_times_runs(warn: ArrayLike, layout: RunLayout, event_index: ArrayLike,
                    onset: NDArray[np.int64] | None = None) -> Array:
    """Lead time [s] per run at its event sample (R,), NaN if missed or no event (index < 0).

    Same definition as :func:`lead_times`: event time minus the onset of the episode in
    progress at the event's sample. ``onset``: :func:`onset_index_runs` of ``warn`` if the
    caller has it already (a sweep reuses it).
    """
    w = np.asarray(warn, dtype=bool)
    ev = np.asarray(event_index, dtype=np.int64)
    onset = onset_index_runs(w, layout) if onset is None else onset
    has = ev >= 0
    k = np.where(has, ev, 0)
    on = has & w[k] if w.size else has & False
    return np.where(on, (k - onset[k]) * layout.time_step, np.nan)


def false_alarm_count_runs(warn: ArrayLike, eligible: ArrayLike, layout: RunLayout,
                           rearm: float = FALSE_ALARM_REARM,
                           onset: NDArray[np.int64] | None = None) -> int:
    """:func:`false_alarm_count` with ``rearm`` over all runs of the concatenated arrays (N,):
    episodes starting at an eligible sample, each counted ceil(eligible length / rearm) times.
    ``onset``: :func:`onset_index_runs` of ``warn`` if the caller has it already."""
    w = np.asarray(warn, dtype=bool)
    el = np.asarray(eligible, dtype=bool)
    onset = onset_index_runs(w, layout) if onset is None else onset
    start = w & (onset == np.arange(w.size))
    ok = start & el
    if not ok.any():
        return 0
    ep = np.cumsum(start) - 1  # episode number of each sample (valid where w)
    length = np.bincount(ep[w & el], minlength=int(ep[-1]) + 1) * layout.time_step
    n = np.ceil(length[ep[ok]] / rearm - 1e-9).astype(np.int64)
    return int(np.maximum(n, 1).sum())


def poisson_rate_interval(count: float, exposure: float, confidence: float = 0.95
                          ) -> tuple[float, float]:
    """Exact (Garwood) two-sided interval of a Poisson rate from ``count`` events in
    ``exposure`` (e.g. hours: the rate is per hour), from the chi-squared quantiles
    (scipy.stats.chi2): [chi2(a/2; 2k) / 2, chi2(1 - a/2; 2k + 2) / 2] / exposure, a = 1 -
    confidence; the lower end is 0 for k = 0. A fractional k (a rate read off a curve between
    measured points, times the exposure) takes the same formula with real degrees of freedom."""
    if not (math.isfinite(count) and count >= 0 and math.isfinite(exposure) and exposure > 0
            and 0 < confidence < 1):
        raise InputError("count must be >= 0, exposure > 0 and confidence in (0, 1)")
    a = 1.0 - confidence
    lo = 0.0 if count == 0 else float(chi2.ppf(a / 2, 2 * count)) / 2
    hi = float(chi2.ppf(1 - a / 2, 2 * count + 2)) / 2
    return lo / exposure, hi / exposure


def lead_at_rate(rates: ArrayLike, leads: ArrayLike, target: float) -> tuple[float, int, int]:
    """Median lead at a false-alarm rate on an operating-point curve, interpolated only
    between measured points: (lead [s], index below, index above).

    ``rates`` [1/h] and ``leads`` [s] are the curve's measured points (any order; a NaN lead:
    no event detected there). Of the points at or below ``target`` the one with the longest
    lead (NaN counting as the shortest), and of those above it the one with the lowest rate,
    are joined by a straight line in the rate; the lead is read off at ``target`` (NaN when
    either end detected nothing). A point exactly at the target is taken as it is (both
    indices the same). (NaN, -1, -1) when no measured point lies at or below the target, or
    none at or above it (no extrapolation).
    """
    r = np.asarray(rates, dtype=float)
    ld = np.asarray(leads, dtype=float)
    ok = np.isfinite(r)
    below = np.flatnonzero(ok & (r <= target))
    above = np.flatnonzero(ok & (r >= target))
    if below.size == 0 or above.size == 0:
        return math.nan, -1, -1
    key = np.where(np.isfinite(ld[below]), ld[below], -np.inf)
    lo = int(below[np.argmax(key)]) if np.isfinite(key).any() else int(below[np.argmax(r[below])])
    hi = int(above[np.argmin(r[above])])
    if r[lo] == target or r[hi] == r[lo]:
        return float(ld[lo]), lo, lo
    w = (target - r[lo]) / (r[hi] - r[lo])
    return float(ld[lo] + w * (ld[hi] - ld[lo])), lo, hi
