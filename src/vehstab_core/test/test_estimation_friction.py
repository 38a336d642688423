"""Combined slip and the friction state of the estimator (issue 15): known answers on data
simulated from the model."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vehstab_core.errors import ConfigError
from vehstab_core.estimation import (EstimatorSettings, FitMode, FrictionEstimator,
                                     FrictionStatus, SideslipEstimator, combined_coefficient,
                                     combined_slip_factor, estimator_settings, fit_tyre,
                                     run_estimator)
from vehstab_core.model.params import ModelParams, Road, Tyre, Vehicle
from vehstab_core.model.single_track import axle_forces, rhs, tyre_force

CAR = ModelParams(vehicle=Vehicle(1000.0, 1600.0, 1.3, 1.1),
                  tyre_front=Tyre(b=12.0, c=1.3, d=-4200.0, e=-0.8),
                  tyre_rear=Tyre(b=16.0, c=1.3, d=-5300.0, e=-0.8),
                  road=Road(mu=1.0, mu_ref=1.0))
FILTER = EstimatorSettings(sideslip_process_stddev=0.005, yaw_rate_process_stddev=0.05,
                           lateral_acceleration_stddev=0.3)


def _run(mu: float, amplitude: float, seconds: float = 25.0, speed: float = 20.0):
    """Sensor arrays of a run simulated at friction ``mu`` (the filter assumes the preset's
    1.0), noisy r and a_y; and the true beta."""
    truth = replace(CAR, road=Road(mu=mu, mu_ref=1.0))
    t = np.arange(0.0, seconds, 0.01)

    def steer(tt):
        return amplitude * (np.sin(2 * np.pi * 0.23 * tt) + 0.6 * np.sin(2 * np.pi * 0.61 * tt + 1))

    sol = solve_ivp(lambda tt, x: rhs(truth, x, steer(tt), speed), (0, t[-1]), [0.0, 0.0],
                    t_eval=t, rtol=1e-7, atol=1e-9, max_step=0.02)
    x, delta = sol.y.T, steer(t)
    ff, fr = axle_forces(truth, x, delta, speed)
    rng = np.random.default_rng(0)
    ay = (ff * np.cos(delta) + fr) / CAR.vehicle.mass + rng.normal(0.0, 0.3, t.size)
    r = x[:, 1] + rng.normal(0.0, 0.005, t.size)
    return (t, delta, np.full_like(t, speed), r, ay), x[:, 0]


def test_friction_converges_to_the_true_mu_on_a_run_that_reaches_the_front_peak():
    rows, beta = _run(mu=0.7, amplitude=0.095)  # both axles pass their peaks (a drift)
    trace = run_estimator(CAR, FILTER, *rows, estimator=FrictionEstimator(CAR, FILTER))
    reported = np.isfinite(trace.friction_coefficient)
    assert reported[-500:].all()
    assert all(trace.friction_status[i] is FrictionStatus.ESTIMATED
               for i in np.flatnonzero(reported))
    mu, sd = trace.friction_coefficient[-500:], trace.friction_coefficient_stddev[-500:]
    assert np.all(np.abs(mu - 0.7) < 0.03) and np.all(sd < 0.1)
    assert np.mean(np.abs(mu - 0.7) <= 3 * sd) > 0.9
    # knowing mu, beta is right again (the preset's mu alone gives a clearly worse beta)
    plain = run_estimator(CAR, FILTER, *rows)
    tail = slice(-1500, None)
    rms = lambda b: float(np.sqrt(np.mean((b[tail] - beta[tail]) ** 2)))  # noqa: E731
    assert rms(trace.sideslip_angle) < 0.5 * rms(plain.sideslip_angle)


def test_friction_is_unobservable_in_the_linear_range_and_beta_is_the_plain_filters():
    rows, _ = _run(mu=1.0, amplitude=0.03, seconds=10.0)  # the axles stay linear
    trace = run_estimator(CAR, FILTER, *rows, estimator=FrictionEstimator(CAR, FILTER))
    assert np.isnan(trace.friction_coefficient).all()
    assert np.isnan(trace.friction_coefficient_stddev).all()
    assert set(trace.friction_status) == {FrictionStatus.UNOBSERVABLE}
    plain = run_estimator(CAR, FILTER, *rows)
    assert set(plain.friction_status) == {FrictionStatus.NOT_ESTIMATED}
    assert np.allclose(trace.sideslip_angle, plain.sideslip_angle, rtol=0, atol=1e-12)


def test_combined_slip_coefficient_is_recovered_by_the_fit():
    rng = np.random.default_rng(3)
    alpha = rng.uniform(-0.2, 0.2, 4000)
    ax = rng.uniform(-8.0, 8.0, alpha.size)
    tyre = Tyre(b=14.0, c=1.3, d=-5000.0, e=0.3)
    force = combined_slip_factor(0.03, ax) * tyre_force(tyre, alpha) + rng.normal(0, 50, alpha.size)
    fitted, x = fit_tyre(alpha, force, FitMode.PRIORS, longitudinal_acceleration=ax)
    assert combined_coefficient(x, FitMode.PRIORS) == pytest.approx(0.03, abs=0.002)
    assert fitted.d == pytest.approx(-5000.0, rel=0.02)
    _, x0 = fit_tyre(alpha, force, FitMode.PRIORS)
    assert combined_coefficient(x0, FitMode.PRIORS) == 0.0


def test_combined_slip_factor_is_even_clamped_and_used_by_the_filter():
    assert combined_slip_factor(0.04, 5.0) == combined_slip_factor(0.04, -5.0) == \
        pytest.approx(0.8)
    assert combined_slip_factor(0.05, 30.0) == 0.5
    assert np.allclose(combined_slip_factor(0.04, np.array([-5.0, 0.0, 5.0])), [0.8, 1.0, 0.8])
    # braking at 5 m/s^2 with c = 0.04 weakens both axles by 0.8: the filter must read a larger
    # slip from the same a_y than without combined slip
    on = replace(FILTER, front_combined_slip=0.04, rear_combined_slip=0.04)
    est_on, est_off = SideslipEstimator(CAR, on), SideslipEstimator(CAR, FILTER)
    for k in range(200):
        row = (0.01 * k, 0.03, 20.0, 0.15, 3.0)
        b_on = est_on.step(*row, longitudinal_acceleration=-5.0).sideslip_angle
        b_off = est_off.step(*row, longitudinal_acceleration=-5.0).sideslip_angle
    assert abs(b_on) > 1.1 * abs(b_off) and math.isfinite(b_on)


def test_the_estimate_reports_the_longitudinal_acceleration_it_used():
    # measured a_x is used as given; without it, dV_x/dt low-passed (tau = dt: gain 1, so the
    # finite difference itself); NaN where no prediction ran (reset, low speed, hold)
    for est in (SideslipEstimator(CAR, FILTER), FrictionEstimator(CAR, FILTER)):
        assert math.isnan(est.step(0.0, 0.02, 20.0, 0.1, 2.0, -3.0).longitudinal_acceleration)
        assert est.step(0.01, 0.02, 20.0, 0.1, 2.0, -3.0).longitudinal_acceleration == -3.0
        assert math.isnan(est.step(0.02, math.nan, 20.0, 0.1, 2.0,
                                   -3.0).longitudinal_acceleration)  # hold
    est = SideslipEstimator(CAR, replace(FILTER, longitudinal_acceleration_time_constant=0.01))
    est.step(0.0, 0.02, 20.0, 0.1, 2.0)
    e = est.step(0.01, 0.02, 19.97, 0.1, 2.0)  # braking at 3 m/s^2
    assert e.longitudinal_acceleration == pytest.approx(-3.0)
    assert math.isnan(est.step(0.02, 0.02, 1.0, 0.1, 2.0).longitudinal_acceleration)  # slow


def test_combined_slip_settings_accept_zero_and_refuse_negative():
    assert estimator_settings({"estimator": {"rear_combined_slip": 0.0}}).rear_combined_slip == 0
    with pytest.raises(ConfigError, match="non-negative"):
        estimator_settings({"estimator": {"rear_combined_slip": -0.01}})
    with pytest.raises(ConfigError, match="positive"):
        estimator_settings({"estimator": {"max_step": 0.0}})
