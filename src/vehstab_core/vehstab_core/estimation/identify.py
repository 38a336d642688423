"""Identify a car's lumped axle tyres from a driving log with a measured sideslip angle.

Method (docs/real_run.md states it with its assumptions):

1. Rows with V_x below ``min_speed`` and with |a_x| above ``max_longitudinal_acceleration`` are
   excluded (load transfer and combined slip are not in the single-track model) and counted.
2. Every channel is smoothed by one zero-phase Savitzky-Golay filter (quadratic, window
   ``smoothing_window``), which also gives the yaw acceleration dr/dt: a smoothed, non-causal
   derivative (identification is offline).
3. Axle forces from the rigid body: m a_y = F_f cos(delta) + F_r and I_z dr/dt = l_f F_f cos(delta)
   - l_r F_r, so F_f cos(delta) = (l_r m a_y + I_z dr/dt) / L and F_r = (l_f m a_y - I_z dr/dt) / L.
   The measured a_y stands for V_x (dbeta/dt + r); I_z sets the front/rear split.
4. Slip angles from the measured beta, r, delta and V_x (model/single_track.py's definitions).
5. Per axle, a robust Pacejka fit (:mod:`.tyrefit`), with a combined-slip coefficient c
   (:mod:`.combined`: the curve shrinks by 1 - c |a_x| while the axle brakes or drives) when the
   log has a_x and ``combined_slip`` is on. The free four-coefficient fit is kept only if
   its peak lies inside the data (peak slip below the 99.5th percentile of |alpha|) and C and E
   are not at their bounds; otherwise C and E are fixed to the priors and B, D fitted.
6. Block-bootstrap 95 % intervals of peak force and slip; the friction level the data reach.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray
from scipy.signal import savgol_filter

from ..errors import InputError
from ..model.params import G, ModelParams, Road, Tyre, Vehicle
from ..model.single_track import tyre_force, tyre_peak_force
from .logdata import DrivingLog
from .combined import combined_slip_factor
from .estimator import EstimatorSettings
from .tyrefit import (FitMode, FitSettings, PeakInterval, TyrePriors, bootstrap_peaks,
                      combined_coefficient, fit_tyre, peak_slip_angle)

__all__ = ["IdentifyOptions", "AxleSamples", "AxleFit", "Identification", "axle_samples",
           "fit_axle", "identify", "with_yaw_inertia"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class IdentifyOptions:
    """Settings of the identification (SI units)."""

    min_speed: float = 5.0
    """Rows with V_x below this are excluded [m/s]."""
    max_longitudinal_acceleration: float = 4.0
    """Rows with |a_x| above this are excluded [m/s^2] (load transfer, combined slip)."""
    smoothing_window: float = 0.21
    """Savitzky-Golay window [s] of the smoothing and of the yaw-acceleration derivative."""
    priors: TyrePriors = field(default_factory=TyrePriors)
    fit: FitSettings = field(default_factory=FitSettings)
    bootstrap_replicates: int = 100
    """Block-bootstrap replicates per axle (0: no intervals)."""
    bootstrap_block: float = 2.0
    """Bootstrap block length [s]."""
    min_rows: int = 300
    """Fewest usable rows."""
    min_slip_range: float = 0.015
    """Each axle's 99.5th percentile of |alpha| must reach this [rad] (excitation)."""
    combined_slip: bool = True
    """Fit each axle's combined-slip coefficient (needs a_x in the log; else c = 0)."""
    seed: int = 0


@dataclass(frozen=True)
class AxleSamples:
    """The usable rows of a log as axle slip angles and forces."""

    t: Array
    alpha_front: Array
    alpha_rear: Array
    force_front: Array
    """F_yf [N] (the axle's own force, cos(delta) divided out)."""
    force_rear: Array
    lateral_acceleration: Array
    rows_total: int
    rows_low_speed: int
    """Rows excluded for V_x < min_speed."""
    rows_high_ax: int
    """Rows excluded for |a_x| > max_longitudinal_acceleration (and not for speed)."""
    longitudinal_acceleration: Array | None = None
    """Smoothed a_x of the rows [m/s^2]; None when the log has none."""


@dataclass(frozen=True)
class AxleFit:
    """One axle's identified curve and its fit report."""

    tyre: Tyre
    mode: FitMode
    rms_residual: float
    """RMS force residual [N]."""
    slip_min: float
    slip_max: float
    slip_abs_p995: float
    """99.5th percentile of |alpha| [rad]: how far the data reach."""
    peak_force: float
    """Peak |F| of the fitted curve [N]."""
    peak_slip: float
    """Slip angle of the peak [rad] (inf if none)."""
    interval: PeakInterval | None
    free_fit: Tyre
    """The four-coefficient fit, kept for the report even when the priors were used."""
    free_rejected_reason: str
    """Why the free fit was not used ("" if it was)."""
    combined_slip: float = 0.0
    """Combined-slip coefficient c [s^2/m] (:mod:`.combined`; 0: not fitted)."""

    def to_dict(self) -> dict:
        """Plain dict for JSON."""
        out = {"b": self.tyre.b, "c": self.tyre.c, "d": self.tyre.d, "e": self.tyre.e,
               "mode": self.mode.value, "rms_residual_n": self.rms_residual,
               "slip_range_rad": [self.slip_min, self.slip_max],
               "slip_abs_p995_rad": self.slip_abs_p995, "peak_force_n": self.peak_force,
               "peak_slip_rad": self.peak_slip, "combined_slip_s2_per_m": self.combined_slip,
               "free_fit": {"b": self.free_fit.b, "c": self.free_fit.c, "d": self.free_fit.d,
                            "e": self.free_fit.e},
               "free_fit_rejected": self.free_rejected_reason}
        if self.interval is not None:
            i = self.interval
            out["peak_force_ci95_n"] = [i.peak_force_low, i.peak_force_high]
            out["peak_slip_ci95_rad"] = [i.peak_slip_low, i.peak_slip_high]
            out["bootstrap"] = {"replicates": i.samples, "block_rows": i.block_length}
        return out


@dataclass(frozen=True)
class Identification:
    """The identified model and everything the fit report says."""

    params: ModelParams
    front: AxleFit
    rear: AxleFit
    samples: AxleSamples
    friction_reached: float
    """99.5th percentile of |a_y| / g over the usable rows [-]: a lower bound of the road's mu."""
    friction_implied: float
    """(peak F_f + peak F_r) / (m g) of the fitted curves [-] (rests on the priors if used)."""
    options: IdentifyOptions

    def filter_settings(self, base: EstimatorSettings = EstimatorSettings()) -> EstimatorSettings:
        """``base`` with the identified combined-slip coefficients (what the estimator needs
        besides the preset's model)."""
        return replace(base, front_combined_slip=self.front.combined_slip,
                       rear_combined_slip=self.rear.combined_slip)


def _sample_period(t: Array, source: str) -> float:
    dt = np.diff(t)
    med = float(np.median(dt))
    if np.max(np.abs(dt - med)) > 0.01 * med:
        k = int(np.argmax(np.abs(dt - med)))
        raise InputError(f"{source}: identification needs uniformly sampled rows; step of "
                         f"{dt[k]:g} s at rows {k}-{k + 1} (median {med:g} s)")
    return med


def axle_samples(log: DrivingLog, vehicle: Vehicle, options: IdentifyOptions = IdentifyOptions()
                 ) -> AxleSamples:
    """Usable rows as axle slip angles and forces (steps 1-4 of the module docstring)."""
    if log.sideslip_angle is None:
        raise InputError(f"{log.source}: no measured sideslip column (sideslip_angle_reference or "
                         "sideslip_angle); without one use estimation.joint.identify_joint "
                         "(what `vehstab identify` does)")
    dt = _sample_period(log.t, log.source)
    win = int(round(options.smoothing_window / dt)) | 1
    if log.size < max(win + 2, options.min_rows):
        raise InputError(f"{log.source}: too little data: {log.size} rows, needs at least "
                         f"{max(win + 2, options.min_rows)}")

    def smooth(x: Array, deriv: int = 0) -> Array:
        return savgol_filter(x, win, 2, deriv=deriv, delta=dt)

    delta, v = smooth(log.steering_angle), smooth(log.longitudinal_speed)
    r, r_dot = smooth(log.yaw_rate), smooth(log.yaw_rate, 1)
    ay, beta = smooth(log.lateral_acceleration), smooth(log.sideslip_angle)
    ax = None if log.longitudinal_acceleration is None else smooth(log.longitudinal_acceleration)
    m, iz = vehicle.mass, vehicle.yaw_inertia
    lf, lr, wb = vehicle.front_axle_distance, vehicle.rear_axle_distance, vehicle.wheelbase
    low = log.longitudinal_speed < options.min_speed
    high = np.zeros_like(low) if log.longitudinal_acceleration is None else \
        (np.abs(log.longitudinal_acceleration) > options.max_longitudinal_acceleration) & ~low
    keep = ~low & ~high
    if keep.sum() < options.min_rows:
        raise InputError(f"{log.source}: too little usable data: {int(keep.sum())} rows after "
                         f"excluding {int(low.sum())} with V_x < {options.min_speed:g} m/s and "
                         f"{int(high.sum())} with |a_x| > "
                         f"{options.max_longitudinal_acceleration:g} m/s^2; needs "
                         f"{options.min_rows}")
    vk = np.where(keep, v, 1.0)
    ff = (lr * m * ay + iz * r_dot) / wb / np.cos(delta)
    fr = (lf * m * ay - iz * r_dot) / wb
    af = beta + lf * r / vk - delta
    ar = beta - lr * r / vk
    return AxleSamples(t=log.t[keep], alpha_front=af[keep], alpha_rear=ar[keep],
                       force_front=ff[keep], force_rear=fr[keep], lateral_acceleration=ay[keep],
                       rows_total=log.size, rows_low_speed=int(low.sum()),
                       rows_high_ax=int(high.sum()),
                       longitudinal_acceleration=None if ax is None else ax[keep])


def _free_rejection(tyre: Tyre, reach: float) -> str:
    if tyre.c <= 0.5 + 1e-3 or tyre.c >= 1.99 - 1e-3:
        return f"C at its bound ({tyre.c:.3f})"
    if tyre.e >= 0.99 - 1e-3 or tyre.e <= -10.0 + 1e-3:
        return f"E at its bound ({tyre.e:.3f})"
    peak = peak_slip_angle(tyre)
    if not peak <= reach:
        return f"peak slip {peak:.3g} rad beyond the data (99.5 % of |alpha| within {reach:.3g})"
    return ""


def fit_axle(alpha: Array, force: Array, options: IdentifyOptions, dt: float,
             label: str, longitudinal_acceleration: Array | None = None) -> AxleFit:
    """Fit one axle (step 5-6): free fit, checked; else the priors; bootstrap intervals. With
    ``longitudinal_acceleration`` [m/s^2] per sample, the combined-slip coefficient too."""
    reach = float(np.percentile(np.abs(alpha), 99.5))
    if reach < options.min_slip_range:
        raise InputError(f"too little excitation to fit the {label} axle: 99.5 % of its slip "
                         f"angles are within {reach:.4f} rad (needs {options.min_slip_range:g})")
    ax = longitudinal_acceleration
    free, free_x = fit_tyre(alpha, force, FitMode.FREE, options.priors, options.fit,
                            longitudinal_acceleration=ax)
    reason = _free_rejection(free, reach)
    if reason:
        tyre, x = fit_tyre(alpha, force, FitMode.PRIORS, options.priors, options.fit,
                           longitudinal_acceleration=ax)
        mode = FitMode.PRIORS
    else:
        tyre, x, mode = free, free_x, FitMode.FREE
    interval = None
    if options.bootstrap_replicates > 0:
        interval = bootstrap_peaks(alpha, force, mode, options.priors, options.fit, x,
                                   options.bootstrap_replicates,
                                   int(round(options.bootstrap_block / dt)), options.seed, ax)
    c = combined_coefficient(x, mode)
    model = tyre_force(tyre, alpha)
    res = (model if ax is None else combined_slip_factor(c, ax) * model) - force
    return AxleFit(tyre=tyre, mode=mode, rms_residual=float(np.sqrt(np.mean(res ** 2))),
                   slip_min=float(alpha.min()), slip_max=float(alpha.max()), slip_abs_p995=reach,
                   peak_force=tyre_peak_force(tyre), peak_slip=peak_slip_angle(tyre),
                   interval=interval, free_fit=free, free_rejected_reason=reason,
                   combined_slip=c)


def identify(log: DrivingLog, vehicle: Vehicle, options: IdentifyOptions = IdentifyOptions()
             ) -> Identification:
    """Identify both axles' tyres; raises :class:`InputError` for unusable data.

    The preset's road gets mu = mu_ref = the friction level reached (the tyres are the curves of
    this road, so the identification road is the reference road, and its friction is the only
    figure the data give without extrapolation).
    """
    s = axle_samples(log, vehicle, options)
    dt = float(np.median(np.diff(log.t)))
    ax = s.longitudinal_acceleration if options.combined_slip else None
    front = fit_axle(s.alpha_front, s.force_front, options, dt, "front", ax)
    rear = fit_axle(s.alpha_rear, s.force_rear, options, dt, "rear", ax)
    reached = float(np.percentile(np.abs(s.lateral_acceleration), 99.5)) / G
    implied = (front.peak_force + rear.peak_force) / (vehicle.mass * G)
    mu = float(min(max(round(reached, 3), 0.05), 2.0))
    params = ModelParams(vehicle=vehicle, tyre_front=front.tyre, tyre_rear=rear.tyre,
                         road=Road(mu=mu, mu_ref=mu))
    return Identification(params=params, front=front, rear=rear, samples=s,
                          friction_reached=reached, friction_implied=implied, options=options)


def with_yaw_inertia(vehicle: Vehicle, factor: float) -> Vehicle:
    """Copy of ``vehicle`` with I_z scaled by ``factor``."""
    return replace(vehicle, yaw_inertia=vehicle.yaw_inertia * factor)


