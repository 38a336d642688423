"""The small-system path of continuation() (n + 1 <= 3, Python floats) against the general one.

Both run the same loop (written once); the small path only swaps its linear algebra for
explicit float operations, to avoid numpy on tiny arrays. Its points and
located events must agree with the general path's to rounding (1e-12), with the same step
sequence (Newton iteration counts) and the same end. Tangents are compared more loosely: the
small path takes them from the corrector's last Jacobian, within the Newton tolerance (1e-12,
scaled) of the converged point, where the general path evaluates it there once more; near a fold
the tangent is that much more sensitive (differences of ~1e-11 seen).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehstab_core.analysis import boundary as boundary_mod
from vehstab_core.analysis import branches as branches_mod
from vehstab_core.analysis.boundary import _fold_events, _fold_problem, stability_boundary
from vehstab_core.analysis.branches import (BoundaryType, Parameter, _hopf_event, _Setting,
                                   bifurcation_diagram,
                                   equilibrium_problem)
from vehstab_core.numerics.continuation import (Branch, ContinuationOptions,
                                                ContinuationProblem, Event, _ArrayAlgebra,
                                                _continuation_with, _FloatAlgebra, continuation,
                                                fold_event)
from vehstab_core.analysis.equilibria import StateBox

POINT_TOL = 1e-12
TANGENT_TOL = 1e-9


def _both(problem, u0, p0, direction, options, events=(), stop=None) -> tuple[Branch, Branch]:
    return (_continuation_with(_ArrayAlgebra, problem, u0, p0, direction, options, events, stop),
            _continuation_with(_FloatAlgebra, problem, u0, p0, direction, options, events, stop))


def assert_same(general: Branch, small: Branch) -> None:
    assert small.message == general.message
    assert small.success == general.success
    assert small.newton_iterations == general.newton_iterations
    assert small.points.shape == general.points.shape
    assert np.max(np.abs(small.points - general.points), initial=0.0) <= POINT_TOL
    assert small.tangents.shape == general.tangents.shape
    assert np.max(np.abs(small.tangents - general.tangents), initial=0.0) <= TANGENT_TOL
    assert ([(e.name, e.index, e.converged) for e in small.events]
            == [(e.name, e.index, e.converged) for e in general.events])
    for e, f in zip(small.events, general.events):
        assert np.max(np.abs(e.u - f.u)) <= POINT_TOL and abs(e.p - f.p) <= POINT_TOL
        assert isinstance(e.u, np.ndarray) and e.u.shape == f.u.shape


def _as_printed_branch(printed_params):
    """Task (a) of bench/peers.py: the saddle at delta = 0, V = 20 m/s, through its fold."""
    setting = _Setting(Parameter.STEERING_ANGLE, 0.0, 20.0, printed_params.road.mu)
    problem = equilibrium_problem(printed_params, setting, StateBox())
    events = [fold_event(problem), _hopf_event(printed_params, setting)]
    opts = ContinuationOptions(step=0.01, max_step=0.05, parameter_min=-0.3, parameter_max=0.3)
    return problem, events, opts, 0.107961215486605


def test_dispatch_small_systems_only(printed_params):
    problem, events, opts, a0 = _as_printed_branch(printed_params)
    assert continuation(problem, [a0], 0.0, -1.0, opts, events).points.tolist() == (
        _continuation_with(_FloatAlgebra, problem, [a0], 0.0, -1.0, opts, events, None)
        .points.tolist())


def test_equilibrium_branch_through_fold(printed_params):
    problem, events, opts, a0 = _as_printed_branch(printed_params)
    general, small = _both(problem, [a0], 0.0, -1.0, opts, events)
    assert_same(general, small)
    assert [e.name for e in small.events] == ["LP"]
    assert small.message == "reached parameter bound" and small.p[-1] == 0.3
    # The other direction, and the same problem without the float evaluators (the path then
    # converts the array callbacks' results).
    assert_same(*_both(problem, [a0], 0.0, +1.0, opts, events))
    plain = ContinuationProblem(problem.residual, problem.jacobian, n=1, scale=problem.scale,
                                in_domain=problem.in_domain)
    plain_events = [fold_event(plain), Event("H", events[1].test, events[1].condition,
                                             events[1].accept)]
    assert fold_event(plain).condition_floats is None
    g2, s2 = _both(plain, [a0], 0.0, -1.0, opts, plain_events)
    assert_same(g2, s2)
    assert_same(general, s2)


def test_fold_curve_both_directions(printed_params):
    ref = printed_params.with_mu(printed_params.road.mu_ref)
    problem, events, opts, a0 = _as_printed_branch(printed_params)
    lp = _continuation_with(_FloatAlgebra, problem, [a0], 0.0, -1.0, opts, events, None).events[0]
    fold_p = _fold_problem(ref, 0.3, StateBox())
    fold_opts = ContinuationOptions(step=0.005, max_step=0.03, parameter_min=10.0,
                                    parameter_max=40.0)
    for direction in (-1.0, 1.0):
        general, small = _both(fold_p, [float(lp.u[0]), lp.p], 20.0, direction, fold_opts,
                               _fold_events(ref))
        assert_same(general, small)
        assert small.message == "reached parameter bound"


def test_diagram_and_boundary_match_the_general_path(default_params, default_boundary,
                                                     monkeypatch):
    """The whole one- and two-parameter analysis of the default preset (fold and Hopf curves);
    the small-system boundary is the session's (the same call, traced once)."""
    def diagram():
        return bifurcation_diagram(default_params, "steering_angle", longitudinal_speed=20.0)

    small_diagram, small_boundary = diagram(), default_boundary

    def general(problem, u0, p0, direction=1.0, options=ContinuationOptions(), events=(),
                stop=None):
        return _continuation_with(_ArrayAlgebra, problem, u0, p0, direction, options, events, stop)

    monkeypatch.setattr(branches_mod, "continuation", general)
    monkeypatch.setattr(boundary_mod, "continuation", general)
    general_diagram, general_boundary = diagram(), stability_boundary(default_params)

    assert len(small_diagram.branches) == len(general_diagram.branches) > 0
    for b, c in zip(small_diagram.branches, general_diagram.branches):
        assert_same(c.raw, b.raw)
        assert b.kinds == c.kinds
    assert [p.type for p in small_diagram.points] == [p.type for p in general_diagram.points]
    assert {p.type for p in small_diagram.points} == {BoundaryType.SADDLE_NODE,
                                                      BoundaryType.HOPF}
    for p, q in zip(small_diagram.points, general_diagram.points):
        assert abs(p.steering_angle - q.steering_angle) <= POINT_TOL
        assert abs(p.alpha_r - q.alpha_r) <= POINT_TOL
        assert p.joins == q.joins
    assert len(small_boundary.curves) == len(general_boundary.curves) == 6
    for c, d in zip(small_boundary.curves, general_boundary.curves):
        assert c.type == d.type and c.message == d.message
        assert c.speed_eff.shape == d.speed_eff.shape
        for x, y in ((c.alpha_r, d.alpha_r), (c.steering_angle, d.steering_angle),
                     (c.speed_eff, d.speed_eff)):
            assert np.max(np.abs(x - y)) <= POINT_TOL
        assert np.array_equal(c.bounds_stability, d.bounds_stability)
    assert ([p.type for p in small_boundary.points]
            == [p.type for p in general_boundary.points])
    for p, q in zip(small_boundary.points, general_boundary.points):
        assert abs(p.steering_angle - q.steering_angle) <= POINT_TOL
        assert abs(p.speed_eff - q.speed_eff) <= POINT_TOL


def _saddle_node():
    # x' = p - x^2, y' = -y: LP at p = 0 (array callbacks only).
    return ContinuationProblem(
        lambda u, p: np.array([p - u[0] ** 2, -u[1]]),
        lambda u, p: np.array([[-2 * u[0], 0.0, 1.0], [0.0, -1.0, 0.0]]), n=2)


def test_user_problems_and_every_way_a_branch_ends():
    prob = _saddle_node()
    opts = ContinuationOptions(parameter_min=-1.0, parameter_max=2.0)
    general, small = _both(prob, [1.0, 0.0], 1.0, -1.0, opts, [fold_event(prob)])
    assert_same(general, small)
    assert [e.name for e in small.events] == ["LP"] and abs(small.events[0].p) < 1e-12
    # Leaving the domain, a stop callback, max_points, a start that does not converge.
    inside = ContinuationProblem(prob.residual, prob.jacobian, n=2,
                                 in_domain=lambda u, p: u[0] > -0.5)
    g, s = _both(inside, [1.0, 0.0], 1.0, -1.0, opts, [fold_event(inside)])
    assert_same(g, s)
    assert s.message == "left the domain"
    g, s = _both(prob, [1.0, 0.0], 1.0, -1.0, opts, (), stop=lambda y0, y1: y1[0] < 0.2)
    assert_same(g, s)
    assert s.message == "stopped"
    g, s = _both(prob, [1.0, 0.0], 1.0, -1.0,
                 ContinuationOptions(max_points=5, parameter_min=-1.0, parameter_max=2.0))
    assert_same(g, s)
    assert s.message == "reached max_points" and s.points.shape == (5, 3)
    g, s = _both(prob, [1.0, 0.0], -1.0, 1.0, opts)  # no equilibrium at p = -1
    assert_same(g, s)
    assert not s.success and s.points.shape == (0, 3)


def test_scalar_problem_with_scale_and_hopf_rejection():
    # One unknown: x' = p x - x^3 (pitchfork broken by a small constant), scaled arclength, an
    # event whose accept rejects every point.
    eps = 1e-3
    prob = ContinuationProblem(lambda u, p: np.array([p * u[0] - u[0] ** 3 + eps]),
                               lambda u, p: np.array([[p - 3 * u[0] ** 2, u[0]]]), n=1,
                               scale=np.array([0.5, 2.0]))
    never = Event("X", lambda u, p, t: float(u[0]) - 0.5, lambda u, p: float(u[0]) - 0.5,
                  accept=lambda u, p: False)
    crossing = Event("Y", lambda u, p, t: float(u[0]) - 0.5, lambda u, p: float(u[0]) - 0.5,
                     condition_floats=lambda u, p: u[0] - 0.5)
    opts = ContinuationOptions(parameter_min=-1.0, parameter_max=1.0)
    g, s = _both(prob, [1.0], 1.0, -1.0, opts, [fold_event(prob), never, crossing])
    assert_same(g, s)
    assert "X" not in [e.name for e in s.events]
    (y,) = [e for e in s.events if e.name == "Y"]
    assert y.converged and math.isclose(y.u[0], 0.5, abs_tol=1e-12)


@pytest.mark.parametrize("n", [3])
def test_larger_systems_take_the_general_path(n):
    # x_i' = p - x_i^2 for three unknowns: n + 1 = 4 > 3.
    prob = ContinuationProblem(lambda u, p: p - np.asarray(u) ** 2,
                               lambda u, p: np.hstack([np.diag(-2 * np.asarray(u)),
                                                       np.ones((n, 1))]), n=n)
    opts = ContinuationOptions(parameter_min=0.5, parameter_max=2.0)
    a = continuation(prob, [1.0] * n, 1.0, 1.0, opts)
    b = _continuation_with(_ArrayAlgebra, prob, [1.0] * n, 1.0, 1.0, opts, (), None)
    assert a.points.tolist() == b.points.tolist() and a.message == "reached parameter bound"
