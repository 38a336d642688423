"""The axles of the single-track model, as one enumeration for the analysis and the online path.

Values are those of ``vehstab_msgs/StabilityStatus.saturating_axle`` (AXLE_NONE = 0,
AXLE_FRONT = 1, AXLE_REAR = 2) and of the region file's ``row_grip_axle`` array.
"""

from __future__ import annotations

import enum

__all__ = ["Axle"]


class Axle(enum.IntEnum):
    """An axle of the single-track model (NONE: not known / not applicable)."""

    NONE = 0
    FRONT = 1
    REAR = 2
