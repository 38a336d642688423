"""Time to loss of control: the bottleneck formula on the 1-D normal form, the fold's normal-form
coefficients against finite differences of the model, and the prediction against simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from vehstab_core.analysis.fold_normal_form import (bottleneck_time, fold_exit_time,
                                                    fold_normal_form)
from vehstab_core.model.escape import time_to_sideslip_bound
from vehstab_core.errors import ConfigError
from vehstab_core.model.loss import LOSS_OF_CONTROL_SIDESLIP_ANGLE
from vehstab_core.model.params import model_hash, parse_model_section
from vehstab_core.model.planar import PlanarField
from vehstab_core.model.reduction import reduced_jet_scalar, state_from_alpha_r_scalar
from vehstab_core.model.roots import reference_equilibria
from vehstab_core.model.single_track import rhs
from vehstab_core.precompute.prediction import escape_table
from vehstab_core.precompute.region import precompute_region
from vehstab_core.region.assess import AssessOptions, Level, WarningRule, assess
from vehstab_core.region.prediction import EscapeTable, fold_time_to_loss
from vehstab_core.region.table import Region, RegionGrid, load_region, region_from_computation


@pytest.mark.parametrize("a, b, eps, x0", [(2.0, 3.0, 0.01, 0.0), (-1.5, -4.0, 0.02, 0.05),
                                           (1.0, 1.0, 0.001, -0.03)])
def test_bottleneck_time_on_the_normal_form(a, b, eps, x0):
    """x' = a eps + b x^2 integrated to |x| = 1e3 takes the formula's time minus its 1/(b x) tail."""
    far = math.copysign(1e3, b)
    hit = lambda t, x: x[0] - far
    hit.terminal = True
    sol = solve_ivp(lambda t, x: [a * eps + b * x[0] ** 2], (0, 1e3), [x0], events=hit,
                    rtol=1e-11, atol=1e-12)
    t_num = sol.t_events[0][0]
    tail = 1.0 / (abs(b) * 1e3)
    assert bottleneck_time(a, b, eps, x0) - tail == pytest.approx(t_num, rel=1e-4)
    if x0 == 0.0:  # sitting where the equilibrium vanished: half the whole passage
        assert bottleneck_time(a, b, eps, 0.0) == pytest.approx(0.5 * math.pi / math.sqrt(a * b * eps))
    assert math.isnan(bottleneck_time(a, b, -eps, x0))  # before the fold: no bottleneck


# time_to_loss_s is off by default under the STATIC rule (its cost); these tests ask for it.
PREDICT = AssessOptions(predict=True)

def _fold(params, speed, delta_guess):
    """(alpha_r, delta) of the fold near delta_guess at V_eff = speed (h = h_a = 0)."""
    roots, _ = reference_equilibria(params, delta_guess, speed, 0.3)
    pair = min(zip(roots[:-1], roots[1:]), key=lambda p: p[1] - p[0])
    sol = fsolve(lambda z: [reduced_jet_scalar(params, z[0], z[1], speed).h / 1e3,
                            reduced_jet_scalar(params, z[0], z[1], speed).h_a / 1e3],
                 [0.5 * (pair[0] + pair[1]), delta_guess], xtol=1e-13)
    return float(sol[0]), float(sol[1])


@pytest.fixture(scope="module")
def fold_20(default_params):
    p = default_params.with_mu(default_params.road.mu_ref)
    alpha, delta = _fold(p, 20.0, 0.0300)
    return p, alpha, delta, fold_normal_form(p, alpha, delta, 20.0)


def test_fold_coefficients_against_finite_differences(fold_20):
    p, alpha, delta, nf = fold_20
    x = np.array(state_from_alpha_r_scalar(p, alpha, 20.0))
    f = lambda y, d=delta: rhs(p, y, d, 20.0)
    v, w = np.array(nf.v), np.array(nf.w)
    assert np.allclose(f(x), 0.0, atol=1e-9)
    h = 1e-6
    jv = (f(x + h * v) - f(x - h * v)) / (2 * h)
    assert np.linalg.norm(jv) < 1e-5 * np.linalg.norm(v)  # v spans the kernel
    assert float(w @ v) == pytest.approx(1.0)
    a_fd = float(w @ (f(x, delta + h) - f(x, delta - h))) / (2 * h)
    hb = 1e-4
    b_fd = 0.5 * float(w @ (f(x + hb * v) + f(x - hb * v) - 2 * f(x))) / hb ** 2
    assert nf.a == pytest.approx(a_fd, rel=1e-6)
    assert nf.b == pytest.approx(b_fd, rel=1e-4)
    assert nf.a * nf.b > 0 or nf.a * nf.b < 0  # a non-degenerate fold


@pytest.mark.parametrize("eps, offset", [(0.001, 0.0), (0.002, -0.003)])
def test_prediction_against_simulation_past_the_fold(fold_20, eps, offset):
    """Past the fold at 20 m/s (mu_ref), from near the vanished equilibrium: within the
    issue's 15 % (observed 11 % at eps = 1 mrad from the fold state itself)."""
    p, alpha, delta, nf = fold_20
    bound = LOSS_OF_CONTROL_SIDESLIP_ANGLE
    row = [nf.sideslip_angle, nf.yaw_rate, nf.a, nf.b, *nf.v, *nf.w,
           fold_exit_time(p, nf, delta, 20.0, bound)]
    side = math.copysign(1.0, nf.a * nf.b)  # the side without equilibria
    d = delta + side * eps
    beta, r = nf.sideslip_angle + offset * nf.v[0], nf.yaw_rate + offset * nf.v[1]
    pred = fold_time_to_loss(row, d - delta, beta, r, p.vehicle.wheelbase / 20.0)
    sim = time_to_sideslip_bound(PlanarField(p, d, 20.0), beta, r, bound, 30.0, 0.001)
    assert pred is not None and math.isfinite(sim), (row, d - delta)
    assert pred == pytest.approx(sim, rel=0.15)
    # before the fold the normal form does not apply
    assert fold_time_to_loss(row, -side * eps, beta, r, p.vehicle.wheelbase / 20.0) is None


def test_escape_integrator_step_against_adaptive_reference(fold_20):
    """The online RK4 step (0.01 s) against scipy's adaptive solver, well past the fold."""
    p, _, delta, nf = fold_20
    field = PlanarField(p, delta + 0.02, 20.0)
    bound = LOSS_OF_CONTROL_SIDESLIP_ANGLE
    hit = lambda t, x: abs(x[0]) - bound
    hit.terminal = True
    sol = solve_ivp(lambda t, x: list(field(x[0], x[1])), (0, 30), [0.0, 0.0], events=hit,
                    rtol=1e-10, atol=1e-12)
    assert time_to_sideslip_bound(field, 0.0, 0.0, bound, 30.0, 0.01) == pytest.approx(
        sol.t_events[0][0], rel=0.003)


# --- through the online path, on a tiny region (no basins: ~5 s of CPU) -----------------------

@pytest.fixture(scope="module")
def tiny_region(default_params):
    grid = RegionGrid(rows=13, columns=9, basins=False, band_speeds=4, curve_step=0.02)
    return region_from_computation(precompute_region(default_params, grid, workers=1))


def _past_fold_case(region, v, mu, eps):
    dc = assess(region, 0.005, v, 0.0, 0.0, mu).critical_steering_angle_left
    eq = assess(region, dc - 0.001, v, 0.0, 0.0, mu)
    return dc + eps, eq.equilibrium_sideslip_angle, eq.equilibrium_yaw_rate


@pytest.mark.parametrize("v, mu, eps", [(20.0, 0.3, 0.002), (27.0, 0.8, 0.004)])
def test_assess_time_to_loss_against_simulation(tiny_region, v, mu, eps):
    """Off-node inputs just past the fold, state at the last equilibrium before it."""
    d, b, r = _past_fold_case(tiny_region, v, mu, eps)
    a = assess(tiny_region, d, v, b, r, mu, options=PREDICT)
    sim = time_to_sideslip_bound(PlanarField(tiny_region.params, d, v, mu), b, r,
                                 tiny_region.loss_bound, 30.0, 0.001)
    assert a.level is Level.UNSTABLE
    assert 0.2 < sim < 5.0
    assert a.time_to_loss_s == pytest.approx(sim, rel=0.15)


def test_region_without_prediction_data_gives_nan(tiny_region, tmp_path):
    arrays = {k: v for k, v in tiny_region.arrays.items() if k != "vpiece_fold"}
    old = Region(tiny_region.header, arrays)
    old.save(tmp_path / "old.vsr")
    old = load_region(tmp_path / "old.vsr")
    d, b, r = _past_fold_case(tiny_region, 20.0, 0.3, 0.002)
    a_old = assess(old, d, 20.0, b, r, 0.3, options=PREDICT)
    a_new = assess(tiny_region, d, 20.0, b, r, 0.3, options=PREDICT)
    assert math.isnan(a_old.time_to_loss_s) and math.isfinite(a_new.time_to_loss_s)
    assert a_old.level is a_new.level  # the static rule does not depend on the prediction


def test_predictive_rule(tiny_region):
    """UNSTABLE only when the loss is predicted within the horizon; STATIC stays as it was."""
    d, b, r = _past_fold_case(tiny_region, 20.0, 0.3, 0.002)
    t = assess(tiny_region, d, 20.0, b, r, 0.3, options=PREDICT).time_to_loss_s
    near = AssessOptions(warning_rule=WarningRule.PREDICTIVE, prediction_horizon=t + 0.1)
    far = AssessOptions(warning_rule=WarningRule.PREDICTIVE, prediction_horizon=t - 0.1)
    assert assess(tiny_region, d, 20.0, b, r, 0.3, options=near).level is Level.UNSTABLE
    late = assess(tiny_region, d, 20.0, b, r, 0.3, options=far)
    assert late.level is Level.LOW_MARGIN and "beyond the" in late.reason
    assert assess(tiny_region, d, 20.0, b, r, 0.3).level is Level.UNSTABLE


def test_loss_bound_is_a_preset_key(default_params):
    """model.region.loss_of_control_sideslip_angle: default 0.3 (hash unchanged), another value
    changes the hash, reaches the region header and shortens the predicted time."""
    section = default_params.to_dict()
    assert model_hash(parse_model_section(section)) == model_hash(default_params)
    section["region"] = {"loss_of_control_sideslip_angle": 0.15}
    tight = parse_model_section(section)
    assert tight.region.loss_of_control_sideslip_angle == 0.15
    assert model_hash(tight) != model_hash(default_params)
    for bad in (0.0, -0.1, 2.0):
        section["region"] = {"loss_of_control_sideslip_angle": bad}
        with pytest.raises(ConfigError, match="loss_of_control_sideslip_angle"):
            parse_model_section(section)
    grid = RegionGrid(speed_min=15.0, speed_max=30.0, rows=5, columns=5, basins=False,
                      band_speeds=4, curve_step=0.02)
    region = region_from_computation(precompute_region(tight, grid, workers=1))
    assert region.header["loss_of_control_sideslip_angle"] == 0.15 and region.loss_bound == 0.15
    wide = region_from_computation(precompute_region(default_params, grid, workers=1))
    d, b, r = _past_fold_case(wide, 20.0, 0.3, 0.002)
    t_wide = assess(wide, d, 20.0, b, r, 0.3, options=PREDICT).time_to_loss_s
    t_tight = assess(region, d, 20.0, b, r, 0.3, options=PREDICT).time_to_loss_s
    assert 0.0 < t_tight < t_wide < math.inf


def test_escape_table_against_simulation(default_params):
    """The escape table (the lookup that replaces the online integration where its 16 nodes
    agree) against the model integrated at 1 ms, at off-node inputs and states past the Hopf
    point (no stable equilibrium, 20-24 m/s, delta 0.06-0.11 rad, mu = mu_ref)."""
    bound = LOSS_OF_CONTROL_SIDESLIP_ANGLE
    table = EscapeTable(escape_table(default_params, 0.12, 0.01, 3, 18.0, 26.0, bound))
    rng = np.random.default_rng(5)
    L = default_params.vehicle.wheelbase
    errors, answered = [], 0
    for _ in range(24):
        d, v = rng.uniform(0.06, 0.11), rng.uniform(20.0, 24.0)
        b, r = rng.normal(0.0, 0.04), rng.normal(0.0, 0.1)
        t = table.at(d, v, b, L * r / v)
        assert t == table.at(-d, v, -b, -L * r / v)  # odd symmetry
        if t is None or not math.isfinite(t):
            continue
        answered += 1
        sim = time_to_sideslip_bound(PlanarField(default_params, d, v), b, r, bound, 12.0,
                                     0.001)
        if 0.2 <= sim <= 5.0:
            errors.append(abs(t - sim) / sim)
    assert answered >= 18 and len(errors) >= 12
    assert np.median(errors) < 0.15 and np.percentile(errors, 90) < 0.3
    assert table.at(0.2, 22.0, 0.0, 0.0) is None  # outside its steering range
