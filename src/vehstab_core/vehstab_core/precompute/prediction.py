"""The region's prediction data: the normal form of the folds along their bounding curve pieces,
and the escape table (time to the loss bound on a grid of inputs and states).

For every point of every fold piece monotone in V_eff (the pieces the online path looks up the
critical steering angle on, ``vpiece_*``), one row of ``vpiece_fold`` (NaN rows for Hopf
pieces), columns :data:`FOLD_COLUMNS`: the fold state, the normal-form coefficients and null
vectors (:mod:`vehstab_core.analysis.fold_normal_form`) and the tabulated time from leaving
the bottleneck to the loss bound. Reference road throughout.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..analysis.branches import BoundaryType
from ..analysis.fold_normal_form import fold_exit_time, fold_normal_form
from ..model.params import ModelParams
from ..model.single_track import jacobian, rhs

__all__ = ["FOLD_COLUMNS", "fold_piece_table", "escape_table", "ESCAPE_STEERING_STEP",
           "ESCAPE_SPEEDS", "ESCAPE_STATES", "ESCAPE_MAX_SCALED_YAW_RATE", "ESCAPE_STEP",
           "ESCAPE_HORIZON"]

FOLD_COLUMNS = ("beta", "r", "a", "b", "v_beta", "v_r", "w_beta", "w_r", "exit_time")
"""Columns of the ``vpiece_fold`` array (units: rad, rad/s, normal form as in FoldNormalForm, s)."""


def fold_piece_table(params: ModelParams, vpieces: list, valpha: list, vtypes: list[int],
                     bound: float) -> NDArray[np.float64]:
    """Rows aligned with the concatenated vpiece points; see the module docstring."""
    rows = []
    for (speeds, deltas), (_, alphas), kind in zip(vpieces, valpha, vtypes):
        for v, d, al in zip(speeds.tolist(), deltas.tolist(), alphas.tolist()):
            if kind != int(BoundaryType.SADDLE_NODE):
                rows.append([math.nan] * len(FOLD_COLUMNS))
                continue
            nf = fold_normal_form(params, al, d, v)
            rows.append([nf.sideslip_angle, nf.yaw_rate, nf.a, nf.b, *nf.v, *nf.w,
                         fold_exit_time(params, nf, d, v, bound, t_max=10.0)])
    return np.array(rows, dtype=float).reshape(-1, len(FOLD_COLUMNS))


ESCAPE_STEERING_STEP = 0.01
"""Finest spacing of the escape table in |delta| [rad] (coarser if the basin grid is)."""
ESCAPE_SPEEDS = 16
"""Most speeds (geometric over the table's V_eff range) of the escape table (fewer if the
basin grid has fewer)."""
ESCAPE_STATES = 25
"""Nodes in beta (over [-bound, bound]) and in psi (over [-ESCAPE_MAX_SCALED_YAW_RATE, +])."""
ESCAPE_MAX_SCALED_YAW_RATE = 0.4
"""Extent of the escape table in the scaled yaw rate psi = L r / V_eff [rad]."""
ESCAPE_STEP = 0.02
"""RK4 step of the escape table's integration [s, reference road] (at most 2 / |tr J|)."""
ESCAPE_HORIZON = 6.0
"""Longest time integrated [s]; beyond it the table holds +inf (MAX_PREDICTION_TIME)."""
_ESCAPE_CHUNK = 40_000


def escape_table(params: ModelParams, max_steering_angle: float, steering_step: float,
                 speeds: int, speed_min: float, speed_max: float, bound: float
                 ) -> dict[str, NDArray[np.float64]]:
    """Time [s, reference road] to |beta| = ``bound`` under held inputs on a grid of
    (|delta|, V_eff, beta, psi): arrays escape_delta, escape_speed, escape_beta, escape_psi and
    escape_time (shape of the four, +inf where the bound is not reached within
    ESCAPE_HORIZON), |delta| every ``steering_step`` [rad], ``speeds`` geometric speeds
    [m/s]. One vectorised RK4 integration of every grid state (~30 CPU-s for 31 x 16 inputs);
    the online path interpolates it (region/prediction.py :class:`EscapeTable`)."""
    p = params.with_mu(params.road.mu_ref)
    n_d = max(int(round(max_steering_angle / steering_step)) + 1, 2)
    axes = (np.linspace(0.0, max_steering_angle, n_d),
            np.geomspace(speed_min, speed_max, max(speeds, 2)),
            np.linspace(-bound, bound, ESCAPE_STATES),
            np.linspace(-ESCAPE_MAX_SCALED_YAW_RATE, ESCAPE_MAX_SCALED_YAW_RATE, ESCAPE_STATES))
    grid = [a.ravel() for a in np.meshgrid(*axes, indexing="ij")]
    times = np.empty(grid[0].size)
    for a in range(0, times.size, _ESCAPE_CHUNK):
        sl = slice(a, a + _ESCAPE_CHUNK)
        d, v, b, psi = (g[sl] for g in grid)
        times[sl] = _escape_times(p, d, v, np.stack([b, psi * v / p.vehicle.wheelbase], -1),
                                  bound)
    return {"escape_delta": axes[0], "escape_speed": axes[1], "escape_beta": axes[2],
            "escape_psi": axes[3], "escape_time": times.reshape([a.size for a in axes])}


def _escape_times(p: ModelParams, d, v, x, bound: float) -> NDArray[np.float64]:
    """First time each state reaches |beta| = bound (RK4 with a step per element, the
    crossing interpolated linearly within the step as in model/escape.py); +inf if not within
    ESCAPE_HORIZON or the state leaves the finite numbers."""
    out = np.where(np.abs(x[:, 0]) >= bound, 0.0, np.inf)
    div = np.abs(np.trace(jacobian(p, x, d, v), axis1=-2, axis2=-1))
    with np.errstate(divide="ignore"):
        h = np.minimum(ESCAPE_STEP, np.where(div > 0, 2.0 / div, ESCAPE_STEP))
    t = np.zeros(d.size)
    alive = np.flatnonzero(np.abs(x[:, 0]) < bound)
    while alive.size:
        xi, di, vi, hi = x[alive], d[alive], v[alive], h[alive][:, None]
        k1 = rhs(p, xi, di, vi)
        k2 = rhs(p, xi + 0.5 * hi * k1, di, vi)
        k3 = rhs(p, xi + 0.5 * hi * k2, di, vi)
        k4 = rhs(p, xi + hi * k3, di, vi)
        xn = xi + hi / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        hit = np.abs(xn[:, 0]) >= bound
        b0, b1 = xi[hit, 0], xn[hit, 0]
        target = np.copysign(bound, b1)
        out[alive[hit]] = t[alive[hit]] + hi[hit, 0] * (target - b0) / (b1 - b0)
        x[alive] = xn
        t[alive] += hi[:, 0]
        gone = hit | ~np.isfinite(xn).all(axis=1) | (t[alive] >= ESCAPE_HORIZON)
        alive = alive[~gone]
    return out
