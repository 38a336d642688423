"""Time for a trajectory under held inputs to reach the loss-of-control bound |beta| = bound.

Used online by :mod:`vehstab_core.region.prediction` where no leading-order formula applies and
offline to tabulate the time from a fold's bottleneck to the bound. Fixed-step classical RK4 on
Python floats with the model's :class:`~vehstab_core.model.planar.PlanarField`: the region layer
may not load :mod:`vehstab_core.numerics` (the architecture test), and an unrolled float loop is
what makes this cheap (one step ~ 4 field evaluations ~ 6 us); the step is checked against an
adaptive reference in test_prediction.py.
"""

from __future__ import annotations

import math

from .planar import PlanarField

__all__ = ["time_to_sideslip_bound"]


def time_to_sideslip_bound(field: PlanarField, beta: float, r: float, bound: float,
                           t_max: float, step: float = 0.01,
                           settle: tuple[float, float, float] | None = None) -> float:
    """First time [s] at which |beta| reaches ``bound`` [rad] from (beta [rad], r [rad/s]).

    +inf if not reached within ``t_max`` [s] (the state converges or lingers: under held inputs
    that is no loss within the horizon), or once the state is within ``settle`` = (beta*,
    r*, radius) of a stable equilibrium (|beta - beta*| + |r - r*| L / V < radius, scaled
    state). The step is at most ``step`` and at most 2 / |tr J| at the start: for two real
    eigenvalues of one sign |tr J| bounds the fast one, and RK4 is stable for |h lambda| up to
    2.78 (the fast mode decays; its accuracy does not matter). A focus's |lambda| = sqrt(det J)
    is not bounded by it: there the caller's ``step`` must be small enough (bench/time_to_loss.py
    checks the online step against a 1 ms one). The crossing is located by linear
    interpolation within the step. 0 if already at or beyond the bound.
    """
    if abs(beta) >= bound:
        return 0.0
    f = field
    div = abs(f.with_divergence(beta, r)[2])
    h, t = (min(step, 2.0 / div) if div > 0 else step), 0.0
    psi = f.psi_per_r
    while t < t_max:
        if settle is not None and abs(beta - settle[0]) + psi * abs(r - settle[1]) < settle[2]:
            return math.inf
        k1b, k1r = f(beta, r)
        k2b, k2r = f(beta + 0.5 * h * k1b, r + 0.5 * h * k1r)
        k3b, k3r = f(beta + 0.5 * h * k2b, r + 0.5 * h * k2r)
        k4b, k4r = f(beta + h * k3b, r + h * k3r)
        nb = beta + h / 6.0 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b)
        r = r + h / 6.0 * (k1r + 2.0 * k2r + 2.0 * k3r + k4r)
        if abs(nb) >= bound:
            target = math.copysign(bound, nb)
            return t + h * (target - beta) / (nb - beta)
        beta, t = nb, t + h
    return math.inf
