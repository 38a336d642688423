r"""Predicted time to loss of control under held inputs (online; see docs/prediction.md).

The pieces from which :func:`~vehstab_core.region.assess.assess` forms ``time_to_loss_s``,
the time [s] until |beta| exceeds the region's loss bound
(header key ``loss_of_control_sideslip_angle``, written from
``vehstab_core.model.loss.LOSS_OF_CONTROL_SIDESLIP_ANGLE``)
if the inputs (delta, V_x, mu) are held:

* just past a fold (no stable equilibrium; the stable segment nearest the input ends in a
  saddle-node): the bottleneck time of the fold's normal form from the state's centre-manifold
  coordinate X0 = <w, x - x*>, [pi/2 - atan(X0 b / sqrt(a b eps))] / sqrt(a b eps), plus the
  tabulated time from the bottleneck's exit to the bound; coefficients interpolated along the
  fold's curve piece at V_eff (``vpiece_fold``, precompute/prediction.py);
* where that leading-order formula does not hold (far past the fold: the ghost's width
  sqrt(a eps / b) or |X0| beyond :data:`NORMAL_FORM_MAX_COORDINATE`, or the state further than
  :data:`NORMAL_FORM_MAX_TRANSVERSE` from the centre direction; past a Hopf point; a state
  outside the basin of its stable equilibrium): the escape table (:class:`EscapeTable`, the
  time to the bound tabulated at precompute on a grid of inputs and states) where its nodes
  agree, else a short integration of the model itself under the held inputs (model/escape.py),
  up to :data:`MAX_PREDICTION_TIME`; +inf if the bound is not reached by then.

The caller decides the cases that converge (a state inside its basin: +inf) and the ones where
nothing is known (no basin data: NaN). A region file without ``vpiece_fold`` (computed before
the prediction existed) gives NaN, never an error. Times are computed on the reference road and
divided by sqrt(mu / mu_ref) (the exact friction scaling).
"""

from __future__ import annotations

import math
from bisect import bisect_right

from ..model.escape import time_to_sideslip_bound
from ..model.planar import PlanarField

__all__ = ["FoldTable", "EscapeTable", "MIX_WEIGHT", "MAX_PREDICTION_TIME",
           "NORMAL_FORM_MAX_COORDINATE",
           "NORMAL_FORM_MAX_TRANSVERSE", "fold_time_to_loss", "integrated_time_to_loss"]

MAX_PREDICTION_TIME = 6.0
"""Longest predicted time [s, reference road]; beyond it the prediction says +inf."""
NORMAL_FORM_MAX_COORDINATE = 0.05
"""Largest ghost width sqrt(a eps / b) and |X0| [rad, scaled state] for which the normal form
is used (bench/time_to_loss.py: 7 % median error still at widths up to 0.1)."""
NORMAL_FORM_MAX_TRANSVERSE = 0.02
"""Largest distance of the state from the centre direction through the fold state [rad, scaled
state]: further away (e.g. spiralling about the unstable focus past a Hopf point) the fold's
ghost does not govern the motion."""
INTEGRATION_STEP = 0.2
"""Largest step of the online integration [s, reference road] (RK4, at most 2 / |tr J| at the
start). Against the 1 ms truth of bench/time_to_loss.py the integrated families err by 0.2-0.3 %
median, 0.5-1.2 % p90 (0.01-0.03 % with the former 0.05 s step, 0.2 s costs a quarter of the
steps; 0.4 s erred 4-8 % p90)."""
SETTLE_RADIUS = 2e-3
"""A state this close to the stable equilibrium [rad, scaled state] converges (+inf)."""


class FoldTable:
    """The ``vpiece_fold`` rows per V_eff piece, as Python lists (hot path: bisect, no numpy)."""

    def __init__(self, arrays: dict, pieces) -> None:
        ptr = arrays["vpiece_ptr"].tolist()
        rows = arrays["vpiece_fold"].tolist()
        self.rows = [rows[a:b] for a, b in zip(ptr[:-1], ptr[1:])]
        self.param = pieces.param

    def at(self, piece: int, v_eff: float) -> list[float] | None:
        """The fold row of ``piece`` at V_eff (linear interpolation), None outside or not a fold."""
        p = self.param[piece]
        if not p[0] <= v_eff <= p[-1] or len(p) < 2:
            return None
        k = min(max(bisect_right(p, v_eff) - 1, 0), len(p) - 2)
        w = (v_eff - p[k]) / (p[k + 1] - p[k])
        lo, hi = self.rows[piece][k], self.rows[piece][k + 1]
        row = [x + w * (y - x) for x, y in zip(lo, hi)]
        return None if math.isnan(row[2]) else row


MIX_WEIGHT = 0.75
"""Where some of a cell's 16 escape-table nodes do not reach the bound, the others' weighted
mean is taken if their interpolation weights sum to at least this [-]; else None (integrate).
bench/time_to_loss.py: 0.75 keeps outside-basin states at 3.7 % median / 12 % p90 and halves
their integrations; 0.5 gave 24 % p90 and three false losses."""


class EscapeTable:
    """The escape table (precompute/prediction.py ``escape_table``) as flat Python lists: the
    time to the bound [s, reference road] on a grid of (|delta|, V_eff, beta, psi = L r / V_eff),
    interpolated multilinearly (V_eff in log scale) where all 16 surrounding nodes reach the
    bound, or the weighted mean of those that do when their weights sum to MIX_WEIGHT; +inf
    where none of them does; None where they disagree more (a basin or a cycle nearby) or the
    query is outside the grid: the caller integrates there."""

    def __init__(self, arrays: dict) -> None:
        self.axes = [arrays[k].tolist() for k in ("escape_delta", "escape_speed",
                                                   "escape_beta", "escape_psi")]
        self.time = arrays["escape_time"].ravel().tolist()
        n = [len(a) for a in self.axes]
        if any(k < 2 for k in n) or len(self.time) != n[0] * n[1] * n[2] * n[3]:
            raise ValueError("escape table: axes and times do not match")
        self.strides = (n[1] * n[2] * n[3], n[2] * n[3], n[3], 1)

    def at(self, delta: float, v_eff: float, beta: float, psi: float) -> float | None:
        """Time to the bound [s, reference road] at the inputs and scaled state, or None."""
        if delta < 0:  # the model is odd: mirror
            delta, beta, psi = -delta, -beta, -psi
        cell = []
        for axis, x, log in zip(self.axes, (delta, v_eff, beta, psi), (False, True, False, False)):
            if not axis[0] <= x <= axis[-1]:
                return None
            k = min(max(bisect_right(axis, x) - 1, 0), len(axis) - 2)
            w = (math.log(x / axis[k]) / math.log(axis[k + 1] / axis[k]) if log
                 else (x - axis[k]) / (axis[k + 1] - axis[k]))
            cell.append((k, w))
        return _multilinear(self.time, self.strides, cell)


def _multilinear(values: list[float], strides: tuple[int, ...], cell: list) -> float | None:
    """Sum over the 16 corners of the cell; +inf if every corner is; if some are, the others'
    weighted mean when their weight reaches MIX_WEIGHT, else None."""
    (i, wi), (j, wj), (k, wk), (m, wm) = cell
    si, sj, sk, _ = strides
    total, infinite, weight = 0.0, 0, 0.0
    for a, fa in ((0, 1.0 - wi), (1, wi)):
        for b, fb in ((0, 1.0 - wj), (1, wj)):
            base = (i + a) * si + (j + b) * sj + k * sk + m
            f = fa * fb
            for off, fc in ((0, (1.0 - wk) * (1.0 - wm)), (1, (1.0 - wk) * wm),
                            (sk, wk * (1.0 - wm)), (sk + 1, wk * wm)):
                t = values[base + off]
                if t == math.inf:
                    infinite += 1
                else:
                    total += f * fc * t
                    weight += f * fc
    if infinite:
        if infinite == 16:
            return math.inf
        return total / weight if weight >= MIX_WEIGHT else None
    return total


def fold_time_to_loss(row: list[float], eps: float, beta: float, r_ref: float,
                      psi_per_r: float) -> float | None:
    """Normal-form time [s, reference road] past a fold; None where it does not hold.

    ``row``: the fold row (FOLD_COLUMNS), ``eps`` = delta - delta* [rad], the state
    (beta [rad], r_ref [rad/s]) on the reference road, ``psi_per_r`` = L / V_eff.
    """
    b_s, r_s, a, b, _, _, w0, w1, exit_time = row
    q = a * b * eps
    if not q > 0 or math.isnan(exit_time):
        return None
    root = math.sqrt(q)
    x0 = w0 * (beta - b_s) + w1 * (r_ref - r_s)
    if root / abs(b) > NORMAL_FORM_MAX_COORDINATE or abs(x0) > NORMAL_FORM_MAX_COORDINATE:
        return None
    tb, tr = beta - b_s - x0 * row[4], r_ref - r_s - x0 * row[5]
    if abs(tb) + psi_per_r * abs(tr) > NORMAL_FORM_MAX_TRANSVERSE:
        return None
    return (0.5 * math.pi - math.atan(x0 * b / root)) / root + exit_time


def integrated_time_to_loss(params, delta: float, v_eff: float, beta: float, r_ref: float,
                            bound: float, equilibrium: tuple[float, float] | None = None
                            ) -> float:
    """Time [s, reference road] to |beta| = bound by integrating the model (held inputs).

    ``equilibrium`` (beta*, r*_ref): the stable equilibrium at the inputs, if any; reaching it
    ends the integration with +inf."""
    field = PlanarField(params, delta, v_eff, params.road.mu_ref)
    settle = None if equilibrium is None else (*equilibrium, SETTLE_RADIUS)
    return time_to_sideslip_bound(field, beta, r_ref, bound, MAX_PREDICTION_TIME,
                                  INTEGRATION_STEP, settle)
