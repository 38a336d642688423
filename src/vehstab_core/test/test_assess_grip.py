"""Grip margin (plough): stored by the limits function, warned before a plough, batch = scalar."""

from __future__ import annotations

import math

import numpy as np
import pytest

from batch_inputs import batch_inputs
from vehstab_core.analysis.limits import GripLimitKind, Side, grip_limit
from vehstab_core.model.axle import Axle
from vehstab_core.precompute.region import precompute_region
from vehstab_core.region.assess import AssessOptions, Level, assess
from vehstab_core.region.batch import assess_batch
from vehstab_core.region.grip import GRIP_ARRAYS, LimitKind
from vehstab_core.region.table import Region, RegionGrid, load_region, region_from_computation
from vehstab_core.sim.manoeuvres import RampSteer
from vehstab_core.sim.simulation import simulate

# A small BMW 320i table around the speeds of the issue (15-30 m/s): ~3 s of CPU.
GRID = RegionGrid(speed_min=12.0, speed_max=40.0, max_steering_angle=0.4, rows=9, columns=9,
                  basins=False, band_speeds=4, curve_step=0.02)


@pytest.fixture(scope="module")
def bmw_region(bmw_params):
    return region_from_computation(precompute_region(bmw_params, GRID, workers=1), "bmw_320i")


def test_rows_hold_the_limits_function(bmw_region, bmw_params):
    """One function for `vehstab limits` and the region: the stored rows are grip_limit's."""
    ref = bmw_params.with_mu(bmw_params.road.mu_ref)
    a = bmw_region.arrays
    for i in (0, 4, 8):
        v = float(a["row_speed"][i])
        g = grip_limit(ref, v, side=Side.LEFT, max_steering_angle=GRID.max_steering_angle)
        assert g.kind is GripLimitKind.PLOUGH and g.limiting_axle is Axle.FRONT
        assert a["row_grip_lateral_acceleration"][i] == pytest.approx(
            g.max_lateral_acceleration, rel=1e-6)
        assert a["row_grip_steering_angle"][i] == pytest.approx(g.steering_angle, abs=1e-5)
        assert a["row_grip_kind"][i] == LimitKind.PLOUGH and a["row_grip_axle"][i] == Axle.FRONT


def test_slow_ramp_warns_of_the_plough_before_it(bmw_region, bmw_params):
    """The issue's case: the BMW ploughs with no fold on its stable branch. On a slow steering
    ramp (0.01 rad/s, 20 m/s, dry road) the first warning is LOW_MARGIN with the plough's own
    reason, before the simulated lateral acceleration peaks, and not before 85 % of it."""
    v, mu = 20.0, bmw_params.road.mu
    tr = simulate(bmw_params, RampSteer(speed=v, rate=0.01, start_time=0.0,
                                        max_steering_angle=0.2, mu=mu), 16.0)
    ay = v * (np.gradient(tr.sideslip_angle, tr.time) + tr.yaw_rate)
    t_peak = tr.time[int(np.argmax(ay))]
    batch = assess_batch(bmw_region, tr.steering_angle, v, tr.sideslip_angle, tr.yaw_rate, mu)
    warn = np.flatnonzero(batch.level != Level.STABLE)
    assert warn.size and not np.any(batch.level == Level.UNSTABLE)
    first = int(warn[0])
    assert batch.level[first] == Level.LOW_MARGIN
    assert batch.reason[first].startswith("plough: front axle at the grip limit")
    assert batch.limit_kind[first] == LimitKind.PLOUGH
    assert batch.saturating_axle[first] == Axle.FRONT
    assert tr.time[first] < t_peak - 2.0  # seconds ahead on this ramp
    assert ay[first] > 0.85 * ay.max()
    # past the a_y peak the warning stays on, saying the car runs wide
    late = assess(bmw_region, 0.15, v, tr.sideslip_angle[-1], tr.yaw_rate[-1], mu)
    assert late.level is Level.LOW_MARGIN and "past the grip limit" in late.reason


def test_grip_margin_scales_with_friction(bmw_region, bmw_params):
    """At the same effective speed and scaled state the limit scales with mu / mu_ref."""
    mu_ref = bmw_params.road.mu_ref
    hi = assess(bmw_region, 0.02, 20.0, 0.0, 0.0, mu_ref)
    lo = assess(bmw_region, 0.02, 20.0 * math.sqrt(0.5), 0.0, 0.0, 0.5 * mu_ref)
    assert lo.lateral_acceleration_margin == pytest.approx(0.5 * hi.lateral_acceleration_margin,
                                                           rel=1e-12)


def test_threshold_is_an_option(bmw_region, bmw_params):
    """A state at 93 % of the limit: LOW_MARGIN at the default 10 %, STABLE at 5 %."""
    mu = bmw_params.road.mu
    d, v = 0.07, 20.0
    limit = assess(bmw_region, d, v, 0.0, 0.0, mu).lateral_acceleration_margin
    r = 0.93 * limit / v
    at = lambda f: assess(bmw_region, d, v, -0.01, r, mu,
                          options=AssessOptions(grip_margin_fraction=f))
    assert at(0.1).level is Level.LOW_MARGIN and at(0.1).reason.startswith("plough")
    assert at(0.05).level is Level.STABLE


def test_old_region_file_gives_nan_and_none(bmw_region, tmp_path):
    arrays = {k: v for k, v in bmw_region.arrays.items() if k not in GRIP_ARRAYS}
    Region(bmw_region.header, arrays).save(tmp_path / "old.vsr")
    old = load_region(tmp_path / "old.vsr")
    a = assess(old, 0.15, 20.0, 0.0, 0.2, old.params.road.mu)
    assert math.isnan(a.lateral_acceleration_margin)
    assert a.saturating_axle is Axle.NONE and a.limit_kind is LimitKind.NONE
    assert a.level is Level.STABLE  # no fold on the branch, no grip data: nothing to warn of
    b = assess_batch(old, [0.15], 20.0, 0.0, 0.2, old.params.road.mu)
    assert math.isnan(b.lateral_acceleration_margin[0]) and b.limit_kind[0] == LimitKind.NONE


def test_batch_equals_scalar_on_the_grip_fields(bmw_region):
    x = batch_inputs(1500, seed=21)
    batch = assess_batch(bmw_region, x["steering_angle"], x["speed"], x["beta"], x["r"],
                         x["mu"], x["sigma"])
    kinds = set()
    for i in range(len(batch)):
        ref = assess(bmw_region, x["steering_angle"][i], x["speed"][i], x["beta"][i], x["r"][i],
                     x["mu"][i], x["sigma"][i])
        got = batch.at(i)
        assert (got.level, got.reason, got.limit_kind, got.saturating_axle) == (
            ref.level, ref.reason, ref.limit_kind, ref.saturating_axle)
        a, b = ref.lateral_acceleration_margin, got.lateral_acceleration_margin
        assert a == b or (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-12
        kinds.add((ref.level, ref.limit_kind))
    assert (Level.LOW_MARGIN, LimitKind.PLOUGH) in kinds and (Level.STABLE, LimitKind.PLOUGH) \
        in kinds
