r"""The grip limit per region row: the plough / grip margin of the online path.

At precompute time every row (a speed V_eff on the reference road) stores the steady-state grip
limit of its stable branch through delta = 0 (:func:`vehstab_core.analysis.limits.grip_limit`,
the function ``vehstab limits`` prints, on the row's own diagram): the largest steady lateral
acceleration a_y = V_x r [m/s^2, reference road], the steering angle where it peaks [rad], what
ends the rise (:class:`LimitKind`: SPIN = the stable set ends at a fold or Hopf point while a_y
still rises, PLOUGH = a_y peaks inside the stable set, terminal understeer) and which axle
saturates first (:class:`~vehstab_core.model.axle.Axle`). Arrays ``row_grip_lateral_acceleration``,
``row_grip_steering_angle``, ``row_grip_kind`` (i1), ``row_grip_axle`` (i1), one entry per row;
the model is odd, the left-hand limit serves both sides.

Online, at V_eff the limit is interpolated linearly between the two bracketing rows (the nearest
row's value where a neighbour has none) and scaled to the actual road: a_y,max = (mu / mu_ref)
a_y,max,ref (exact: on the reference road the time scales and a_y = V r with V = V_eff
sqrt(mu / mu_ref), r = r_ref sqrt(mu / mu_ref)). The steering angle of the peak is friction
invariant. Kind and axle come from the nearest row (as the segment structure does). A region
file computed before these arrays existed gives NaN / NONE.
"""

from __future__ import annotations

import enum
import math
from bisect import bisect_right

from ..model.axle import Axle

__all__ = ["LimitKind", "GripTable", "GRIP_ARRAYS"]

GRIP_ARRAYS = ("row_grip_lateral_acceleration", "row_grip_steering_angle", "row_grip_kind",
               "row_grip_axle")
"""The region file's grip arrays (one entry per row)."""


class LimitKind(enum.IntEnum):
    """Which limit is near (``StabilityStatus.limit_kind``: LIMIT_NONE/SPIN/PLOUGH)."""

    NONE = 0
    """No limit within the table (a_y still rises at the edge of the steering range), or not
    known (old region file, invalid input)."""
    SPIN = 1
    """The nearest limit is the end of the stable set: a fold or Hopf point (loss of
    stability), or the state is already past it / outside its basin."""
    PLOUGH = 2
    """The steady a_y peaks before the stable set ends (terminal understeer): the front axle
    saturates, the car stays stable but runs wide (a loss of path)."""


class GripTable:
    """The rows' grip limits as Python lists (hot path: bisect, no numpy scalars)."""

    def __init__(self, arrays: dict, row_speed: list[float]) -> None:
        self.speed = row_speed
        self.present = all(k in arrays for k in GRIP_ARRAYS)
        n = len(row_speed)
        if self.present:
            self.ay = arrays["row_grip_lateral_acceleration"].tolist()
            self.delta = arrays["row_grip_steering_angle"].tolist()
            self.kind = arrays["row_grip_kind"].tolist()
            self.axle = arrays["row_grip_axle"].tolist()
            if not (len(self.ay) == len(self.delta) == len(self.kind) == len(self.axle) == n):
                raise ValueError("grip arrays: one entry per row expected")
        else:
            self.ay, self.delta = [math.nan] * n, [math.nan] * n
            self.kind, self.axle = [0] * n, [0] * n

    def at(self, v_eff: float, nearest: int) -> tuple[float, float, int, int]:
        """(a_y,max,ref [m/s^2], delta of the peak [rad], LimitKind value, Axle value) at V_eff,
        ``nearest`` the nearest row's index."""
        sp = self.speed
        k = min(max(bisect_right(sp, v_eff) - 1, 0), len(sp) - 2)
        w = (v_eff - sp[k]) / (sp[k + 1] - sp[k])
        return (_blend(self.ay, k, w, nearest), _blend(self.delta, k, w, nearest),
                self.kind[nearest], self.axle[nearest])


def _blend(ys: list[float], k: int, w: float, nearest: int) -> float:
    """ys between rows k and k + 1 at weight w; the nearest row's value if either is NaN."""
    lo, hi = ys[k], ys[k + 1]
    if lo != lo or hi != hi:  # NaN: one of the rows has no stable straight-ahead branch
        return ys[nearest]
    return lo + w * (hi - lo)

