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
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..analysis.branches import BoundaryType
from ..analysis.fold_normal_form import fold_exit_time, fold_normal_form
from ..model.params import ModelParams
from ..model.single_track import jacobian, rhs

__all__ = ["FOLD_COLUMNS", "fold_piece_table", "escape_table", "ESCAPE_STATES",
           "ESCAPE_MAX_SCALED_YAW_RATE", "ESCAPE_STEP", "ESCAPE_HORIZON"]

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
                 speeds: int, speed_min: float, speed_max: float, bound: float,
                 map_fn: Callable[[Callable, list], list] | None = None
                 ) -> dict[str, NDArray[np.float64]]:
    """Time [s, reference road] to |beta| = ``bound`` under held inputs on a grid of
    (|delta|, V_eff, beta, psi): arrays escape_delta, escape_speed, escape_beta, escape_psi and
    escape_time (shape of the four, +inf where the bound is not reached within
    ESCAPE_HORIZON), |delta| every ``steering_step`` [rad], ``speeds`` geometric speeds
    [m/s]. One vectorised RK4 integration of every grid state per speed (~30 CPU-s for
    31 x 16 inputs); ``map_fn(fn, tasks)`` (default: the built-in map, serially) runs the
    speeds, e.g. in a process pool. The online path interpolates the table
    (region/prediction.py :class:`EscapeTable`)."""
    p = params.with_mu(params.road.mu_ref)
    n_d = max(int(round(max_steering_angle / steering_step)) + 1, 2)
    axes = (np.linspace(0.0, max_steering_angle, n_d),
            np.geomspace(speed_min, speed_max, max(speeds, 2)),
            np.linspace(-bound, bound, ESCAPE_STATES),
            np.linspace(-ESCAPE_MAX_SCALED_YAW_RATE, ESCAPE_MAX_SCALED_YAW_RATE, ESCAPE_STATES))
    tasks = [_EscapeTask(p, axes[0], float(v), axes[2], axes[3], bound) for v in axes[1]]
    per_speed = (map_fn or (lambda fn, ts: list(map(fn, ts))))(_escape_task, tasks)
    return {"escape_delta": axes[0], "escape_speed": axes[1], "escape_beta": axes[2],
            "escape_psi": axes[3], "escape_time": np.stack(per_speed, axis=1)}


@dataclass(frozen=True)
class _EscapeTask:
    """One speed of the escape table (picklable, for a process pool)."""

    params: ModelParams
    deltas: NDArray[np.float64]
    speed: float
    betas: NDArray[np.float64]
    psis: NDArray[np.float64]
    bound: float


def _escape_task(task: _EscapeTask) -> NDArray[np.float64]:
    """Escape times at one speed, shape (deltas, betas, psis)."""
    d, b, psi = (a.ravel() for a in np.meshgrid(task.deltas, task.betas, task.psis,
                                                 indexing="ij"))
    v = np.full(d.size, task.speed)
    times = np.empty(d.size)
    wheelbase = task.params.vehicle.wheelbase
    for a in range(0, times.size, _ESCAPE_CHUNK):
        sl = slice(a, a + _ESCAPE_CHUNK)
        x = np.stack([b[sl], psi[sl] * v[sl] / wheelbase], -1)
        times[sl] = _escape_times(task.params, d[sl], v[sl], x, task.bound)
    return times.reshape(task.deltas.size, task.betas.size, task.psis.size)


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
