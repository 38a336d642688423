"""The early-warning sweep on concatenated runs: equal to the per-run definitions and to the
StabilityMonitor, the Poisson interval and the operating-point interpolation (known answers)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from vehstab_core.errors import InputError
from vehstab_core.region.assess import Level, StabilityMonitor
from vehstab_core.region.series import StateSeries, run_monitor
from vehstab_core.sim.evaluation import (RunLayout, false_alarm_count, false_alarm_count_runs,
                                         hold_warning, hold_warning_runs, lead_at_rate,
                                         lead_times, lead_times_runs, on_delay_runs,
                                         poisson_rate_interval)

DT = 1.0 / 64.0  # binary-exact stamps: the monitor's time comparisons are then exact too


def _tiny_suite(rng, runs: int = 7):
    """Random raw warnings of a few runs of different lengths (one empty), end to end."""
    lengths = [int(x) for x in rng.integers(40, 400, runs)] + [0]
    raw = [rng.random(n) < rng.uniform(0.02, 0.3) for n in lengths]
    for r in raw:  # runs of warning, not only isolated samples
        if r.size:
            r |= np.roll(r, 1) | np.roll(r, 2)
    starts = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    return raw, RunLayout(starts, DT)


def test_hold_and_on_delay_equal_the_stability_monitor():
    rng = np.random.default_rng(3)
    raw, layout = _tiny_suite(rng)
    flat = np.concatenate(raw)
    hold, delay = 20 * DT, 6 * DT
    got = hold_warning_runs(on_delay_runs(flat, layout, delay), layout, hold)
    for j, r in enumerate(raw):
        if not r.size:
            continue
        t = np.arange(r.size) * DT
        # the warning as the monitor's two levels: UNSTABLE, else LOW_MARGIN (the level the
        # on-delay reports while it waits, so the hysteresis sees one "off" level)
        lv = np.where(r, int(Level.UNSTABLE), int(Level.LOW_MARGIN)).astype(np.int8)
        mon = StabilityMonitor(region=None, hold_time=hold, stale_timeout=1e9,
                               unstable_delay=delay)
        z = np.zeros(r.size)
        out = run_monitor(mon, StateSeries.from_arrays(t, z, z + 20, z, z),
                          SimpleNamespace(level=lv))
        a, b = layout.starts[j], layout.starts[j + 1]
        np.testing.assert_array_equal(got[a:b], out.level == int(Level.UNSTABLE))
        np.testing.assert_array_equal(hold_warning_runs(r, RunLayout(np.array([0, r.size]), DT),
                                                        hold), hold_warning(r, t, hold))


def test_leads_and_false_alarms_equal_the_per_run_definitions():
    rng = np.random.default_rng(5)
    raw, layout = _tiny_suite(rng)
    flat = hold_warning_runs(np.concatenate(raw), layout, 10 * DT)
    eligible = rng.random(flat.size) < 0.8
    events = np.array([int(rng.integers(0, max(b - a, 1))) + a if b > a and rng.random() < 0.8
                       else -1 for a, b in zip(layout.starts[:-1], layout.starts[1:])])
    leads = lead_times_runs(flat, layout, events)
    total = 0
    for j in range(layout.runs):
        a, b = layout.starts[j], layout.starts[j + 1]
        if b == a:
            assert math.isnan(leads[j])
            continue
        t = np.arange(b - a) * DT
        ev = np.nan if events[j] < 0 else (events[j] - a) * DT
        want = lead_times(flat[a:b], t, ev)
        assert (math.isnan(want) and math.isnan(leads[j])) or leads[j] == pytest.approx(want)
        total += false_alarm_count(flat[a:b], eligible[a:b], t, 40 * DT)
    assert false_alarm_count_runs(flat, eligible, layout, 40 * DT) == total
    assert total > 0 and np.isfinite(leads).any()


def test_a_warning_does_not_reach_across_runs():
    layout = RunLayout(np.array([0, 3, 6]), 0.1)
    w = np.array([0, 0, 1, 0, 0, 0], bool)
    np.testing.assert_array_equal(hold_warning_runs(w, layout, 0.5), [0, 0, 1, 0, 0, 0])
    # an episode on at a run's first sample starts there, not in the previous run
    w2 = np.array([0, 1, 1, 1, 1, 0], bool)
    assert lead_times_runs(w2, layout, np.array([2, 4]))[1] == pytest.approx(0.1)
    assert false_alarm_count_runs(w2, np.ones(6, bool), layout, 10.0) == 2


def test_poisson_interval_known_answers():
    # 2 alarms in 2 h: 0.12-3.6 per hour (the figure); 0 in 1 h: 0-3.69 (-ln 0.025)
    lo, hi = poisson_rate_interval(2, 2.0)
    assert (lo, hi) == (pytest.approx(0.12110, abs=1e-4), pytest.approx(3.61234, abs=1e-4))
    assert poisson_rate_interval(0, 1.0) == (0.0, pytest.approx(-math.log(0.025), rel=1e-9))
    lo, hi = poisson_rate_interval(10, 20.0)
    assert lo == pytest.approx(4.7954 / 20, rel=1e-4) and hi == pytest.approx(18.3904 / 20,
                                                                              rel=1e-4)
    with pytest.raises(InputError):
        poisson_rate_interval(-1, 1.0)
    with pytest.raises(InputError):
        poisson_rate_interval(1, 0.0)


def test_lead_at_rate_interpolates_between_measured_points_only():
    rates = [0.5, 2.0, 5.0, 20.0]
    leads = [0.8, 1.1, 1.4, 2.0]
    lead, lo, hi = lead_at_rate(rates, leads, 3.0)
    assert (lo, hi) == (1, 2) and lead == pytest.approx(1.1 + (3 - 2) / 3 * 0.3)
    assert lead_at_rate(rates, leads, 5.0) == (pytest.approx(1.4), 2, 2)
    assert math.isnan(lead_at_rate(rates, leads, 0.2)[0])  # below every measured point
    assert math.isnan(lead_at_rate(rates, leads, 50.0)[0])  # above every measured point
    # a point below the target with a longer lead than its neighbour is the one taken
    lead, lo, hi = lead_at_rate([0.5, 0.9, 2.0], [1.2, 0.7, 1.6], 1.0)
    assert lo == 0 and hi == 2 and lead == pytest.approx(1.2 + 0.5 / 1.5 * 0.4)
    # nothing detected below the target: the bracket stands, the lead is unknown
    lead, lo, hi = lead_at_rate([0.0, 0.4, 2.0], [math.nan, math.nan, 1.0], 1.0)
    assert math.isnan(lead) and (lo, hi) == (1, 2)
