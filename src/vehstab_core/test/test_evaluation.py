"""Ground truth, warning hysteresis and metrics of the early-warning evaluation (hand cases)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehstab_core.region.assess import AssessOptions, Level, assess
from vehstab_core.sim.evaluation import (LOSS_OF_CONTROL_SIDESLIP_ANGLE, AssessmentTrace,
                                     assess_trace, episode_onsets, false_alarm_count, ground_truth,
                                     hold_warning, lead_times, loss_of_control_time,
                                     peak_slip_angle, terminal_understeer_time, trace_levels)
from vehstab_core.model.single_track import tyre_jet
from vehstab_core.precompute.region import precompute_region
from vehstab_core.region.table import RegionGrid, region_from_computation


def test_definitions_are_the_documented_ones():
    assert LOSS_OF_CONTROL_SIDESLIP_ANGLE == 0.3


def test_loss_of_control_by_hand():
    t = np.arange(6.0)
    beta = np.array([[0.0, 0.0, 0.0],
                     [0.1, -0.1, 0.3],
                     [0.29, -0.2, 0.3],
                     [0.31, -0.30001, 0.3],
                     [0.5, -0.6, 0.2],
                     [0.7, -0.6, 0.1]])
    got = loss_of_control_time(t, beta)
    assert got[0] == 3.0 and got[1] == 3.0
    assert math.isnan(got[2])  # exactly at the bound is not beyond it
    assert loss_of_control_time(t, beta[:, 0], bound=0.4) == 4.0


def test_peak_slip_angle_is_the_force_maximum(default_params):
    for tyre in (default_params.tyre_front, default_params.tyre_rear):
        a = peak_slip_angle(tyre)
        assert abs(float(tyre_jet(tyre, a, 1)[1])) < 1e-6 * abs(tyre.d)
        dense = np.linspace(0, 0.5, 200001)
        force = np.abs(tyre_jet(tyre, dense, 0)[0])
        assert a == pytest.approx(dense[np.argmax(force)], abs=5e-6)


def _constant(t, value):
    return np.full(t.shape, value, dtype=float)


def test_terminal_understeer_by_hand(default_params):
    p = default_params
    t = np.arange(0, 2.0, 0.01)
    v = _constant(t, 20.0)
    beta = np.zeros_like(t)
    # delta 0.15 with beta = r = 0: alpha_f = -0.15, past the front peak (0.0953 rad), so the
    # axle is saturated although its utilisation is 0.93; intended yaw rate 20 * 0.15 / 2.72
    # = 1.10 rad/s, and r = 0.3 is below half of it.
    delta = np.where((t >= 0.5) & (t < 1.2), 0.15, 0.0)  # 0.7 s of plough
    r = np.where(delta > 0, 0.3, 0.0)
    assert terminal_understeer_time(t, p, beta, r, delta, v) == pytest.approx(0.5)
    # too short (0.4 s < 0.5 s)
    short = np.where((t >= 0.5) & (t < 0.9), 0.15, 0.0)
    assert math.isnan(terminal_understeer_time(t, p, beta, np.where(short > 0, 0.3, 0), short, v))
    # yaw rate not far below the intended one: 0.6 > 0.55
    assert math.isnan(terminal_understeer_time(t, p, beta, np.where(delta > 0, 0.6, 0), delta, v))
    # front not saturated: delta 0.05 (utilisation 0.79, slip below the peak)
    small = np.where(delta > 0, 0.05, 0.0)
    assert math.isnan(terminal_understeer_time(t, p, beta, np.where(small > 0, 0.1, 0), small, v))
    # at 98 % utilisation below the peak: alpha_f = -0.08 (0.984 < 1 at the peak), r = 0
    near = np.where(delta > 0, 0.08, 0.0)
    assert terminal_understeer_time(t, p, beta, np.zeros_like(t), near, v) == pytest.approx(0.5)
    # and just below 98 % (alpha_f = -0.075) it is not saturated
    below = np.where(delta > 0, 0.075, 0.0)
    assert math.isnan(terminal_understeer_time(t, p, beta, np.zeros_like(t), below, v))
    # only before the loss of control
    assert math.isnan(terminal_understeer_time(t, p, beta, r, delta, v, before=0.4))
    assert terminal_understeer_time(t, p, beta, r, delta, v, before=0.6) == pytest.approx(0.5)


def test_hold_warning_by_hand():
    t = np.arange(12) * 0.1  # hold 0.3 s = 3 steps
    raw = np.array([1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 0, 0], bool)
    want = np.array([1, 1, 1, 1, 0, 1, 1, 1, 1, 1, 1, 0], bool)
    np.testing.assert_array_equal(hold_warning(raw, t, 0.3), want)
    np.testing.assert_array_equal(hold_warning(raw, t, 0.0), raw)
    batch = np.stack([raw, ~raw], axis=1)
    np.testing.assert_array_equal(hold_warning(batch, t, 0.3)[:, 0], want)


def test_hold_warning_matches_the_stability_monitor_rule():
    # StabilityMonitor: a less severe level is reported once it has held for hold_time.
    rng = np.random.default_rng(3)
    t = np.arange(2000) * 0.01
    raw = rng.random(2000) < 0.05
    reported, since, out = False, None, []
    for k in range(2000):
        if raw[k]:
            reported, since = True, None
        elif reported:
            since = t[k] if since is None else since
            if round((t[k] - since) / 0.01) >= 30:
                reported, since = False, None
        out.append(reported)
    np.testing.assert_array_equal(hold_warning(raw, t, 0.3), np.array(out))


def test_episodes_leads_and_false_alarms_by_hand():
    t = np.arange(10.0)
    warn = np.array([[0, 0, 0], [1, 0, 1], [1, 0, 0], [0, 0, 0], [1, 0, 0],
                     [1, 0, 1], [1, 1, 1], [0, 1, 1], [0, 1, 0], [0, 0, 0]], bool)
    np.testing.assert_array_equal(episode_onsets(warn)[:, 0],
                                  [0, 1, 0, 0, 1, 0, 0, 0, 0, 0])
    # events: column 0 at t = 6 (episode from 4: lead 2), column 1 at t = 5 (not warning:
    # missed, the warning at 6 is late), column 2 at 7 (episode from 5: lead 2)
    lt = lead_times(warn, t, np.array([6.0, 5.0, 7.0]))
    assert lt[0] == 2.0 and math.isnan(lt[1]) and lt[2] == 2.0
    assert math.isnan(lead_times(warn, t, np.array([np.nan, 6.0, 3.0]))[0])
    assert lead_times(warn, t, np.array([np.nan, 6.0, 3.0]))[1] == 0.0  # onset at the event
    assert false_alarm_count(warn) == 5
    eligible = np.zeros_like(warn)
    eligible[:4] = True
    assert false_alarm_count(warn, eligible) == 2


def test_long_false_warnings_count_per_started_interval():
    t = np.arange(0, 60.0, 0.5)
    w = np.zeros(t.size, bool)
    w[2:4] = True  # 1 s: one alarm
    w[10:10 + 21] = True  # 10.5 s: two alarms
    w[40:40 + 20] = True  # exactly 10 s: one alarm
    w[70:] = True  # 25 s to the end: three alarms
    assert false_alarm_count(w) == 4
    assert false_alarm_count(w, time=t, rearm=10.0) == 1 + 2 + 1 + 3
    # eligibility cuts the counted length; an episode starting ineligible is not counted
    el = t < 45.0
    assert false_alarm_count(w, el, time=t, rearm=10.0) == 1 + 2 + 1 + 1
    assert false_alarm_count(np.stack([w, w], 1), time=t, rearm=10.0) == 14


def _trace(level, sm, vm, bd, ib, sub, eq, basins=True, ref=0.04, depth=0.06):
    a = lambda x, dt=float: np.array(x, dtype=dt)
    n = len(level)
    return AssessmentTrace(a(level, np.int8), a(sm), a(vm), a(bd), a(ib, bool), a(sub, bool),
                           a(eq, bool), basins, np.full(n, ref), np.full(n, depth))


def test_trace_levels_decision_by_hand():
    o = AssessOptions()
    tr = _trace(level=[0, 1, 3, 3, 2, 6, 4, 1],
                sm=[0.01, 0.003, -0.01, 0.01, 0.02, np.nan, np.nan, 0.01],
                vm=[5.0, 5.0, np.nan, 5.0, 5.0, np.nan, np.nan, 0.5],
                bd=[0.05, 0.05, np.nan, -0.01, 0.05, np.nan, np.nan, 0.05],
                ib=[1, 1, 0, 0, 1, 0, 0, 1], sub=[0, 0, 0, 0, 1, 0, 0, 0],
                eq=[1, 1, 0, 1, 1, 0, 0, 1])
    np.testing.assert_array_equal(trace_levels(tr, o), [0, 1, 3, 3, 2, 6, 4, 1])
    # thresholds at zero: the low-margin sample becomes STABLE, the rest keep their causes
    zero = AssessOptions(steering_margin_fraction=0.0, speed_margin_threshold=0.0,
                         basin_depth_fraction=0.0)
    np.testing.assert_array_equal(trace_levels(tr, zero), [0, 0, 3, 3, 2, 6, 4, 0])
    # a stricter steering threshold makes the first sample LOW_MARGIN
    strict = AssessOptions(steering_margin_fraction=0.5)
    assert trace_levels(tr, strict)[0] == Level.LOW_MARGIN


@pytest.fixture(scope="module")
def quick_region(default_params):
    # a coarse band too: the test compares two readings of the same region, not its accuracy
    grid = RegionGrid(rows=31, columns=16, basins=False, band_speeds=8)
    return region_from_computation(precompute_region(default_params, grid, workers=1), "vehicle")


def test_trace_levels_agree_with_assess(quick_region):
    rng = np.random.default_rng(7)
    n = 400
    d = rng.uniform(-0.06, 0.06, n)
    v = rng.uniform(8, 42, n)
    b = rng.normal(0, 0.03, n)
    r = v * d / 2.72 * rng.uniform(0.3, 1.2, n)
    mu = rng.choice([0.3, 0.6], n)
    tr = assess_trace(quick_region, d, v, b, r, mu)
    design = AssessOptions()
    np.testing.assert_array_equal(trace_levels(tr, design), tr.level)
    assert len(set(tr.level.tolist())) >= 3  # the sample covers several levels
    for scale in (0.0, 0.5, 3.0):
        o = AssessOptions(steering_margin_fraction=0.1 * scale,
                          speed_margin_threshold=1.0 * scale,
                          basin_depth_fraction=0.5 * scale)
        direct = [int(assess(quick_region, d[i], v[i], b[i], r[i], mu[i], 0.0, o).level)
                  for i in range(n)]
        np.testing.assert_array_equal(trace_levels(tr, o), direct)


def test_ground_truth_classes_are_disjoint(default_params):
    t = np.arange(0, 12.0, 0.01)
    v = np.full_like(t, 20.0)
    delta = np.where(t >= 1.0, 0.15, 0.0)
    r = np.where(t >= 1.0, 0.3, 0.0)
    # plough from t = 1 s; spin (|beta| > 0.3) at t = 5 s in column 0 (< 5 s later: the plough
    # was the start of the spin), at t = 7 s in column 1 (6 s later: both events), none in 2
    beta = np.zeros((t.size, 3))
    beta[t >= 5.0, 0] = -0.35
    beta[t >= 7.0, 1] = -0.35
    b = beta
    loss, under = ground_truth(t, default_params, b, r[:, None], delta[:, None], v[:, None])
    assert loss[0] == pytest.approx(5.0) and loss[1] == pytest.approx(7.0) and math.isnan(loss[2])
    assert math.isnan(under[0])
    assert under[1] == pytest.approx(1.0) and under[2] == pytest.approx(1.0)
