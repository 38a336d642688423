"""Scenarios, per-state quantities and scoring of the early-warning bench (``bench/early_warning.py``).

Everything that decides *what happened* comes from :mod:`vehstab_core.sim.evaluation` (the simulated
trajectory alone); the monitors only warn. Definitions, scenario matrix and the frozen
settings are documented in ``docs/early_warning.md``.

Design for cost: the quantities a monitor's decision needs are computed once per state and
suite (:class:`Suite`: the envelopes' ratios, vehstab's static level and, where that level is
UNSTABLE, its predicted time to loss), cached under ``out/early_warning/`` keyed by the inputs
and the code, and every operating point of every monitor is then a threshold on those arrays
plus the hysteresis (:func:`vehstab_core.sim.evaluation.hold_warning_runs`, equal to the
StabilityMonitor's on a test).

Frozen before the scoring run (and not changed by looking at its results):

* the monitors' knobs and their sweep grids (``_early_warning_score.MONITORS``), the
  hysteresis (0.3 s);
* the scenario matrix below and the near-limit drive generator; the *scoring* seeds of the
  own-model suite start at :data:`EVAL_SEED` (fresh: 1000+ and 2000+ were read by earlier
  evaluations), the generator was checked on the *tuning* seeds from :data:`TUNING_SEED` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from vehstab_core.sim.manoeuvres import (FrictionStep, RampSteer, SineWithDwell, StepSteer,
                                         critical_steering_angle)
from vehstab_core.sim.simulation import Inputs

# ---------------------------------------------------------------------------------------------
# The frozen scenario matrix
# ---------------------------------------------------------------------------------------------

STEP = 0.01
"""Sampling (and publishing) period of the simulated car [s] (100 Hz)."""
SPEEDS = (10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
"""V_x of the manoeuvres [m/s]."""
MUS = (0.3, 0.6)
"""Road friction of the suite [-] (wet, and a damp/worn road)."""
MAX_STEERING_ANGLE = 0.3
"""Largest road-wheel angle used [rad] (the region table's edge; larger inputs are skipped)."""
RAMP_RATES = (0.005, 0.02)
"""Ramp-steer rates [rad/s] at the road wheel (~5 and ~18 deg/s at the hand wheel, ratio 16)."""
SINE_MULTIPLES = (0.8, 1.0, 1.2, 1.5, 2.0, 3.0)
"""Sine-with-dwell amplitudes in multiples of the critical steering angle (0.7 Hz, 0.5 s dwell)."""
STEP_MULTIPLES = (0.9, 1.1, 1.5, 2.0, 3.0, 5.0, 8.0)
"""Step-steer targets in multiples of the critical steering angle."""
STEP_RISE_TIME = 0.15
"""Step-steer rise time [s] (ISO 7401-like)."""
MU_DROPS = ((0.6, 0.3), (0.3, 0.15))
"""(before, after) friction of the mu-drop scenarios [-]."""
MU_DROP_SPEEDS = (10.0, 20.0, 30.0, 40.0)
MU_DROP_FRACTIONS = (0.5, 0.7, 0.9)
"""Steady-turn steering as a fraction of the critical angle at the friction *before* the drop."""
MU_DROP_TIME = 8.0
"""Time of the drop [s] (the turn is entered over 2 s from t = 1 s)."""
MU_DROP_TOLD = ("at_once", "unaware")
"""What the monitors are told after the drop: the new friction at once, or still the old one."""
NEAR_LIMIT_DRIVES = 300
NEAR_LIMIT_DRIVE_S = 120.0
"""Near-limit driving per friction: 300 drives x 120 s = 10 simulated hours (20 h in all), the
issue's figure. (A first scoring run had 60 per friction, 4 h, cut for CPU while the machine
was at a load of 15-18; the load fell and the full 20 h were run. Seeds 3000-3059 and
4000-4059 of those 4 h are part of the 20 h: nothing is tuned on them.)"""
EVAL_SEED = 3000
"""First scoring seed of the near-limit drives (seed = EVAL_SEED + 1000 * friction index + k).
Fresh: seeds 1000-1129 and 2000-2129 were scored by the earlier evaluations and read."""
TUNING_SEED = 0
"""First seed of the drives used to check the generator (never scored)."""
END_AFTER_LOSS = 0.5
"""Monitors are scored up to this long after a loss of control [s]."""


# ---------------------------------------------------------------------------------------------
# Critical steering angles (only to scale the manoeuvres)
# ---------------------------------------------------------------------------------------------


class Critical:
    """Critical steering angle of the *preset* vs speed, per friction (tabulated from the region).

    Used only to scale manoeuvres, as a test engineer would from the nominal car.
    """

    def __init__(self, region, mus) -> None:
        self.speeds = np.arange(5.0, 45.01, 0.25)
        self.table = {float(mu): np.array([critical_steering_angle(region, float(v), float(mu))
                                           for v in self.speeds]) for mu in mus}

    def __call__(self, speed, mu: float):
        return np.interp(speed, self.speeds, self.table[float(mu)])


# ---------------------------------------------------------------------------------------------
# Near-limit driving (seeded; curves and lane changes at 70-95 % of the critical angle)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class NearLimitDrives:
    """A batch of generated drives: a signed multiple of the critical angle and a speed, tabulated.

    ``delta(t) = multiple(t) * delta_crit(V(t), mu)``; linear interpolation between the table
    rows (spacing ``time_step``); the acceleration is the slope of the speed table.
    """

    time_step: float
    multiple: np.ndarray
    """(K, N) signed multiples of the critical steering angle."""
    speed: np.ndarray
    """(K, N) V_x [m/s]."""
    mu: float
    crit_speeds: np.ndarray
    crit_values: np.ndarray

    def __call__(self, t) -> Inputs:
        t = np.asarray(t, dtype=float)
        flat = np.atleast_1d(t).reshape(-1)
        k = self.multiple.shape[0]
        x = np.clip(flat / self.time_step, 0.0, k - 1.0)
        i = np.minimum(np.floor(x).astype(np.int64), k - 2)
        w = (x - i)[:, None]
        m = self.multiple[i] * (1 - w) + self.multiple[i + 1] * w
        v = self.speed[i] * (1 - w) + self.speed[i + 1] * w
        acc = (self.speed[i + 1] - self.speed[i]) / self.time_step
        delta = m * np.interp(v, self.crit_speeds, self.crit_values)
        mu = np.full_like(v, self.mu)
        if t.ndim == 0:
            return Inputs(delta[0], v[0], acc[0], mu[0])
        return Inputs(delta, v, acc, mu)


def _smooth(u):
    """0 -> 1 cosine ramp on u in [0, 1]."""
    return 0.5 * (1.0 - np.cos(np.pi * np.clip(u, 0.0, 1.0)))


def near_limit_profile(seed: int, duration: float, step: float = STEP
                       ) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """One drive: (multiple (K,), speed (K,), events) from ``seed``.

    Events: curves (entry 1-2.5 s, hold 2-8 s, exit 1-2.5 s at a = 0.70-0.95 of the critical
    angle, either side; in 35 % of them a brief overshoot to 1.00-1.08 x for 0.2-0.5 s), lane
    changes (one sine period of 2.5-4 s at 0.70-0.95 x) and straights (1-4 s); speed holds of
    4-15 s and ramps at 0.5-1.5 m/s^2 between speeds drawn from 10-40 m/s.
    """
    rng = np.random.default_rng(seed)
    k = int(round(duration / step)) + 1
    t = np.arange(k) * step
    m = np.zeros(k)
    events: list[dict] = []
    now = 2.0  # straight start
    while now < duration:
        kind = rng.choice(["curve", "lane_change", "straight"], p=[0.5, 0.35, 0.15])
        side = rng.choice([-1.0, 1.0])
        if kind == "curve":
            a = rng.uniform(0.70, 0.95)
            t_in, hold, t_out = rng.uniform(1.0, 2.5), rng.uniform(2.0, 8.0), rng.uniform(1.0, 2.5)
            tau = t - now
            prof = np.where(tau < t_in, _smooth(tau / t_in),
                            np.where(tau < t_in + hold, 1.0,
                                     1.0 - _smooth((tau - t_in - hold) / t_out)))
            prof = np.where((tau >= 0) & (tau < t_in + hold + t_out), prof, 0.0)
            m += side * a * prof
            ev = {"kind": "curve", "start": now, "multiple": a, "side": side}
            if rng.random() < 0.35:
                peak, dur = rng.uniform(1.00, 1.08), rng.uniform(0.2, 0.5)
                t0 = now + t_in + rng.uniform(0.0, max(hold - dur, 0.0))
                bump = np.where((t >= t0) & (t < t0 + dur), np.sin(np.pi * (t - t0) / dur) ** 2,
                                0.0)
                m += side * (peak - a) * bump
                ev["overshoot"] = {"start": t0, "peak_multiple": peak, "duration": dur}
            events.append(ev)
            now += t_in + hold + t_out
        elif kind == "lane_change":
            a, period = rng.uniform(0.70, 0.95), rng.uniform(2.5, 4.0)
            tau = t - now
            m += np.where((tau >= 0) & (tau < period), side * a * np.sin(2 * np.pi * tau / period),
                          0.0)
            events.append({"kind": "lane_change", "start": now, "multiple": a, "side": side,
                           "period": period})
            now += period
        else:
            now += rng.uniform(1.0, 4.0)
        now += rng.uniform(0.0, 1.0)  # short straight between events
    # speed: holds and ramps
    knots_t, knots_v = [0.0], [rng.uniform(10.0, 40.0)]
    while knots_t[-1] < duration:
        knots_t.append(knots_t[-1] + rng.uniform(4.0, 15.0))
        knots_v.append(knots_v[-1])
        target = rng.uniform(10.0, 40.0)
        knots_t.append(knots_t[-1] + abs(target - knots_v[-1]) / rng.uniform(0.5, 1.5))
        knots_v.append(target)
    v = np.interp(t, knots_t, knots_v)
    return m, v, events


def near_limit_batch(seeds, mu: float, crit: Critical, duration: float = NEAR_LIMIT_DRIVE_S
                     ) -> tuple[NearLimitDrives, list[dict]]:
    """The drives of ``seeds`` as one batched manoeuvre, with their event lists."""
    profiles = [near_limit_profile(int(s), duration) for s in seeds]
    mult = np.stack([p[0] for p in profiles], axis=1)
    speed = np.stack([p[1] for p in profiles], axis=1)
    man = NearLimitDrives(STEP, mult, speed, float(mu), crit.speeds, crit.table[float(mu)])
    meta = [{"seed": int(s), "mu": float(mu), "events": len(p[2]),
             "overshoots": sum(1 for e in p[2] if "overshoot" in e)}
            for s, p in zip(seeds, profiles)]
    return man, meta


# ---------------------------------------------------------------------------------------------
# Batches of manoeuvres
# ---------------------------------------------------------------------------------------------


@dataclass
class Batch:
    """Runs simulated together: one (batched) manoeuvre, metadata per run."""

    family: str
    manoeuvre: Callable
    duration: float
    runs: list[dict]
    told_mu: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    """(time (T,), published mu (T, N)) -> friction told to the monitors, before the bias."""
    stop_on_spin: bool = True


def _arr(runs, key):
    return np.array([r[key] for r in runs], dtype=float)


def ramp_batches(crit: Critical) -> list[Batch]:
    out = []
    for mu in MUS:
        runs = [{"speed": v, "mu": mu, "rate": rate, "critical_steering_angle": float(crit(v, mu))}
                for v in SPEEDS for rate in RAMP_RATES]
        dur = max(1.0 + 1.6 * r["critical_steering_angle"] / r["rate"] + 4.0 for r in runs)
        man = RampSteer(speed=_arr(runs, "speed"), rate=_arr(runs, "rate"), start_time=1.0,
                        max_steering_angle=MAX_STEERING_ANGLE, mu=mu)
        out.append(Batch("ramp_steer", man, min(dur, 80.0), runs))
    return out


def sine_batches(crit: Critical) -> list[Batch]:
    out = []
    for mu in MUS:
        runs = []
        for v in SPEEDS:
            c = float(crit(v, mu))
            for k in SINE_MULTIPLES:
                if k * c <= MAX_STEERING_ANGLE:
                    runs.append({"speed": v, "mu": mu, "multiple": k, "amplitude": k * c,
                                 "critical_steering_angle": c})
        man = SineWithDwell(speed=_arr(runs, "speed"), amplitude=_arr(runs, "amplitude"),
                            frequency=0.7, dwell_time=0.5, start_time=1.0, mu=mu)
        out.append(Batch("sine_with_dwell", man, 1.0 + 1 / 0.7 + 0.5 + 5.0, runs))
    return out


def step_batches(crit: Critical) -> list[Batch]:
    out = []
    for mu in MUS:
        runs = []
        for v in SPEEDS:
            c = float(crit(v, mu))
            for k in STEP_MULTIPLES:
                if k * c <= MAX_STEERING_ANGLE:
                    runs.append({"speed": v, "mu": mu, "multiple": k, "steering_angle": k * c,
                                 "critical_steering_angle": c})
        man = StepSteer(speed=_arr(runs, "speed"), steering_angle=_arr(runs, "steering_angle"),
                        start_time=1.0, rise_time=STEP_RISE_TIME, mu=mu)
        out.append(Batch("step_steer", man, 9.0, runs))
    return out


def mu_drop_batches(crit: Critical) -> list[Batch]:
    out = []
    for hi, lo in MU_DROPS:
        for told in MU_DROP_TOLD:
            runs = []
            for v in MU_DROP_SPEEDS:
                c = float(crit(v, hi))
                for f in MU_DROP_FRACTIONS:
                    runs.append({"speed": v, "mu": hi, "mu_after": lo, "fraction": f,
                                 "steering_angle": f * c, "critical_steering_angle": c,
                                 "told": told})
            base = StepSteer(speed=_arr(runs, "speed"), steering_angle=_arr(runs, "steering_angle"),
                             start_time=1.0, rise_time=2.0, mu=hi)
            man = FrictionStep(base=base, mu=lo, start_time=MU_DROP_TIME)
            if told == "unaware":
                told_fn = lambda t, mu, hi=hi: np.full_like(mu, hi)
            else:
                told_fn = None
            out.append(Batch("mu_drop", man, MU_DROP_TIME + 8.0, runs, told_fn))
    return out


def near_limit_batches(crit: Critical, drives: int, seed0: int = EVAL_SEED) -> list[Batch]:
    out = []
    for i, mu in enumerate(MUS):
        seeds = [seed0 + 1000 * i + k for k in range(drives)]
        man, meta = near_limit_batch(seeds, mu, crit)
        out.append(Batch("near_limit", man, NEAR_LIMIT_DRIVE_S, meta, stop_on_spin=False))
    return out


def all_batches(crit: Critical, near_limit_drives: int = NEAR_LIMIT_DRIVES) -> list[Batch]:
    return (ramp_batches(crit) + sine_batches(crit) + step_batches(crit) + mu_drop_batches(crit)
            + near_limit_batches(crit, near_limit_drives))




# ---------------------------------------------------------------------------------------------
# A suite's runs as flat arrays: the per-state quantities, computed once
# ---------------------------------------------------------------------------------------------


@dataclass
class RunRecord:
    """One run as both monitors see it, with its ground truth (before concatenation)."""

    family: str
    meta: dict
    steering_angle: np.ndarray
    """delta the monitors see [rad], 100 Hz from t = 0."""
    longitudinal_speed: np.ndarray
    sideslip_angle: np.ndarray
    """Published beta [rad]."""
    yaw_rate: np.ndarray
    mu_told: np.ndarray
    """Friction the monitors are told [-]."""
    env_ratio: np.ndarray
    """Production envelope: |r| / (0.85 mu g / V_x) [-]."""
    env_index: np.ndarray
    """Production envelope: |2.49 dbeta/dt + 9.55 beta| [-]."""
    loss_time: float
    """First |beta| > 0.3 rad of the true trajectory [s], NaN if none."""
    plough_time: float
    """Terminal-understeer onset [s], NaN if none."""
    critical_time: float
    """When the family's critical input begins [s] (an episode on before it is *standing*)."""


ARRAYS = ("steering_angle", "longitudinal_speed", "sideslip_angle", "yaw_rate", "mu_told",
          "env_ratio", "env_index")
STATE_ARRAYS = ARRAYS + ("stanford_ratio", "level", "time_to_loss")


@dataclass
class Suite:
    """All runs of a suite end to end (R runs, N samples) with every per-state quantity."""

    name: str
    starts: np.ndarray
    """(R + 1,) first sample of each run, N at the end."""
    time_step: float
    family: list
    meta: list
    loss_index: np.ndarray
    """(R,) sample of the loss of control, -1 if none."""
    plough_index: np.ndarray
    critical_index: np.ndarray
    """(R,) first sample at or after the critical input's start (0 for benign driving)."""
    benign: np.ndarray
    """(R,) near-limit (benign) driving: where false alarms are counted."""
    arrays: dict
    """STATE_ARRAYS -> (N,) arrays; ``level`` the static level, ``time_to_loss`` [s] where
    that level is UNSTABLE (NaN elsewhere and where unknown), ``stanford_ratio`` the larger of
    the Stanford envelope's two ratios at scale 1."""
    info: dict
    """How the suite was made (counts, exclusions, costs)."""

    @property
    def samples(self) -> int:
        return int(self.starts[-1])

    def eligible(self) -> np.ndarray:
        """(N,) samples where a warning episode that starts is a false alarm: benign driving,
        more than FALSE_ALARM_GUARD before any loss of control."""
        from vehstab_core.sim.evaluation import FALSE_ALARM_GUARD

        n = np.diff(self.starts)
        run = np.repeat(np.arange(n.size), n)
        k = np.arange(self.samples) - self.starts[:-1][run]
        guard = int(round(FALSE_ALARM_GUARD / self.time_step))
        limit = np.where(self.loss_index >= 0, self.loss_index - self.starts[:-1] - guard,
                         np.iinfo(np.int64).max)
        return self.benign[run] & (k < limit[run])

    def hours(self) -> float:
        return float(np.count_nonzero(self.eligible())) * self.time_step / 3600.0


def _index(t_event: float, step: float, n: int) -> int:
    """First sample with time >= t_event (the lead-time convention), -1 for NaN/beyond."""
    if not math.isfinite(t_event):
        return -1
    k = int(math.ceil(t_event / step - 1e-9))
    return k if k < n else -1


def concatenate(name: str, records: list[RunRecord], step: float, info: dict) -> Suite:
    """The records end to end (per-state quantities other than theirs are filled later)."""
    n = np.array([r.steering_angle.size for r in records], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(n)]).astype(np.int64)
    loss = np.array([_index(r.loss_time, step, k) for r, k in zip(records, n)], np.int64)
    plough = np.array([_index(r.plough_time, step, k) for r, k in zip(records, n)], np.int64)
    crit = np.array([max(_index(r.critical_time, step, k), 0) if math.isfinite(r.critical_time)
                     else 0 for r, k in zip(records, n)], np.int64)
    arrays = {k: np.concatenate([getattr(r, k) for r in records]) for k in ARRAYS}
    return Suite(name, starts, step, [r.family for r in records], [r.meta for r in records],
                 np.where(loss >= 0, loss + starts[:-1], -1),
                 np.where(plough >= 0, plough + starts[:-1], -1), crit + starts[:-1],
                 np.array([r.family == "near_limit" for r in records]), arrays, info)


def save_suite(suite: Suite, path) -> None:
    import json

    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, starts=suite.starts, loss_index=suite.loss_index,
             plough_index=suite.plough_index, critical_index=suite.critical_index,
             benign=suite.benign, header=json.dumps({
                 "name": suite.name, "time_step": suite.time_step, "family": suite.family,
                 "meta": suite.meta, "info": suite.info}),
             **{f"a_{k}": v for k, v in suite.arrays.items()})
    tmp.replace(path)


def load_suite(path) -> Suite:
    import json

    with np.load(path, allow_pickle=False) as z:
        h = json.loads(str(z["header"]))
        arrays = {k[2:]: z[k] for k in z.files if k.startswith("a_")}
        return Suite(h["name"], z["starts"], h["time_step"], h["family"], h["meta"],
                     z["loss_index"], z["plough_index"], z["critical_index"], z["benign"],
                     arrays, h["info"])


# ---------------------------------------------------------------------------------------------
# The own-model suite: the single-track model as the truth (batched simulation)
# ---------------------------------------------------------------------------------------------


def own_model_records(params, batches: list[Batch]) -> list[RunRecord]:
    """Simulate the batches (noise-free, nominal car) and cut them into runs."""
    from vehstab_core.sim.envelope import check_envelope
    from vehstab_core.sim.evaluation import ground_truth
    from vehstab_core.sim.simulation import SimulationOptions, simulate

    out = []
    for batch in batches:
        traj = simulate(params, batch.manoeuvre, batch.duration, SimulationOptions(step=STEP),
                        stop_on_spin=batch.stop_on_spin)
        t = traj.time
        loss, plough = ground_truth(t, params, traj.sideslip_angle, traj.yaw_rate,
                                    traj.steering_angle, traj.longitudinal_speed)
        told = traj.mu if batch.told_mu is None else batch.told_mu(t, traj.mu)
        env = check_envelope(t, traj.measured_sideslip_angle, traj.measured_yaw_rate,
                             traj.longitudinal_speed, told)
        for j, meta in enumerate(batch.runs):
            end = t[-1] if not np.isfinite(loss[j]) else min(t[-1], loss[j] + END_AFTER_LOSS)
            n = int(np.searchsorted(t, end + 1e-9, side="right"))
            col = lambda a: np.ascontiguousarray(a[:n, j], dtype=float)  # noqa: E731
            out.append(RunRecord(
                batch.family, dict(meta), col(traj.steering_angle), col(traj.longitudinal_speed),
                col(traj.measured_sideslip_angle), col(traj.measured_yaw_rate), col(told),
                col(env.yaw_rate_ratio), col(env.phase_plane_index), float(loss[j]),
                float(plough[j]), MANOEUVRE_START[batch.family]))
        del traj
    return out


MANOEUVRE_START = {"ramp_steer": 1.0, "sine_with_dwell": 1.0, "step_steer": 1.0,
                   "mu_drop": MU_DROP_TIME, "near_limit": -math.inf}
"""When each family's critical input begins [s]: a warning already on before it is *standing*."""


# ---------------------------------------------------------------------------------------------
# The plant suite: CommonRoad's multi-body car as the truth (cached plant runs)
# ---------------------------------------------------------------------------------------------


def plant_records(jobs, runs) -> tuple[list[RunRecord], list[dict]]:
    """Records of the valid plant runs and the list of the excluded (invalid) ones."""
    from vehstab_core.sim.envelope import check_envelope
    import _early_warning_plant as W

    by_cmd = {}
    for cmd, run in zip(W.unique_commands(jobs), runs):
        by_cmd[id(cmd)] = run
    records, excluded = [], []
    for job in jobs:
        run = by_cmd[id(job.command)]
        if not run.valid:
            excluded.append({"family": job.family, **job.meta, "status": run.status.value,
                             "end_s": round(float(run.end_time), 3)})
            continue
        n = run.time.size
        if run.status.value != "completed":  # lost control, then lifted a wheel: cut at the lift
            n = int(np.searchsorted(run.time, run.end_time, side="left"))
        told = run.mu[:n].copy()
        if job.told_before_drop:
            told[:] = run.mu[0]
        t = run.time[:n]
        b, r, v = run.sideslip_angle[:n], run.yaw_rate[:n], run.longitudinal_speed[:n]
        env = check_envelope(t, b, r, v, told)
        meta = {**job.meta, "status": run.status.value,
                "steering_clipped_fraction": round(run.steering_clipped_fraction, 4),
                "max_steering_error_rad": round(run.max_steering_error, 5)}
        records.append(RunRecord(job.family, meta, run.steering_angle[:n].copy(), v.copy(),
                                 b.copy(), r.copy(), told, np.asarray(env.yaw_rate_ratio, float),
                                 np.asarray(env.phase_plane_index, float), float(run.loss_time),
                                 float(run.understeer_time), W.MANOEUVRE_START[job.family]))
    return records, excluded


# ---------------------------------------------------------------------------------------------
# vehstab's per-state quantities (2 processes): static level and the predicted time to loss
# ---------------------------------------------------------------------------------------------

_REGION = None


def _init_worker(path: str, expected_hash: str) -> None:
    global _REGION
    from vehstab_core.region.table import load_region

    _REGION = load_region(path, expected_hash)


def _assess_chunk(args):
    """(static level, time to loss where UNSTABLE, scalar/batch level disagreements)."""
    from vehstab_core.region.assess import AssessOptions, Level, assess
    from vehstab_core.region.batch import assess_batch

    d, v, b, r, mu = args
    level = assess_batch(_REGION, d, v, b, r, mu).level.astype(np.int8)
    ttl = np.full(d.size, np.nan)
    opt = AssessOptions(predict=True)
    differ = 0
    for i in np.flatnonzero(level == int(Level.UNSTABLE)).tolist():
        a = assess(_REGION, float(d[i]), float(v[i]), float(b[i]), float(r[i]), float(mu[i]),
                   0.0, opt)
        ttl[i] = a.time_to_loss_s
        differ += a.level is not Level.UNSTABLE
    return level, ttl, differ


def vehstab_quantities(suite: Suite, region_path, region_hash: str, workers: int) -> dict:
    """Fill the suite's ``level`` and ``time_to_loss`` arrays; returns counts and cost."""
    import time
    from concurrent.futures import ProcessPoolExecutor

    a = suite.arrays
    cols = [a[k] for k in ("steering_angle", "longitudinal_speed", "sideslip_angle",
                           "yaw_rate", "mu_told")]
    n = suite.samples
    edges = np.linspace(0, n, max(workers * 8, n // 50000 + 1) + 1).astype(int)
    chunks = [tuple(c[i:j] for c in cols) for i, j in zip(edges[:-1], edges[1:]) if j > i]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max(1, workers), initializer=_init_worker,
                             initargs=(str(region_path), region_hash)) as pool:
        parts = list(pool.map(_assess_chunk, chunks))
    a["level"] = np.concatenate([p[0] for p in parts])
    a["time_to_loss"] = np.concatenate([p[1] for p in parts])
    return {"assess_wall_s": round(time.perf_counter() - t0, 1), "states": n,
            "static_unstable_states": int(np.count_nonzero(a["level"] == _unstable_value())),
            "scalar_disagrees_with_batch": int(sum(p[2] for p in parts))}


def _unstable_value() -> int:
    from vehstab_core.region.assess import Level

    return int(Level.UNSTABLE)


def stanford_ratio(suite: Suite, params) -> None:
    """Fill ``stanford_ratio``: max(|r| / (mu g / V_x), |alpha_r| / alpha_r,peak) at scale 1."""
    from vehstab_core.sim.stanford_envelope import StanfordEnvelopeOptions, check_stanford_envelope

    a = suite.arrays
    res = check_stanford_envelope(a["sideslip_angle"], a["yaw_rate"], a["longitudinal_speed"],
                                  a["mu_told"], StanfordEnvelopeOptions.from_params(params))
    a["stanford_ratio"] = np.maximum(res.yaw_rate_ratio, res.rear_slip_ratio)


def _num(x):
    """JSON-safe number: None for NaN/inf, else rounded to 4 decimals."""
    return None if x is None or not math.isfinite(x) else round(float(x), 4)
