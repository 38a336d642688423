"""Basins of attraction against brute-force forward simulation, and the BasinShape queries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehstab_core.phaseplane.basins import BasinOptions, basin_boundary, compute_basin, compute_basins
from vehstab_core.region.basin_shapes import BasinShape, StarShape
from vehstab_core.phaseplane.cycles import cycle_end, hopf_point
from vehstab_core.analysis.equilibria import find_equilibria
from vehstab_core.model.single_track import effective_speed
from vehstab_core.phaseplane.trajectories import Fate, IntegrationOptions, integrate_states

# (preset, delta [rad], V_x [m/s], mu, beta box [rad], r box [rad/s], edge margin [rad], t_max [s])
# Boxes are chosen so that inside and outside are each >= 20 % of the samples; the margin is the
# distance (scaled metric, beta and psi = L r / V_x) from the stored shape's edge within which
# samples are excluded from the comparison. The as-printed box stops at beta = 0.2 rad: beyond it
# the basin has thin spiral arms around an unstable focus (beta ~ 0.33), which no union of star
# polygons holds; the stored shape leaves them out (an inner approximation), measured in
# test_shape_is_conservative_where_not_star_shaped.
BRUTE_FORCE_CASES = [
    pytest.param("default_params", 0.0, 20.0, 0.3, (-0.6, 0.6), (-1.0, 1.0), 0.002, 100.0,
                 id="straight-20ms"),
    pytest.param("default_params", 0.0300, 20.0, 0.3, (-0.6, 0.1), (-0.8, 0.3), 0.001, 100.0,
                 id="near-fold-20ms"),
    pytest.param("default_params", 0.123, 20.0, 0.3, (-0.066, -0.02), (0.07, 0.18), 0.0002,
                 300.0, id="subcritical-band-20ms"),
    pytest.param("default_params", 0.2, 20.0, 0.9, (-0.6, 0.3), (-2.0, 1.0), 0.003, 100.0,
                 id="dry-road-20ms"),
    pytest.param("default_params", 0.1, 5.0, 0.3, (-0.6, 0.6), (-2.0, 2.0), 0.003, 100.0,
                 id="slow-5ms"),
    pytest.param("printed_params", 0.05, 20.0, 0.3, (-0.6, 0.2), (-1.0, 1.0), 0.003, 100.0,
                 id="as-printed-20ms"),
]


_SIMULATED: dict[tuple, object] = {}


def _simulated(params, x: np.ndarray, delta: float, speed: float, mu: float, t_max: float):
    """Forward simulation of the states ``x``, once per module and arguments: the negative
    control below judges another shape against the near-fold case's very truth."""
    key = (id(params), x.tobytes(), delta, speed, mu, t_max)
    if key not in _SIMULATED:
        _SIMULATED[key] = integrate_states(params, x, delta, speed, mu,
                                           IntegrationOptions(t_max=t_max))
    return _SIMULATED[key]


def _distance_to_polylines(z: np.ndarray, curves) -> np.ndarray:
    """Exact distance of points z (N, 2) to a set of polylines."""
    best = np.full(z.shape[0], np.inf)
    for c in curves:
        a, b = c[:-1], c[1:]
        e = b - a
        l2 = np.maximum(np.sum(e * e, axis=1), 1e-300)
        for i0 in range(0, z.shape[0], 500):
            p = z[i0:i0 + 500, None, :]
            t = np.clip(np.sum((p - a) * e, axis=-1) / l2, 0.0, 1.0)
            d = np.hypot(*(p - a - t[..., None] * e).transpose(2, 0, 1))
            best[i0:i0 + 500] = np.minimum(best[i0:i0 + 500], d.min(axis=1))
    return best


@pytest.mark.parametrize("preset, delta, speed, mu, bbox, rbox, margin, t_max",
                         BRUTE_FORCE_CASES)
def test_basin_agrees_with_forward_simulation(request, preset, delta, speed, mu, bbox, rbox,
                                              margin, t_max):
    params = request.getfixturevalue(preset)
    v_eff = float(effective_speed(params, speed, mu))
    shape = compute_basin(params, delta, v_eff)
    assert shape.success, shape.message
    rng = np.random.default_rng(20260101)
    n = 2000
    x = np.column_stack([rng.uniform(*bbox, n), rng.uniform(*rbox, n)])
    # Ground truth: forward simulation at the actual friction (vectorised RK4, certified capture).
    sim = _simulated(params, x, delta, speed, mu, t_max)
    stable = [i for i, e in enumerate(sim.equilibria) if e.kind.stable]
    assert len(stable) == 1
    truth = (sim.fate == Fate.CONVERGED) & (sim.equilibrium_index == stable[0])
    assert sim.count(Fate.UNDECIDED) <= 0.01 * n
    assert 0.2 <= truth.mean() <= 0.8, truth.mean()
    ours = shape.contains(x[:, 0], x[:, 1], speed)
    far = np.abs(shape.signed_distance(x[:, 0], x[:, 1], speed)) > margin
    assert 1.0 - far.mean() <= 0.05
    agreement = float(np.mean(ours[far] == truth[far]))
    assert agreement >= 0.99, agreement


def test_brute_force_check_has_teeth(default_params):
    """Negative control: the shape of another node fails the same agreement criterion."""
    wrong = compute_basin(default_params, 0.0, 20.0)
    rng = np.random.default_rng(20260101)
    x = np.column_stack([rng.uniform(-0.6, 0.1, 2000), rng.uniform(-0.8, 0.3, 2000)])
    sim = _simulated(default_params, x, 0.03, 20.0, 0.3, 100.0)  # the near-fold case's
    truth = sim.fate == Fate.CONVERGED
    far = np.abs(wrong.signed_distance(x[:, 0], x[:, 1], 20.0)) > 0.001
    assert np.mean(wrong.contains(x[far, 0], x[far, 1], 20.0) == truth[far]) < 0.95


def test_shape_is_conservative_where_not_star_shaped(printed_params):
    """Full state box, as-printed preset at 20 m/s, delta = 0.05: the basin winds in spiral arms
    around an unstable focus. The stored shape must still never claim a state that spins out
    (away from its edge), and it holds most of the basin."""
    shape = compute_basin(printed_params, 0.05, 20.0)
    rng = np.random.default_rng(99)
    x = np.column_stack([rng.uniform(-0.6, 0.6, 3000), rng.uniform(-1.0, 1.0, 3000)])
    sim = integrate_states(printed_params, x, 0.05, 20.0, None, IntegrationOptions(t_max=100.0))
    truth = sim.fate == Fate.CONVERGED
    sd = shape.signed_distance(x[:, 0], x[:, 1], 20.0)
    claimed = sd > 0.003
    assert np.mean(truth[claimed]) >= 0.999  # no false "inside"
    assert claimed.sum() >= 0.9 * truth.sum()  # most of the basin is represented
    # the spiral arms are the whole difference: every miss lies near the boundary curves
    bnd = basin_boundary(printed_params, 0.05, 20.0)
    k = printed_params.vehicle.wheelbase / 20.0
    missed = truth & (sd < -0.003)
    z = np.column_stack([x[missed, 0], k * x[missed, 1]])
    assert np.all(_distance_to_polylines(z, bnd.curves[:-1]) < 0.02)


def test_subcritical_basin_is_the_inside_of_the_cycle(default_params):
    shape = compute_basin(default_params, 0.123, 20.0)
    assert shape.success and shape.bounded_by_cycle
    # the basin is small: the unstable cycle has a sideslip amplitude of about 0.016 rad
    verts = np.vstack([s.vertices for s in shape.stars])
    assert np.ptp(verts[:, 0]) < 0.05
    outside_band = compute_basin(default_params, 0.15, 20.0)
    assert outside_band.success and not outside_band.bounded_by_cycle


def test_band_hint_forces_the_cycle_search(default_params):
    hp = hopf_point(default_params, 20.0)
    end = cycle_end(default_params, 20.0, hp)

    class Band:
        def contains(self, d, v):
            return hp.steering_angle < abs(d) < end.steering_angle

    shape = compute_basin(default_params, 0.5 * (hp.steering_angle + end.steering_angle), 20.0,
                          band=Band())
    assert shape.success and shape.bounded_by_cycle


def test_mirror_symmetry(default_params):
    a = compute_basin(default_params, 0.07, 12.0)
    b = compute_basin(default_params, -0.07, 12.0)
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(-0.6, 0.6, 4000), rng.uniform(-2.0, 2.0, 4000)])
    da = a.signed_distance(x[:, 0], x[:, 1], 12.0)
    db = b.signed_distance(-x[:, 0], -x[:, 1], 12.0)
    sure = np.abs(da) > 2e-3
    assert np.mean((da[sure] > 0) == (db[sure] > 0)) >= 0.995


def test_friction_invariance_of_the_shape(default_params):
    """Same V_eff, different (V_x, mu): the scaled shape is the same object; states map exactly."""
    v_eff = 15.0
    shape = compute_basin(default_params, 0.1, v_eff)
    rng = np.random.default_rng(5)
    beta = rng.uniform(-0.6, 0.6, 3000)
    r_ref = rng.uniform(-1.0, 1.0, 3000)
    for mu in (0.15, 0.9):
        root = math.sqrt(mu / default_params.road.mu_ref)
        speed = v_eff * root
        np.testing.assert_array_equal(shape.contains(beta, r_ref * root, speed),
                                      shape.contains(beta, r_ref, v_eff)
                                      & (np.abs(r_ref * root) <= 2.0))


def test_queries_scalar_vector_and_distance_properties(default_params):
    shape = compute_basin(default_params, 0.0, 20.0)
    rng = np.random.default_rng(7)
    x = np.column_stack([rng.uniform(-0.7, 0.7, 3000), rng.uniform(-1.5, 1.5, 3000)])
    vec_in = shape.contains(x[:, 0], x[:, 1], 20.0)
    vec_sd = shape.signed_distance(x[:, 0], x[:, 1], 20.0)
    for i in range(0, 3000, 7):
        assert shape.contains(float(x[i, 0]), float(x[i, 1]), 20.0) == vec_in[i]
        assert shape.contains(np.float64(x[i, 0]), x[i, 1], np.float64(20.0)) == vec_in[i]
        assert shape.signed_distance(float(x[i, 0]), float(x[i, 1]), 20.0) == pytest.approx(
            vec_sd[i], abs=1e-12)
    # positive exactly inside (a point on the edge has distance 0)
    assert np.array_equal(vec_sd > 0, vec_in & (vec_sd != 0))
    # a distance is 1-Lipschitz in the scaled metric
    k = default_params.vehicle.wheelbase / 20.0
    j = rng.permutation(3000)
    dz = np.hypot(x[:, 0] - x[j, 0], k * (x[:, 1] - x[j, 1]))
    assert np.all(np.abs(vec_sd - vec_sd[j]) <= dz + 1e-12)
    # the equilibrium is deep inside; the state box is enforced in actual units
    eq = [e for e in find_equilibria(default_params, 0.0, 20.0).equilibria if e.kind.stable][0]
    assert shape.contains(eq.sideslip_angle, eq.yaw_rate, 20.0)
    assert shape.signed_distance(eq.sideslip_angle, eq.yaw_rate, 20.0) > 0.01
    assert not shape.contains(0.0, 2.5, 20.0) and not shape.contains(0.61, 0.0, 20.0)
    assert shape.signed_distance(0.0, 0.0, float("nan")) == -math.inf
    assert shape.contains(0.0, 0.0, -1.0) is False


def test_signed_distance_matches_brute_force_polygon_distance(default_params):
    shape = compute_basin(default_params, 0.0300, 20.0)
    rng = np.random.default_rng(11)
    x = np.column_stack([rng.uniform(-0.4, 0.2, 300), rng.uniform(-0.8, 0.4, 300)])
    k = default_params.vehicle.wheelbase / 20.0
    sd = shape.signed_distance(x[:, 0], x[:, 1], 20.0)
    # independent: exact point-to-segment distances, one star at a time
    for i in range(x.shape[0]):
        z = np.array([x[i, 0], k * x[i, 1]])
        per_star = []
        for s in shape.stars:
            v = s.vertices
            d = _distance_to_polylines(z[None, :], [np.vstack([v, v[:1]])])[0]
            per_star.append(d if s.inside_scalar(*z) else -d)
        expected = max(per_star)
        box = min(0.6 - abs(z[0]), 1.5 - abs(z[1]), k * 2.0 - abs(z[1]))
        if box < 0 or expected < 0:
            continue  # lower-bound branch; checked by the Lipschitz test
        assert sd[i] == pytest.approx(min(expected, box), abs=1e-12)


def test_no_stable_equilibrium_gives_a_clear_failure(default_params):
    assert compute_basins(default_params, 0.05, 20.0) == ()
    shape = compute_basin(default_params, 0.05, 20.0)
    assert not shape.success and "stable equilibrium" in shape.message
    assert shape.contains(0.0, 0.0, 20.0) is False
    assert shape.signed_distance(0.0, 0.0, 20.0) == -math.inf


def test_equilibrium_is_matched_by_rear_slip_angle(default_params):
    mu = 0.9
    speed = 20.0 * math.sqrt(mu / default_params.road.mu_ref)
    eq = find_equilibria(default_params, 0.2, speed, mu).stable[0]
    shape = compute_basin(default_params, 0.2, 20.0, equilibrium=eq)
    assert shape.success
    assert shape.center[0] == pytest.approx(eq.sideslip_angle, abs=1e-9)
    assert shape.center[1] == pytest.approx(default_params.vehicle.wheelbase * eq.yaw_rate / speed,
                                            abs=1e-9)


def test_single_star_option_and_star_geometry(default_params):
    one = compute_basin(default_params, 0.0, 20.0, options=BasinOptions(n_stars=1, n_angles=64))
    assert len(one.stars) == 1 and one.radii.size == 64
    s = one.stars[0]
    assert isinstance(s, StarShape) and s.area() > 0
    # vertices lie on the rays of the frame: M (v - c) has the stored radius and angle k 2pi/K
    w = (s.vertices - np.asarray(s.center)) @ s.frame.T
    np.testing.assert_allclose(np.hypot(w[:, 0], w[:, 1]), s.radii, rtol=1e-12)
    ang = np.mod(np.arctan2(w[:, 1], w[:, 0]), 2 * np.pi)
    np.testing.assert_allclose(np.unwrap(ang), 2 * np.pi * np.arange(64) / 64, atol=1e-9)
    assert isinstance(one, BasinShape) and one.to_dict()["stars"][0]["radii"]
    plain = compute_basin(default_params, 0.0, 20.0,
                          options=BasinOptions(n_stars=1, n_angles=64, stretch=False))
    np.testing.assert_array_equal(plain.stars[0].frame, np.eye(2))
    # the plain radial function around the equilibrium is an inner approximation of the others
    rng = np.random.default_rng(13)
    x = np.column_stack([rng.uniform(-0.6, 0.6, 3000), rng.uniform(-1.0, 1.0, 3000)])
    full = compute_basin(default_params, 0.0, 20.0)
    inner = plain.signed_distance(x[:, 0], x[:, 1], 20.0) > 0.003
    assert np.all(full.contains(x[inner, 0], x[inner, 1], 20.0))
    n_full = full.contains(x[:, 0], x[:, 1], 20.0).sum()
    assert n_full > plain.contains(x[:, 0], x[:, 1], 20.0).sum()
