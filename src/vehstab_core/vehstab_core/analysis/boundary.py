"""Two-parameter stability boundary in (delta, V_eff): fold and Hopf curves with codim-2 points.

The curves are continued on the reference road (friction enters through V_eff, see
:mod:`vehstab_core.model.single_track`) in the reduced coordinate ``a = alpha_r``:

* fold curve: ``h = 0, dh/da = 0`` in unknowns (a, delta), parameter V_eff; exact Jacobian.
  Codim-2 points on it: cusp (CP, ``d2h/da2 = 0``) and Bogdanov-Takens (BT, trace J = 0). A fold
  bounds the stable set only where the trace of J is negative there (it joins a stable node and
  a saddle); between BT points of the other sign it joins a saddle and an unstable node.
* Hopf curve: ``h = 0, trace J = 0`` in (a, delta), parameter V_eff. It is a Hopf curve where
  det J > 0 and a neutral-saddle curve (no bifurcation) where det J < 0; the change is a BT point.
  Generalised Hopf (Bautin, GH) points are sign changes of the first Lyapunov coefficient.

Seeds are the LP and H points of one-parameter diagrams at a few speeds; a seed already on a
traced curve is skipped, so each curve is traced once.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .branches import BoundaryType, Parameter, bifurcation_diagram, hopf_coefficient
from ..numerics.continuation import ContinuationOptions, ContinuationProblem, Event, continuation
from .equilibria import StateBox
from ..model.params import ModelParams
from ..model.reduction import (linearisation_scalar, reduced_jet_scalar, state_from_alpha_r,
                        state_from_alpha_r_scalar)

__all__ = ["BoundaryCurve", "Codim2Point", "StabilityBoundary", "stability_boundary"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Codim2Point:
    """A codimension-2 point on a boundary curve (reference road: speed is V_eff)."""

    type: str
    """"CP" (cusp), "BT" (Bogdanov-Takens) or "GH" (generalised Hopf / Bautin)."""
    steering_angle: float
    """delta [rad]."""
    speed_eff: float
    """V_eff [m/s]."""
    alpha_r: float
    """Rear slip angle [rad]."""
    sideslip_angle: float
    """beta [rad]."""
    yaw_rate_ref: float
    """r on the reference road [rad/s] (multiply by sqrt(mu/mu_ref) for the actual road)."""

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {"type": self.type, "steering_angle": self.steering_angle,
                "effective_speed": self.speed_eff, "sideslip_angle": self.sideslip_angle,
                "yaw_rate_reference": self.yaw_rate_ref}


@dataclass(frozen=True)
class BoundaryCurve:
    """A fold (SADDLE_NODE, "LP") or Hopf (HOPF, "H") curve traced over V_eff."""

    type: BoundaryType
    alpha_r: Array
    steering_angle: Array
    """delta [rad] along the curve."""
    speed_eff: Array
    """V_eff [m/s] along the curve."""
    bounds_stability: NDArray[np.bool_]
    """Per point: fold with trace J < 0, or Hopf with det J > 0."""
    lyapunov: Array
    """l1 per point on the reference road (Hopf curves; NaN elsewhere)."""
    message: str

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {"type": self.type.label, "steering_angle": self.steering_angle.tolist(),
                "effective_speed": self.speed_eff.tolist(),
                "bounds_stability": self.bounds_stability.tolist(),
                "lyapunov_coefficient": [None if not np.isfinite(v) else float(v)
                                         for v in self.lyapunov]}


@dataclass(frozen=True)
class StabilityBoundary:
    """All fold and Hopf curves in the (delta, V_eff) table and their codim-2 points."""

    curves: tuple[BoundaryCurve, ...]
    points: tuple[Codim2Point, ...]
    speed_range: tuple[float, float]
    max_steering_angle: float
    success: bool
    message: str

    def to_dict(self) -> dict:
        """JSON-ready dict (speeds are effective speeds on the reference road)."""
        return {"speed_range": list(self.speed_range),
                "max_steering_angle": self.max_steering_angle,
                "curves": [c.to_dict() for c in self.curves],
                "codim2_points": [p.to_dict() for p in self.points],
                "success": self.success, "message": self.message}


_Floats = Callable[[Array, float], tuple[tuple[float, float], tuple[tuple[float, ...], ...]]]
"""(u = (alpha_r, delta), V_eff) -> (the two residuals, their 2x3 Jacobian), as Python floats."""


def _curve_problem(params: ModelParams, max_delta: float, box: StateBox,
                   floats: _Floats) -> ContinuationProblem:
    """The continuation in V_eff of a boundary curve given by ``floats`` (a fold's or a Hopf
    point's defining system): the same problem for both kinds but for that system."""

    def both(u: Array, v: float) -> tuple[Array, Array]:
        f, jac = floats(u, v)
        return np.array(f), np.array(jac)

    return ContinuationProblem(lambda u, v: both(u, v)[0], lambda u, v: both(u, v)[1], n=2,
                               scale=np.array([1.0, 1.0, 20.0]),
                               in_domain=_domain(params, max_delta, box),
                               parameter_name="speed_eff", residual_jacobian=both,
                               evaluate_floats=floats)


def _fold_problem(params: ModelParams, max_delta: float, box: StateBox) -> ContinuationProblem:
    hs = params.vehicle.front_axle_distance * abs(params.tyre_front.d)

    def floats(u, v: float) -> tuple[tuple[float, float], tuple[tuple[float, ...], ...]]:
        j = reduced_jet_scalar(params, u[0], u[1], v, second=True)
        return ((j.h / hs, j.h_a / hs),
                ((j.h_a / hs, j.h_delta / hs, j.h_speed / hs),
                 (j.h_aa / hs, j.h_adelta / hs, j.h_aspeed / hs)))

    return _curve_problem(params, max_delta, box, floats)


def _hopf_problem(params: ModelParams, max_delta: float, box: StateBox) -> ContinuationProblem:
    hs = params.vehicle.front_axle_distance * abs(params.tyre_front.d)
    steps = np.array([1e-7, 1e-7, 1e-5])

    def trace(a: float, d: float, v: float) -> float:
        return linearisation_scalar(params, a, d, v)[0]

    def floats(u, v: float) -> tuple[tuple[float, float], tuple[tuple[float, ...], ...]]:
        a, d, v = float(u[0]), float(u[1]), float(v)
        j = reduced_jet_scalar(params, a, d, v)
        y = (a, d, v)
        grad = []
        for i in range(3):
            hi, lo = list(y), list(y)
            hi[i] += steps[i]
            lo[i] -= steps[i]
            grad.append(float((trace(*hi) - trace(*lo)) / (2 * steps[i])))
        return ((j.h / hs, trace(a, d, v)),
                ((j.h_a / hs, j.h_delta / hs, j.h_speed / hs), tuple(grad)))

    return _curve_problem(params, max_delta, box, floats)


def _domain(params: ModelParams, max_delta: float, box: StateBox):
    def inside(u: Array, v: float) -> bool:
        if abs(u[1]) > max_delta:
            return False
        # Python floats: numpy's state_from_alpha_r on one point cost more than the model.
        return abs(state_from_alpha_r_scalar(params, float(u[0]), v)[0]) <= box.max_sideslip_angle
    return inside


def _l1_ref(params: ModelParams, a: float, d: float, v: float) -> float:
    x = state_from_alpha_r(params, a, v)
    coef = hopf_coefficient(params, x, d, v, params.road.mu_ref)
    return coef.l1 if coef.success else float("nan")


def _fold_events(params: ModelParams) -> list[Event]:
    def h_aa(u: Array, v: float) -> float:
        return reduced_jet_scalar(params, u[0], u[1], v, second=True).h_aa

    def trace(u: Array, v: float) -> float:
        return linearisation_scalar(params, float(u[0]), float(u[1]), v)[0]

    # Both index u only: they work on the small-system path's floats as well.
    return [Event("CP", lambda u, v, t: h_aa(u, v), h_aa, condition_floats=h_aa),
            Event("BT", lambda u, v, t: trace(u, v), trace, condition_floats=trace)]


def _hopf_events(params: ModelParams) -> list[Event]:
    def det(u: Array, v: float) -> float:
        return linearisation_scalar(params, float(u[0]), float(u[1]), v)[1]

    def l1(u: Array, v: float) -> float:
        if det(u, v) <= 0:
            return float("nan")
        return _l1_ref(params, float(u[0]), float(u[1]), v)

    def l1_test(u: Array, v: float, t: Array) -> float:
        val = l1(u, v)
        return 0.0 if not np.isfinite(val) else val

    return [Event("BT", lambda u, v, t: det(u, v), det, condition_floats=det),
            Event("GH", l1_test, l1, accept=lambda u, v: det(u, v) > 0)]


def _on_curve(curves: list[BoundaryCurve], kind: BoundaryType, a: float, d: float,
              v: float) -> bool:
    for c in curves:
        if c.type != kind or c.speed_eff.size < 2:
            continue
        q = c.speed_eff
        for k in np.nonzero((q[:-1] - v) * (q[1:] - v) <= 0)[0]:
            w = 0.0 if q[k + 1] == q[k] else (v - q[k]) / (q[k + 1] - q[k])
            dd = c.steering_angle[k] + w * (c.steering_angle[k + 1] - c.steering_angle[k])
            aa = c.alpha_r[k] + w * (c.alpha_r[k + 1] - c.alpha_r[k])
            if abs(dd - d) < 2e-3 and abs(aa - a) < 2e-2:
                return True
    return False


def stability_boundary(params: ModelParams, speed_range: tuple[float, float] = (2.5, 90.0),
                       max_steering_angle: float = 0.3, box: StateBox = StateBox(),
                       seed_speeds: tuple[float, ...] = (3.0, 6.0, 12.0, 25.0, 50.0, 85.0),
                       options: ContinuationOptions | None = None,
                       progress=None) -> StabilityBoundary:
    """Trace every fold and Hopf curve over V_eff in ``speed_range`` with |delta| <= max.

    ``progress(fraction, text)``, if given, is called as seeds are processed.
    """
    lo, hi = speed_range
    opts = options or ContinuationOptions(step=0.005, max_step=0.03)
    opts = ContinuationOptions(**{**opts.__dict__, "parameter_min": lo, "parameter_max": hi})
    ref = params.with_mu(params.road.mu_ref)
    fold_p, hopf_p = _fold_problem(ref, max_steering_angle, box), _hopf_problem(ref, max_steering_angle, box)
    fold_ev, hopf_ev = _fold_events(ref), _hopf_events(ref)
    curves: list[BoundaryCurve] = []
    points: list[Codim2Point] = []
    ok, messages = True, []
    seeds = []
    for v in seed_speeds:
        diag = bifurcation_diagram(ref, Parameter.STEERING_ANGLE, longitudinal_speed=v,
                                   parameter_range=(-max_steering_angle, max_steering_angle),
                                   box=box)
        seeds.extend((q.type, q.alpha_r, q.steering_angle, v) for q in diag.points)
    for n, (kind, a, d, v) in enumerate(seeds):
        if progress is not None:
            progress(n / max(len(seeds), 1), f"boundary: seed {n + 1}/{len(seeds)}")
        if _on_curve(curves, kind, a, d, v):
            continue
        fold = kind is BoundaryType.SADDLE_NODE
        problem, events = (fold_p, fold_ev) if fold else (hopf_p, hopf_ev)
        parts = []
        for direction in (-1, +1):
            br = continuation(problem, [a, d], v, direction, opts, events)
            if br.points.shape[0] == 0:
                ok = False
                messages.append(f"{kind.label} seed at V={v}: {br.message}")
                continue
            parts.append(br)
            for ev in br.events:
                x = state_from_alpha_r(ref, float(ev.u[0]), ev.p)
                points.append(Codim2Point(ev.name, float(ev.u[1]), float(ev.p), float(ev.u[0]),
                                          float(x[0]), float(x[1])))
        if not parts:
            continue
        # Join the two directions into one curve ordered along its arclength.
        pts = np.vstack([parts[0].points[::-1]] + [b.points[1:] for b in parts[1:]])
        a_, d_, v_ = pts[:, 0], pts[:, 1], pts[:, 2]
        tr_det = np.array([linearisation_scalar(ref, float(p), float(q), float(s))
                           for p, q, s in zip(a_, d_, v_)])
        if kind is BoundaryType.SADDLE_NODE:
            bounds = tr_det[:, 0] < 0
            l1 = np.full(a_.size, np.nan)
        else:
            bounds = tr_det[:, 1] > 0
            l1 = np.array([_l1_ref(ref, float(p), float(q), float(s)) if b else np.nan
                           for p, q, s, b in zip(a_, d_, v_, bounds)])
        curves.append(BoundaryCurve(kind, a_, d_, v_, bounds, l1,
                                    "; ".join(b.message for b in parts)))
    # The same codim-2 point is found from both curves that meet there (BT): keep one per type.
    unique: list[Codim2Point] = []
    for p in points:
        if not any(q.type == p.type and abs(q.steering_angle - p.steering_angle) < 1e-6
                   and abs(q.speed_eff - p.speed_eff) < 1e-4 for q in unique):
            unique.append(p)
    unique.sort(key=lambda p: (p.type, p.speed_eff))
    if progress is not None:
        progress(1.0, "boundary: done")
    return StabilityBoundary(tuple(curves), tuple(unique), (float(lo), float(hi)),
                             float(max_steering_angle), ok,
                             "; ".join(messages) if messages else "ok")
