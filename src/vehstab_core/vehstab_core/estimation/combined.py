"""Combined slip on a lumped axle: the lateral force an axle gives at a slip angle shrinks while
its tyres also carry a longitudinal force (braking or traction share the friction: the friction
ellipse).

The single-track model has no longitudinal tyre forces, so the effect is lumped into one factor
per axle on its lateral curve, k = max(1 - c |a_x|, ``MIN_FACTOR``), with c [s^2/m] identified
from the log with the curve (:mod:`.identify`) and applied by the estimator (:mod:`.estimator`) at
the current |a_x| [m/s^2]. The factor is even in a_x: on the public run braking and traction
both weaken the rear axle, and a sign-dependent load-transfer factor (1 +- a_x h / (g l)) fitted
worse (docs/real_run.md). One copy of the formula, for floats and numpy arrays alike.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MIN_FACTOR", "MAX_COEFFICIENT", "combined_slip_factor"]

MIN_FACTOR = 0.5
"""Lower clamp of the factor [-] (keeps the curve's sign and the filter's slopes sane)."""
MAX_COEFFICIENT = 0.05
"""Upper bound of c in the fit [s^2/m]: the factor reaches MIN_FACTOR at |a_x| = 10 m/s^2."""


def combined_slip_factor(coefficient, longitudinal_acceleration):
    """k = max(1 - c |a_x|, MIN_FACTOR) for c [s^2/m] and a_x [m/s^2]: float or numpy array."""
    if isinstance(longitudinal_acceleration, float):
        return max(1.0 - coefficient * abs(longitudinal_acceleration), MIN_FACTOR)
    return np.maximum(1.0 - coefficient * np.abs(longitudinal_acceleration), MIN_FACTOR)
