"""Friction as a third state of the sideslip EKF, updated only where the data tell it.

States (beta, r, s) with s = mu / mu_ref, the factor on every tyre force (the model's convention,
model/single_track.py); s is a random walk starting at the preset's mu. Observability: in the
linear range of the tyres F_i = s C_i alpha_i, so s trades against the slip angles and any error
of the identified cornering stiffnesses would read as a friction change: the road's friction is
not observable there. Near an axle's peak the force hardly depends on the slip angle (F ~ s D),
and the measured a_y gives s. So s is updated only while an axle is *excited*: its estimated slip
angle is at least ``excitation_slip_ratio`` of the slip angle of its curve's peak (a curve without
a peak, C <= 1, never excites). Where the identification fixed the curve's shape by priors the
peak lies beyond the identified data, so an excitation then also means leaving what the data
covered, and the estimate rests on the prior shape (docs/real_run.md). Otherwise s is held as a known parameter (its Jacobian columns are zero, so beta and r
are filtered exactly as by :class:`.estimator.SideslipEstimator`) and its variance grows by the
process noise. mu is reported with its 1-sigma while that is at most ``max_reported_stddev``
after an excitation; otherwise it is NaN with status :attr:`FrictionStatus.UNOBSERVABLE`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..model.params import ModelParams
from .estimator import (EstimatorSettings, EstimatorStatus, FrictionStatus, SideslipEstimate,
                        SideslipEstimator)
from .tyrefit import peak_slip_angle

__all__ = ["FrictionSettings", "FrictionEstimator"]


@dataclass(frozen=True)
class FrictionSettings:
    """Settings of the friction state (mu in the preset's units, -)."""

    process_stddev: float = 0.02
    """Random-walk density of s = mu / mu_ref [1/sqrt(s)]."""
    initial_stddev: float = 0.3
    """1-sigma of s before any excitation [-]."""
    excitation_slip_ratio: float = 0.9
    """An axle informs s while |alpha| >= this x its peak slip angle [-] (near its peak)."""
    max_reported_stddev: float = 0.1
    """mu is reported while its 1-sigma is at most this [-]."""
    min_scale: float = 0.05
    """Lower clamp of s [-]."""


def _diag(a: float, b: float, c: float) -> list[list[float]]:
    return [[a, 0.0, 0.0], [0.0, b, 0.0], [0.0, 0.0, c]]


def _propagate(a: tuple, p: list[list[float]], q: tuple) -> list[list[float]]:
    """A P A^T + diag(q) on 3x3 nested lists (Python floats: numpy's per-call overhead on 3x3
    dominates, as in the 2-state filter)."""
    ap = [[sum(a[i][k] * p[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    out = [[sum(ap[i][k] * a[j][k] for k in range(3)) for j in range(3)] for i in range(3)]
    for i in range(3):
        out[i][i] += q[i]
    return out


class FrictionEstimator(SideslipEstimator):
    """:class:`SideslipEstimator` with the friction scale s as a third state (module docstring)."""

    def __init__(self, params: ModelParams, settings: EstimatorSettings = EstimatorSettings(),
                 friction: FrictionSettings = FrictionSettings()):
        super().__init__(params, settings)
        self.friction = friction
        self._mu_ref = params.road.mu_ref
        self._s0 = self._s
        k = friction.excitation_slip_ratio
        self._gate = (k * peak_slip_angle(self._tf), k * peak_slip_angle(self._tr))
        self._big = _diag(0.0, 0.0, friction.initial_stddev ** 2)
        self._informed = False
        self.excited = False
        """Whether the last step updated s (an axle near its peak)."""

    # -- the 3x3 covariance replaces the parent's three entries ---------------------------

    def _restart(self, delta: float, v: float, r_meas: float) -> None:
        super()._restart(delta, v, r_meas)
        pss = self._big[2][2]  # the road did not change: s and its variance are kept
        if not (math.isfinite(self._s) and math.isfinite(pss)):
            self._s, pss = self._s0, self.friction.initial_stddev ** 2
        self._big = _diag(self._p[0], self._p[2], pss)

    def _grow(self, dt: float) -> None:
        st = self.settings
        for i, q in enumerate((st.sideslip_process_stddev, st.yaw_rate_process_stddev,
                               self.friction.process_stddev)):
            self._big[i][i] += q * q * dt

    def _finite_covariance(self) -> bool:
        return all(math.isfinite(x) for row in self._big for x in row) and math.isfinite(self._s)

    def _excitation(self, delta: float, v: float) -> bool:
        b, r = self._x
        return (abs(b + self._lf * r / v - delta) >= self._gate[0]
                or abs(b - self._lr * r / v) >= self._gate[1])

    def _predict(self, dt: float, delta: float, v: float) -> None:
        st = self.settings
        self.excited = self._excitation(delta, v)
        n = max(1, int(math.ceil(dt / st.max_substep - 1e-9)))
        h = dt / n
        m, iz, lf, lr, cd = self._m, self._iz, self._lf, self._lr, math.cos(delta)
        q = (st.sideslip_process_stddev ** 2 * h, st.yaw_rate_process_stddev ** 2 * h,
             self.friction.process_stddev ** 2 * h)
        for _ in range(n):
            b, r = self._x
            ff, dff, fr, dfr = self._forces(b, r, delta, v)
            s = self._s
            ex = h if self.excited else 0.0
            a = ((1.0 + h * (dff * cd + dfr) / (m * v),
                  h * ((dff * cd * lf - dfr * lr) / (m * v * v) - 1.0), ex * (ff * cd + fr) / (m * v * s)),
                 (h * (lf * dff * cd - lr * dfr) / iz, 1.0 + h * (lf * lf * dff * cd + lr * lr * dfr) / (iz * v),
                  ex * (lf * ff * cd - lr * fr) / (iz * s)),
                 (0.0, 0.0, 1.0))
            self._big = _propagate(a, self._big, q)
            self._x = [b + h * ((ff * cd + fr) / (m * v) - r), r + h * (lf * ff * cd - lr * fr) / iz]

    def _update3(self, z: float, pred: float, hrow: tuple, var: float) -> None:
        big = self._big
        ph = [sum(big[i][j] * hrow[j] for j in range(3)) for i in range(3)]
        s_inn = sum(hrow[i] * ph[i] for i in range(3)) + var
        k = [x / s_inn for x in ph]
        innov = z - pred
        self.innovation_cost += innov * innov / s_inn + math.log(s_inn)
        self._x = [self._x[0] + k[0] * innov, self._x[1] + k[1] * innov]
        self._s = max(self._s + k[2] * innov, self.friction.min_scale)
        new = [[big[i][j] - k[i] * ph[j] for j in range(3)] for i in range(3)]
        self._big = [[0.5 * (new[i][j] + new[j][i]) for j in range(3)] for i in range(3)]

    def _correct(self, delta: float, v: float, r_meas: float, ay_meas: float) -> bool:
        st = self.settings
        b0, r0 = self._x
        used = 0
        if math.isfinite(ay_meas):
            ff, dff, fr, dfr = self._forces(b0, r0, delta, v)
            cd = math.cos(delta)
            pred = (ff * cd + fr) / self._m
            hrow = ((dff * cd + dfr) / self._m,
                    (dff * cd * self._lf - dfr * self._lr) / (self._m * v),
                    pred / self._s if self.excited else 0.0)
            self._update3(ay_meas, pred, hrow, st.lateral_acceleration_stddev ** 2)
            used += 1
        if math.isfinite(r_meas):
            self._update3(r_meas, self._x[1], (0.0, 1.0, 0.0), st.yaw_rate_stddev ** 2)
            used += 1
        self._informed |= self.excited
        return used == 2

    def _estimate(self, status: EstimatorStatus) -> SideslipEstimate:
        big = self._big
        mu_sd = math.sqrt(max(big[2][2], 0.0)) * self._mu_ref
        known = self._informed and mu_sd <= self.friction.max_reported_stddev
        fstatus = FrictionStatus.ESTIMATED if known else FrictionStatus.UNOBSERVABLE
        nan = math.nan
        return SideslipEstimate(
            self._x[0], math.sqrt(max(big[0][0], 0.0)) * self.settings.sideslip_stddev_scale,
            self._x[1], math.sqrt(max(big[1][1], 0.0)),
            self._s * self._mu_ref if known else nan, status, mu_sd if known else nan, fstatus,
            self._ax_used)
