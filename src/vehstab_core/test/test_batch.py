"""assess_batch equals assess on every field; run_monitor equals the monitor fed state by state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from batch_inputs import batch_inputs
from region_fixtures import region_for
from vehstab_core.region.assess import (AssessOptions, Level, StabilityMonitor, WarningRule,
                                        assess)
from vehstab_core.region.batch import assess_batch, warm_up
from vehstab_core.region.series import StateSeries, run_monitor, stale_checks

FLOATS = ("critical_steering_angle_left", "critical_steering_angle_right", "steering_margin",
          "critical_speed_lower", "critical_speed_upper", "speed_margin", "basin_distance",
          "basin_depth", "equilibrium_sideslip_angle", "equilibrium_yaw_rate",
          "front_utilisation", "rear_utilisation", "mu_used", "lateral_acceleration_margin",
          "time_to_loss_s")
EXACT = ("level", "reason", "boundary_type_left", "boundary_type_right", "boundary_type_lower",
         "boundary_type_upper", "in_basin", "in_subcritical_region", "limit_kind",
         "saturating_axle")


@pytest.fixture(scope="module")
def basin_region(tmp_path_factory):
    region = region_for("vehicle", tmp_path_factory.mktemp("regions"), basins=True)
    warm_up(region)  # the batch path's arrays (the scalar road rebuilds the shapes it uses)
    return region


@pytest.fixture(scope="module")
def plain_region(tmp_path_factory):
    return region_for("vehicle", tmp_path_factory.mktemp("regions"), basins=False)


def _differences(region, x, options=AssessOptions()):
    batch = assess_batch(region, x["steering_angle"], x["speed"], x["beta"], x["r"], x["mu"],
                         x["sigma"], options)
    bad = []
    for i in range(len(batch)):
        ref = assess(region, x["steering_angle"][i], x["speed"][i], x["beta"][i], x["r"][i],
                     x["mu"][i], x["sigma"][i], options)
        got = batch.at(i)
        for k in EXACT:
            if getattr(ref, k) != getattr(got, k):
                bad.append((i, k, getattr(ref, k), getattr(got, k)))
        for k in FLOATS + ("eigenvalues_real", "eigenvalues_imag"):
            a, b = np.asarray(getattr(ref, k), float), np.asarray(getattr(got, k), float)
            same = (a == b) | (np.isnan(a) & np.isnan(b))
            if not same.all() and not np.all(np.abs(a - b)[~same] <= 1e-12):
                bad.append((i, k, a, b))
    return batch, bad


def test_batch_equals_scalar_on_random_inputs_with_basins(basin_region):
    x = batch_inputs(10_000, seed=13)
    batch, bad = _differences(basin_region, x)
    assert bad == []
    levels = set(batch.level.tolist())
    # the mix reaches every level an assessment can give
    assert {Level.STABLE, Level.LOW_MARGIN, Level.UNSTABLE, Level.INVALID,
            Level.NOT_APPLICABLE} <= levels
    assert batch.scalar_share < 0.2


@pytest.mark.parametrize("options", [
    AssessOptions(predict=True),
    AssessOptions(warning_rule=WarningRule.PREDICTIVE, prediction_horizon=1.0)])
def test_batch_time_to_loss_equals_scalar(basin_region, options):
    """time_to_loss_s and the PREDICTIVE rule: the batch equals the scalar (the region files
    written before the prediction give NaN on both sides)."""
    batch, bad = _differences(basin_region, batch_inputs(400, seed=15), options)
    assert bad == []
    t = batch.time_to_loss_s
    if basin_region.folds is not None:
        assert np.isfinite(t).any() and np.isinf(t).any()
    if options.warning_rule is WarningRule.PREDICTIVE and basin_region.folds is not None:
        assert any("beyond the 1 s horizon" in s for s in batch.reason)


def test_batch_equals_scalar_without_basins(plain_region):
    _, bad = _differences(plain_region, batch_inputs(1000, seed=14))
    assert bad == []


@pytest.mark.parametrize("d, v, b, r, mu, sigma", [
    (math.nan, 20.0, 0.0, 0.0, 1.0, 0.0), (0.0, math.inf, 0.0, 0.0, 1.0, 0.0),
    (0.0, 20.0, math.nan, 0.0, 1.0, 0.0), (0.0, 20.0, 0.0, -math.inf, 1.0, 0.0),
    (0.0, 0.0, 0.0, 0.0, 1.0, 0.0), (0.0, -3.0, 0.0, 0.0, 1.0, 0.0),
    (3.5, 20.0, 0.0, 0.0, 1.0, 0.0), (0.0, 20.0, 1.6, 0.0, 1.0, 0.0),
    (0.0, 20.0, -math.pi / 2, 0.0, 1.0, 0.0), (0.0, 20.0, 0.0, 0.0, -0.1, 0.0),
    (0.0, 20.0, 0.0, 0.0, math.inf, 0.0), (0.0, 20.0, 0.0, 0.0, 1.0, -1.0),
    (0.0, 1.0, 0.0, 0.0, 1.0, 0.0), (0.35, 20.0, 0.0, 0.0, 1.0, 0.0),
    (0.0, 60.0, 0.0, 0.0, 0.1, 0.0), (0.025, 20.0, 0.0, 0.07, math.nan, 0.0),
    (0.025, 20.0, 0.0, 0.07, math.nan, 0.01), (0.02, 20.0, 0.01, 0.1, 0.8, 0.005),
    (0.035, 20.0, 0.0, 0.0, 1.0, 0.0), (-0.035, 20.0, 0.0, 0.0, 1.0, 0.0),
    (0.0, 20.0, 0.0, 0.0, 1.0, 0.0), (-0.02, 15.0, 0.003, -0.12, 0.5, 0.0),
])
def test_batch_equals_scalar_on_the_edge_cases(basin_region, d, v, b, r, mu, sigma):
    x = {k: np.array([val]) for k, val in zip(("steering_angle", "speed", "beta", "r", "mu",
                                                "sigma"), (d, v, b, r, mu, sigma))}
    _, bad = _differences(basin_region, x)
    assert bad == []


def test_batch_mu_none_is_the_preset_and_shapes_broadcast(basin_region):
    a = assess_batch(basin_region, [0.01, -0.02], 20.0, 0.0, [0.05, -0.1])
    for i, (d, r) in enumerate(((0.01, 0.05), (-0.02, -0.1))):
        ref = assess(basin_region, d, 20.0, 0.0, r)
        assert a.at(i).level is ref.level and a.steering_margin[i] == pytest.approx(
            ref.steering_margin, abs=1e-12)
    assert len(assess_batch(basin_region, [], [], [], [])) == 0


def _drive(region, n=3000, seed=5):
    """A series through every level with gaps (stale), a NaN (INVALID) and brief UNSTABLEs."""
    rng = np.random.default_rng(seed)
    dt = np.full(n, 0.01)
    dt[rng.choice(n, 6, replace=False)] = 0.7  # longer than stale_timeout
    t = np.cumsum(dt)
    d = 0.045 * np.sin(np.linspace(0, 12 * math.pi, n)) + rng.normal(0, 0.002, n)
    v = np.full(n, 20.0)
    r = d * v / 2.7 * 0.5  # at mu 0.6: STABLE, LOW_MARGIN and UNSTABLE (fold at 0.047 rad)
    b = rng.normal(0, 0.01, n)
    d[n // 3] = math.nan
    return StateSeries.from_arrays(t, d, v, b, r, np.full(n, 0.6), 0.0)


@pytest.mark.parametrize("delay", [0.0, 0.05])
def test_run_monitor_equals_feeding_state_by_state(basin_region, delay):
    s = _drive(basin_region)
    make = lambda: StabilityMonitor(basin_region, AssessOptions(), hold_time=0.3,
                                    stale_timeout=0.5, unstable_delay=delay)
    run = run_monitor(make(), s)
    mon = make()
    check = stale_checks(s.stamp, mon.stale_timeout)
    stale = []
    for i in range(len(s)):
        if check[i]:
            got = mon.check_stale(s.stamp[i - 1] + mon.stale_timeout)
            if got is not None:
                stale.append(s.stamp[i - 1] + mon.stale_timeout)
        ref = mon.update(s.stamp[i], s.stamp[i], s.steering_angle[i], s.longitudinal_speed[i],
                         s.sideslip_angle[i], s.yaw_rate[i], s.mu[i], 0.0)
        assert (int(run.level[i]), run.reason(i)) == (int(ref.level), ref.reason), i
    assert stale == run.stale_stamps.tolist() and len(stale) == 6
    held = sum(1 for x in run.suffix if "holding" in x)
    assert held > 0 and (Level.INVALID in run.level.tolist())
    if delay:
        assert any("reported after" in x for x in run.suffix)
