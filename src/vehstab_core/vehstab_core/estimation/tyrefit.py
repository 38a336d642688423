"""Robust fit of one axle's lumped Pacejka curve to (slip angle, lateral force) samples.

F(alpha) = D sin(C atan(B alpha - E (B alpha - atan(B alpha)))) with D < 0 (the model's sign:
the force opposes the slip angle). ``scipy.optimize.least_squares`` with the ``soft_l1`` loss
(scale ``force_scale``), so that the heavy tails of the force residuals (roll, bank, combined
slip that the exclusion leaves in) do not pull the curve. Either all four coefficients are free
(:attr:`FitMode.FREE`), or C and E are fixed to priors and only B and D fitted
(:attr:`FitMode.PRIORS`), used where the data do not reach the axle's peak. With the rows'
longitudinal accelerations given, a combined-slip coefficient c (:mod:`.combined`) is fitted with
the curve: F = k(c, a_x) F_Pacejka(alpha).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq, least_squares

from ..errors import InputError
from ..model.params import Tyre
from ..model.single_track import tyre_force, tyre_peak_force
from .combined import MAX_COEFFICIENT, combined_slip_factor

__all__ = ["FitMode", "TyrePriors", "FitSettings", "peak_slip_angle", "fit_tyre",
           "combined_coefficient", "bootstrap_peaks", "PeakInterval"]

Array = NDArray[np.float64]

# Bounds of the free fit: B [1/rad], C [-], |D| [N], E [-]. C below 2 and E below 1 as the preset
# validation requires; the upper D bound is set per axle from its static load.
_B_BOUNDS = (1.0, 80.0)
_C_BOUNDS = (0.5, 1.99)
_E_BOUNDS = (-10.0, 0.99)


class FitMode(enum.Enum):
    """Which Pacejka coefficients were fitted."""

    FREE = "free"
    """B, C, D and E fitted."""
    PRIORS = "priors"
    """C and E fixed to the priors; B and D fitted."""


@dataclass(frozen=True)
class TyrePriors:
    """Shape priors where an axle's peak is not reached."""

    c: float = 1.3
    """C, shape factor [-]: a typical passenger-car lateral value."""
    e: float = 0.3
    """E, curvature factor [-]: chosen among -1, 0.3 and 0.6 by the tuning part of the public
    run (docs/real_run.md)."""


@dataclass(frozen=True)
class FitSettings:
    """Settings of one robust fit."""

    force_scale: float = 300.0
    """Residual [N] where the soft_l1 loss turns from quadratic to linear."""
    max_peak_force: float = 1e5
    """Upper bound of |D| [N]."""


def _tyre(p: Array, mode: FitMode, priors: TyrePriors) -> Tyre:
    if mode is FitMode.FREE:
        return Tyre(b=float(p[0]), c=float(p[1]), d=-float(p[2]), e=float(p[3]))
    return Tyre(b=float(p[0]), c=priors.c, d=-float(p[1]), e=priors.e)


def peak_slip_angle(tyre: Tyre) -> float:
    """|alpha| [rad] at which |F| peaks; +inf when C <= 1 (the curve only saturates)."""
    if tyre.c <= 1.0:
        return math.inf
    target = math.tan(math.pi / (2.0 * tyre.c))

    def u(a: float) -> float:
        z = tyre.b * a
        return (1.0 - tyre.e) * z + tyre.e * math.atan(z) - target

    hi = 1.0 / tyre.b
    while u(hi) < 0.0:
        hi *= 2.0
    return float(brentq(u, 0.0, hi, xtol=1e-12))


def _initial(alpha: Array, force: Array, mode: FitMode, priors: TyrePriors) -> Array:
    small = np.abs(alpha) < max(0.01, float(np.percentile(np.abs(alpha), 30)))
    slope = -float(np.sum(alpha[small] * force[small]) / max(np.sum(alpha[small] ** 2), 1e-12))
    d0 = 1.1 * float(np.percentile(np.abs(force), 99.5))
    c0 = 1.3 if mode is FitMode.FREE else priors.c
    b0 = float(np.clip(max(slope, 1.0) / (c0 * d0), *_B_BOUNDS))
    return np.array([b0, c0, d0, 0.0]) if mode is FitMode.FREE else np.array([b0, d0])


def fit_tyre(alpha: Array, force: Array, mode: FitMode, priors: TyrePriors = TyrePriors(),
             settings: FitSettings = FitSettings(), start: Array | None = None,
             longitudinal_acceleration: Array | None = None) -> tuple[Tyre, Array]:
    """Fit one axle's curve; returns (tyre, the optimiser's parameter vector).

    ``alpha`` [rad] and ``force`` [N] are matching samples; ``start`` warm-starts the optimiser
    (the bootstrap passes the point estimate). With ``longitudinal_acceleration`` [m/s^2] (one
    per sample) the last parameter is the combined-slip coefficient c [s^2/m]
    (:func:`combined_coefficient` reads it). Raises :class:`InputError` if the optimiser fails.
    """
    d_hi = settings.max_peak_force
    if mode is FitMode.FREE:
        lo = [_B_BOUNDS[0], _C_BOUNDS[0], 10.0, _E_BOUNDS[0]]
        hi = [_B_BOUNDS[1], _C_BOUNDS[1], d_hi, _E_BOUNDS[1]]
    else:
        lo, hi = [_B_BOUNDS[0], 10.0], [_B_BOUNDS[1], d_hi]
    combined = longitudinal_acceleration is not None
    if combined:
        lo, hi = lo + [0.0], hi + [MAX_COEFFICIENT]
    if start is not None:
        x0 = np.asarray(start, float)
    else:
        x0 = _initial(alpha, force, mode, priors)
        x0 = np.append(x0, 0.01) if combined else x0
    x0 = np.clip(x0, np.asarray(lo) + 1e-9, np.asarray(hi) - 1e-9)

    def residual(p: Array) -> Array:
        f = tyre_force(_tyre(p, mode, priors), alpha)
        if combined:
            f = combined_slip_factor(float(p[-1]), longitudinal_acceleration) * f
        return f - force

    sol = least_squares(residual, x0, bounds=(lo, hi), loss="soft_l1",
                        f_scale=settings.force_scale, x_scale="jac")
    if not sol.success:
        raise InputError(f"tyre fit did not converge: {sol.message}")
    return _tyre(sol.x, mode, priors), sol.x


def combined_coefficient(x: Array, mode: FitMode) -> float:
    """The combined-slip coefficient c [s^2/m] of a :func:`fit_tyre` parameter vector (0 if
    none was fitted)."""
    return float(x[-1]) if len(x) == (4 if mode is FitMode.FREE else 2) + 1 else 0.0


@dataclass(frozen=True)
class PeakInterval:
    """Block-bootstrap percentiles of an axle's peak force and peak slip angle."""

    peak_force_low: float
    """2.5th percentile of the peak |F| [N]."""
    peak_force_high: float
    """97.5th percentile of the peak |F| [N]."""
    peak_slip_low: float
    """2.5th percentile of the peak slip angle [rad] (inf when the curve has no peak)."""
    peak_slip_high: float
    """97.5th percentile of the peak slip angle [rad]."""
    samples: int
    """Bootstrap replicates."""
    block_length: int
    """Rows per block."""


def bootstrap_peaks(alpha: Array, force: Array, mode: FitMode, priors: TyrePriors,
                    settings: FitSettings, start: Array, replicates: int, block_length: int,
                    seed: int = 0, longitudinal_acceleration: Array | None = None
                    ) -> PeakInterval:
    """Moving-block bootstrap of the fit (blocks of consecutive rows keep the residuals'
    autocorrelation at 100 Hz); 95 % percentile intervals of peak force and peak slip."""
    n = alpha.size
    block_length = max(1, min(block_length, n))
    rng = np.random.default_rng(seed)
    blocks = int(math.ceil(n / block_length))
    forces, slips = [], []
    for _ in range(replicates):
        starts = rng.integers(0, n - block_length + 1, size=blocks)
        idx = (starts[:, None] + np.arange(block_length)[None, :]).ravel()[:n]
        ax = None if longitudinal_acceleration is None else longitudinal_acceleration[idx]
        tyre, _ = fit_tyre(alpha[idx], force[idx], mode, priors, settings, start, ax)
        forces.append(tyre_peak_force(tyre))
        slips.append(peak_slip_angle(tyre))
    f, s = np.asarray(forces), np.asarray(slips)
    return PeakInterval(float(np.percentile(f, 2.5)), float(np.percentile(f, 97.5)),
                        float(np.percentile(s, 2.5)), float(np.percentile(s, 97.5)),
                        replicates, block_length)
