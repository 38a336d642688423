"""The independent-plant suite of the early-warning bench (frozen before any scoring run).

The plant is CommonRoad's multi-body BMW 320i (:mod:`vehstab_core.sim.plant_commonroad`,
parameter set 2; mu by scaling its tyre's ``p_dy1``/``p_dx1``; runs end at zero wheel load or a
non-finite state and are then invalid; the steering-rate clip is reported per run; runs cached
under ``out/plant_cache``). Amplitudes are multiples of the *plant's* empirical critical
steering angle (``bench/results/plant_limits.json``, the steady-state maximum of a_y on slow
ramps), as a test engineer would scale them from the car's own limit ramps.

Benign driving, rescaled for this plant (stated before scoring)
----------------------------------------------------------------
The first suite's near-limit generator spins this car: in a curve near its a_y plateau the
generator's speed ramps brake at 0.5-1.5 m/s^2, load moves forward and the rear saturates
(docs/independent_plant.md, section 4). "Benign" is therefore rescaled for the plant as the
identification log already was (bench/plant_log.py): the generator's multiples of the plant's
critical angle scaled by :data:`BENIGN_STEERING_SCALE` per friction, speeds capped at 35 m/s,
slow-downs rate-limited to :data:`BENIGN_MAX_DECELERATION`, and on the damp road (mu 0.6)
only. Checked on the *tuning* seeds only (0-3 at mu 0.3, 100-103 at mu 0.6; 120 s each): at
mu 0.6 no tuning drive lost control (as the 300 s identification log, seed 7000, did not); at
mu 0.3 three of four spun, and smaller scales could not be checked in this session's CPU
budget, so the wet road has manoeuvres but no benign driving (docs/early_warning.md). A benign drive of the scoring seeds that still
loses control counts as the loss of control it is (an event, and no false alarms within 10 s
before it), not as a false alarm.

Scoring seeds start at :data:`BENIGN_SEED` (never used before: tuning 0+, first suite 1000+,
2000+, 3000-3299 and 4000-4299, identification 7000+).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant_log import critical_angle_table, drive_command
from vehstab_core.sim import plant_commonroad as P
from vehstab_core.sim.manoeuvres import (FrictionStep, RampSteer, SineWithDwell, StepSteer,
                                         Tabulated)

PARAMETER_SET = 2
SPEEDS = (15.0, 20.0, 25.0, 30.0)
"""V_x of the manoeuvres [m/s]."""
MUS = (0.3, 0.6)
"""Friction of the manoeuvres and of the benign driving [-]."""
MAX_STEERING = 0.3
"""Largest road-wheel angle [rad] (the identified region's table edge)."""
SINE_MULTIPLES = (1.0, 1.5, 2.0, 3.0, 5.0)
STEP_MULTIPLES = (1.1, 2.0, 5.0)
RAMP_RATE = 0.02
"""Ramp-steer rate [rad/s]."""
DROP_FRACTIONS = (0.7, 0.9)
DROPS = {0.6: 0.3, 0.3: 0.15}
DROP_TIME = 8.0
"""Time of the friction drop [s] (the turn is entered over 2 s from t = 1 s)."""
MU_DROP_TOLD = ("at_once", "unaware")
"""What the monitors are told after a drop: the new friction at once, or still the old one."""
BENIGN_SEED = 5000
"""First scoring seed of the benign drives (seed = BENIGN_SEED + 100 * friction index + k)."""
BENIGN_DRIVES = 100
"""Benign drives: 100 x 120 s = 3.3 simulated hours before the invalid stretches are cut (the
issue asks for at least 3 h). Earlier runs had 16 (0.49 h), because on the shared 2-core machine
at a load of 15-18 the plant ran at about 4 min of wall time per drive and worker; raised on a
quieter machine, before any scoring of the new drives (the count is no monitor setting)."""
BENIGN_DRIVE_S = 120.0
BENIGN_MUS = (0.6,)
"""Friction of the benign driving [-]."""
BENIGN_STEERING_SCALE = {0.6: 0.8}
"""Factor on the generator's multiples of the plant's critical angle, per friction [-]."""
BENIGN_MAX_DECELERATION = 0.3
"""Slow-downs no faster than this in benign driving [m/s^2]."""
BENIGN_MAX_SPEED = 35.0
MANOEUVRE_START = {"ramp_steer": 1.0, "sine_with_dwell": 1.0, "step_steer": 1.0,
                   "mu_drop": DROP_TIME, "near_limit": -np.inf}


@dataclass(frozen=True)
class PlantJob:
    """One plant run of the suite: what it is (``meta``), its command, what the monitors are told."""

    family: str
    meta: dict
    command: P.PlantCommand
    told_before_drop: bool = False
    """mu_drop 'unaware': the monitors keep being told the friction before the drop."""


def _crit(mu: float, v: float) -> float:
    speeds, crit, _ = critical_angle_table(mu, PARAMETER_SET)
    return float(np.interp(v, speeds, crit))


def _family_jobs(mu: float, v: float) -> list[PlantJob]:
    dc = _crit(mu, v)
    base = {"mu": mu, "speed": v, "critical_steering_angle": round(dc, 5)}
    out = []
    for m in SINE_MULTIPLES:
        man = SineWithDwell(speed=v, amplitude=min(m * dc, MAX_STEERING), mu=mu)
        out.append(PlantJob("sine_with_dwell", {**base, "multiple": m},
                            P.command_from(man, float(man.end_time) + 4.0)))
    for m in STEP_MULTIPLES:
        man = StepSteer(speed=v, steering_angle=min(m * dc, MAX_STEERING), rise_time=0.15, mu=mu)
        out.append(PlantJob("step_steer", {**base, "multiple": m}, P.command_from(man, 8.0)))
    man = RampSteer(speed=v, rate=RAMP_RATE, start_time=1.0, max_steering_angle=MAX_STEERING,
                    mu=mu)
    out.append(PlantJob("ramp_steer", {**base, "rate": RAMP_RATE},
                        P.command_from(man, min(1.0 + 2.0 * dc / RAMP_RATE + 4.0, 20.0))))
    for f in DROP_FRACTIONS:
        tab = Tabulated(time=(0.0, 1.0, 3.0, 30.0), steering_angle=(0, 0, f * dc, f * dc),
                        speed=(v,) * 4, mu=mu)
        cmd = P.command_from(FrictionStep(base=tab, mu=DROPS[mu], start_time=DROP_TIME),
                             DROP_TIME + 8.0)
        for told in MU_DROP_TOLD:
            out.append(PlantJob("mu_drop", {**base, "mu_after": DROPS[mu], "fraction": f,
                                            "told": told}, cmd, told == "unaware"))
    return out


def benign_jobs(drives: int = BENIGN_DRIVES) -> list[PlantJob]:
    """The benign drives (frictions alternating, so that a partial cache covers each)."""
    out = []
    for k in range(drives):
        for i, mu in enumerate(BENIGN_MUS):
            seed = BENIGN_SEED + 100 * i + k
            cmd, _ = drive_command(seed, BENIGN_DRIVE_S, mu, PARAMETER_SET,
                                   BENIGN_STEERING_SCALE[mu], BENIGN_MAX_SPEED,
                                   BENIGN_MAX_DECELERATION)
            out.append(PlantJob("near_limit", {"mu": mu, "seed": seed,
                                               "steering_scale": BENIGN_STEERING_SCALE[mu]}, cmd))
    return out


def family_jobs() -> list[PlantJob]:
    """Ramps, steps, sine with dwell and friction drops at every speed and friction."""
    return [j for mu in MUS for v in SPEEDS for j in _family_jobs(mu, v)]


def all_jobs(drives: int = BENIGN_DRIVES) -> list[PlantJob]:
    return family_jobs() + benign_jobs(drives)


def unique_commands(jobs: list[PlantJob]) -> list[P.PlantCommand]:
    """Each distinct command once (the two 'told' variants of a drop share one plant run)."""
    seen, out = set(), []
    for j in jobs:
        if id(j.command) not in seen:
            seen.add(id(j.command))
            out.append(j.command)
    return out


def fill_cache(cache_dir, workers: int = 2, drives: int = BENIGN_DRIVES) -> list[P.PlantRun]:
    """Run (or read from the cache) every plant run of the suite."""
    return P.run_many(unique_commands(all_jobs(drives)), PARAMETER_SET, cache_dir, workers)


if __name__ == "__main__":  # warm the cache: python3 bench/_early_warning_plant.py [workers]
    import sys
    from pathlib import Path

    runs = fill_cache(Path(__file__).resolve().parents[1] / "out" / "plant_cache",
                      int(sys.argv[1]) if len(sys.argv) > 1 else 2)
    print(f"{len(runs)} plant runs in the cache")
