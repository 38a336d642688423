"""Online sideslip estimator: an extended Kalman filter on the preset's single-track model.

States x = (beta [rad], r [rad/s]); inputs delta [rad] and V_x [m/s]; measurements the yaw rate
r [rad/s] and the lateral acceleration a_y = (F_yf cos(delta) + F_yr) / m [m/s^2], both tyre forces
from the preset's Pacejka curves at its friction, each times its axle's combined-slip factor
1 - c_i |a_x| (:mod:`.combined`; c_i from the identification, 0 = off) at the current longitudinal
acceleration: the measured a_x when given, else a causal low-passed dV_x/dt. The a_y measurement is what makes beta
observable: it fixes the axle forces, and the tyre curves turn forces into slip angles.

Strictly causal: :meth:`SideslipEstimator.step` uses the current and earlier samples only.
Per step: Euler prediction in substeps of at most ``max_substep`` with the exact model Jacobian,
then sequential scalar updates with each finite measurement. All arithmetic is on Python floats
(2 states: numpy's per-call overhead would dominate; measured ~10x slower per step).

Statuses (never a silent NaN): a missing measurement -> ``PREDICT_ONLY``; a missing delta or V_x
-> ``HOLD`` (state kept, covariance grown by the process noise); V_x below ``min_speed`` ->
``LOW_SPEED`` (the kinematic sideslip, uncertainty reset); the first sample, a time step that is
not positive or longer than ``max_step``, or a non-finite internal state -> ``RESET``; non-finite
time before any estimate -> ``INVALID`` with NaN outputs. A saturated tyre gives a small force
slope, so the a_y measurement informs beta less and its variance grows: the filter stays finite;
beta is clamped to +-``max_sideslip_angle`` (status ``CLAMPED``).

This filter does not estimate friction (``friction_coefficient`` NaN, status
:attr:`FrictionStatus.NOT_ESTIMATED`); :class:`.friction.FrictionEstimator` adds it as a third
state, observable only while an axle works near its peak.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass

import numpy as np

from ..model.params import ModelParams
from ..model.single_track import tyre_jet_scalar
from .combined import combined_slip_factor

__all__ = ["EstimatorStatus", "FrictionStatus", "EstimatorSettings", "SideslipEstimate", "SideslipEstimator",
           "EstimatorSlot", "EstimateTrace", "run_estimator"]

NAN = math.nan


class EstimatorStatus(enum.Enum):
    """What the estimator did with one sample."""

    OK = "ok"
    PREDICT_ONLY = "predict_only"
    HOLD = "hold"
    LOW_SPEED = "low_speed"
    RESET = "reset"
    CLAMPED = "clamped"
    INVALID = "invalid"


class FrictionStatus(enum.Enum):
    """What an estimate says about friction."""

    NOT_ESTIMATED = "not_estimated"
    """This filter has no friction state (NaN)."""
    UNOBSERVABLE = "unobservable"
    """No axle has worked near its peak recently enough: the data do not tell mu (NaN)."""
    ESTIMATED = "estimated"
    """mu and its 1-sigma are reported."""


@dataclass(frozen=True)
class EstimatorSettings:
    """Noise levels and guards of the estimator (SI units; the preset's ``estimator`` section)."""

    sideslip_process_stddev: float = 0.02
    """Process noise density of beta [rad / sqrt(s)]."""
    yaw_rate_process_stddev: float = 0.1
    """Process noise density of r [rad/s / sqrt(s)]."""
    yaw_rate_stddev: float = 0.005
    """Yaw-rate measurement noise [rad/s]."""
    lateral_acceleration_stddev: float = 1.0
    """Lateral-acceleration measurement noise [m/s^2] (sensor noise plus roll, bank, placement)."""
    initial_sideslip_stddev: float = 0.05
    """Uncertainty of beta at a (re)start [rad]."""
    initial_yaw_rate_stddev: float = 0.05
    """Uncertainty of r at a (re)start [rad/s]."""
    sideslip_stddev_scale: float = 1.0
    """Factor on the reported beta uncertainty (calibrated on tuning data) [-]."""
    min_speed: float = 3.0
    """Below this V_x the kinematic sideslip is reported [m/s]."""
    max_step: float = 0.5
    """A longer time step restarts the filter [s]."""
    max_substep: float = 0.01
    """Longest Euler prediction substep [s]."""
    max_sideslip_angle: float = 0.5
    """|beta| clamp [rad]."""
    front_combined_slip: float = 0.0
    """Front combined-slip coefficient c_f [s^2/m] (identified; 0: off)."""
    rear_combined_slip: float = 0.0
    """Rear combined-slip coefficient c_r [s^2/m] (identified; 0: off)."""
    longitudinal_acceleration_time_constant: float = 0.05
    """Low-pass time constant of dV_x/dt, the a_x used when none is measured [s]."""

    def to_dict(self) -> dict[str, float]:
        """Plain dict (the preset's ``estimator`` section)."""
        return {k: float(getattr(self, k)) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class SideslipEstimate:
    """The estimate after one sample."""

    sideslip_angle: float
    """beta [rad]."""
    sideslip_angle_stddev: float
    """1-sigma of beta [rad] (times ``sideslip_stddev_scale``)."""
    yaw_rate: float
    """r [rad/s]."""
    yaw_rate_stddev: float
    """1-sigma of r [rad/s]."""
    friction_coefficient: float
    """mu estimate [-]; NaN: not estimated or unobservable (``friction_status`` says which)."""
    status: EstimatorStatus
    friction_coefficient_stddev: float = NAN
    """1-sigma of mu [-] (NaN with the estimate)."""
    friction_status: FrictionStatus = FrictionStatus.NOT_ESTIMATED
    longitudinal_acceleration: float = NAN
    """a_x the combined-slip factors used at this step [m/s^2]: the measured one, else the
    low-passed dV_x/dt; NaN when no prediction ran (reset, low speed, hold)."""


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class SideslipEstimator:
    """Causal EKF of (beta, r); call :meth:`step` once per sample, in time order."""

    def __init__(self, params: ModelParams, settings: EstimatorSettings = EstimatorSettings()):
        veh = params.vehicle
        self._m, self._iz = veh.mass, veh.yaw_inertia
        self._lf, self._lr = veh.front_axle_distance, veh.rear_axle_distance
        self._tf, self._tr = params.tyre_front, params.tyre_rear
        self._s = params.road.mu / params.road.mu_ref
        self.settings = settings
        self._t = NAN
        self._kf = self._kr = 1.0  # combined-slip factors of the current step
        self._v_prev, self._ax_filtered = NAN, 0.0
        self._ax_used = NAN  # a_x of the factors at the last step (reported)
        self._x = [0.0, 0.0]
        self._p = [0.0, 0.0, 0.0]  # P11, P12, P22
        self.innovation_cost = 0.0
        """Sum over all updates of nu^2 / S + ln S (twice the negative log-likelihood of the
        innovations, up to a constant): what a prediction-error identification minimises."""

    # -- model -------------------------------------------------------------------------------

    def _forces(self, beta: float, r: float, delta: float, v: float):
        """Axle forces and slopes (F_f, dF_f, F_r, dF_r) [N, N/rad] at friction scale s and the
        step's combined-slip factors."""
        ff, dff = tyre_jet_scalar(self._tf, beta + self._lf * r / v - delta, 1)
        fr, dfr = tyre_jet_scalar(self._tr, beta - self._lr * r / v, 1)
        sf, sr = self._s * self._kf, self._s * self._kr
        return sf * ff, sf * dff, sr * fr, sr * dfr

    def _longitudinal(self, dt: float, v: float, ax_meas: float) -> None:
        """Set the step's combined-slip factors from the measured a_x, else from dV_x/dt."""
        st = self.settings
        if math.isfinite(ax_meas):
            ax = ax_meas
        else:
            dv = (v - self._v_prev) / dt if math.isfinite(self._v_prev) else 0.0
            gain = min(dt / st.longitudinal_acceleration_time_constant, 1.0)
            self._ax_filtered += gain * (dv - self._ax_filtered)
            ax = self._ax_filtered
        self._v_prev, self._ax_used = v, ax
        self._kf = combined_slip_factor(st.front_combined_slip, ax)
        self._kr = combined_slip_factor(st.rear_combined_slip, ax)

    def _predict(self, dt: float, delta: float, v: float) -> None:
        st = self.settings
        n = max(1, int(math.ceil(dt / st.max_substep - 1e-9)))
        h = dt / n
        m, iz, lf, lr = self._m, self._iz, self._lf, self._lr
        cd = math.cos(delta)
        qb, qr = st.sideslip_process_stddev ** 2 * h, st.yaw_rate_process_stddev ** 2 * h
        for _ in range(n):
            b, r = self._x
            ff, dff, fr, dfr = self._forces(b, r, delta, v)
            f1 = (ff * cd + fr) / (m * v) - r
            f2 = (lf * ff * cd - lr * fr) / iz
            j11 = (dff * cd + dfr) / (m * v)
            j12 = (dff * cd * lf - dfr * lr) / (m * v * v) - 1.0
            j21 = (lf * dff * cd - lr * dfr) / iz
            j22 = (lf * lf * dff * cd + lr * lr * dfr) / (iz * v)
            a11, a12, a21, a22 = 1.0 + h * j11, h * j12, h * j21, 1.0 + h * j22
            p11, p12, p22 = self._p
            # P <- A P A^T + Q
            t11, t12 = a11 * p11 + a12 * p12, a11 * p12 + a12 * p22
            t21, t22 = a21 * p11 + a22 * p12, a21 * p12 + a22 * p22
            self._p = [t11 * a11 + t12 * a12 + qb, t11 * a21 + t12 * a22,
                       t21 * a21 + t22 * a22 + qr]
            self._x = [b + h * f1, r + h * f2]

    def _update(self, z: float, pred: float, h1: float, h2: float, var: float) -> None:
        p11, p12, p22 = self._p
        ph1, ph2 = p11 * h1 + p12 * h2, p12 * h1 + p22 * h2
        s = h1 * ph1 + h2 * ph2 + var
        k1, k2 = ph1 / s, ph2 / s
        innov = z - pred
        self.innovation_cost += innov * innov / s + math.log(s)
        self._x = [self._x[0] + k1 * innov, self._x[1] + k2 * innov]
        self._p = [p11 - k1 * ph1, p12 - k1 * ph2, p22 - k2 * ph2]

    def _correct(self, delta: float, v: float, r_meas: float, ay_meas: float) -> bool:
        """Sequential updates with the finite measurements; True if both were used."""
        st = self.settings
        b0, r0 = self._x
        used = 0
        if math.isfinite(ay_meas):
            ff, dff, fr, dfr = self._forces(b0, r0, delta, v)
            cd = math.cos(delta)
            h1 = (dff * cd + dfr) / self._m
            h2 = (dff * cd * self._lf - dfr * self._lr) / (self._m * v)
            self._update(ay_meas, (ff * cd + fr) / self._m, h1, h2,
                         st.lateral_acceleration_stddev ** 2)
            used += 1
        if math.isfinite(r_meas):
            self._update(r_meas, self._x[1], 0.0, 1.0, st.yaw_rate_stddev ** 2)
            used += 1
        return used == 2

    # -- public ------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the state: the next sample restarts the filter."""
        self._t = NAN

    def _restart(self, delta: float, v: float, r_meas: float) -> None:
        st = self.settings
        r0 = r_meas if math.isfinite(r_meas) else 0.0
        self._x = [self._kinematic(delta, v), r0]
        self._v_prev, self._ax_filtered, self._ax_used = v, 0.0, NAN
        self._p = [st.initial_sideslip_stddev ** 2, 0.0, st.initial_yaw_rate_stddev ** 2]

    def _grow(self, dt: float) -> None:
        """Covariance growth by the process noise alone (inputs missing)."""
        st = self.settings
        p11, p12, p22 = self._p
        self._p = [p11 + st.sideslip_process_stddev ** 2 * dt, p12,
                   p22 + st.yaw_rate_process_stddev ** 2 * dt]

    def _finite_covariance(self) -> bool:
        return _finite(*self._p)

    def _kinematic(self, delta: float, v: float) -> float:
        if not math.isfinite(delta):
            return 0.0
        return math.atan(self._lr * math.tan(delta) / (self._lf + self._lr))

    def _estimate(self, status: EstimatorStatus) -> SideslipEstimate:
        p11, _, p22 = self._p
        return SideslipEstimate(self._x[0],
                                math.sqrt(max(p11, 0.0)) * self.settings.sideslip_stddev_scale,
                                self._x[1], math.sqrt(max(p22, 0.0)), NAN, status,
                                longitudinal_acceleration=self._ax_used)

    def step(self, t: float, steering_angle: float, longitudinal_speed: float, yaw_rate: float,
             lateral_acceleration: float, longitudinal_acceleration: float = NAN
             ) -> SideslipEstimate:
        """Take one sample (t [s], delta [rad], V_x [m/s], r [rad/s], a_y [m/s^2], a_x [m/s^2];
        NaN = missing; without a_x the combined-slip factors use dV_x/dt) and return the
        estimate at t."""
        st = self.settings
        d, v = float(steering_angle), float(longitudinal_speed)
        r_m, ay_m = float(yaw_rate), float(lateral_acceleration)
        t = float(t)
        if not math.isfinite(t):
            if not math.isfinite(self._t):
                return SideslipEstimate(NAN, NAN, NAN, NAN, NAN, EstimatorStatus.INVALID)
            return self._estimate(EstimatorStatus.INVALID)
        dt = t - self._t
        fresh = not (dt > 0.0 and dt <= st.max_step)  # also true when self._t is NaN
        self._t = t
        if _finite(d, v) and v < st.min_speed:
            self._restart(d, v, r_m)
            return self._estimate(EstimatorStatus.LOW_SPEED)
        if fresh:
            self._restart(d, v, r_m)
            return self._estimate(EstimatorStatus.RESET)
        if not _finite(d, v):
            self._grow(dt)
            self._ax_used = NAN
            return self._estimate(EstimatorStatus.HOLD)
        self._longitudinal(dt, v, float(longitudinal_acceleration))
        self._predict(dt, d, v)
        both = self._correct(d, v, r_m, ay_m)
        if not (_finite(*self._x) and self._finite_covariance()):
            self._restart(d, v, r_m)
            return self._estimate(EstimatorStatus.RESET)
        if abs(self._x[0]) > st.max_sideslip_angle:
            self._x[0] = math.copysign(st.max_sideslip_angle, self._x[0])
            return self._estimate(EstimatorStatus.CLAMPED)
        return self._estimate(EstimatorStatus.OK if both else EstimatorStatus.PREDICT_ONLY)



class EstimatorSlot:
    """The input layer's estimator slot (inputs/layer.SideslipEstimator) over one filter; keeps
    its last estimate. Used by the estimator node and by ``vehstab scan`` of other stacks' logs."""

    def __init__(self, estimator: SideslipEstimator) -> None:
        self.estimator = estimator
        self.last: SideslipEstimate | None = None

    def __call__(self, steering_angle: float, longitudinal_speed: float, yaw_rate: float,
                 lateral_acceleration: float, stamp: float, *,
                 longitudinal_acceleration: float = math.nan) -> tuple[float, float]:
        """One filter step; (beta [rad], its 1-sigma [rad])."""
        self.last = self.estimator.step(stamp, steering_angle, longitudinal_speed, yaw_rate,
                                        lateral_acceleration, longitudinal_acceleration)
        return self.last.sideslip_angle, self.last.sideslip_angle_stddev


@dataclass(frozen=True)
class EstimateTrace:
    """The estimator's output for every row of a log (arrays of the log's length)."""

    t: np.ndarray
    sideslip_angle: np.ndarray
    sideslip_angle_stddev: np.ndarray
    friction_coefficient: np.ndarray
    status: tuple[EstimatorStatus, ...]
    step_seconds: np.ndarray
    """Wall time of each :meth:`SideslipEstimator.step` call [s] (time.perf_counter)."""
    friction_coefficient_stddev: np.ndarray | None = None
    """1-sigma of mu [-] (NaN where not reported)."""
    friction_status: tuple[FrictionStatus, ...] = ()


def run_estimator(params: ModelParams, settings: EstimatorSettings, t, steering_angle,
                  longitudinal_speed, yaw_rate, lateral_acceleration,
                  longitudinal_acceleration=None, estimator: SideslipEstimator | None = None
                  ) -> EstimateTrace:
    """Run a fresh :class:`SideslipEstimator` (or the fresh ``estimator`` given, e.g. a
    :class:`.friction.FrictionEstimator`) over arrays of samples, one step per row, in order
    (``longitudinal_acceleration`` None: not measured)."""
    est = SideslipEstimator(params, settings) if estimator is None else estimator
    n = len(t)
    mu_sd, mu_status = np.empty(n), []
    ax = np.full(n, NAN) if longitudinal_acceleration is None else longitudinal_acceleration
    beta, sd, mu, wall = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    status = []
    clock = time.perf_counter
    rows = zip(np.asarray(t, float).tolist(), np.asarray(steering_angle, float).tolist(),
               np.asarray(longitudinal_speed, float).tolist(), np.asarray(yaw_rate, float).tolist(),
               np.asarray(lateral_acceleration, float).tolist(), np.asarray(ax, float).tolist())
    for i, row in enumerate(rows):
        t0 = clock()
        e = est.step(*row)
        wall[i] = clock() - t0
        beta[i], sd[i], mu[i] = e.sideslip_angle, e.sideslip_angle_stddev, e.friction_coefficient
        mu_sd[i] = e.friction_coefficient_stddev
        status.append(e.status)
        mu_status.append(e.friction_status)
    return EstimateTrace(np.asarray(t, float), beta, sd, mu, tuple(status), wall, mu_sd,
                         tuple(mu_status))
