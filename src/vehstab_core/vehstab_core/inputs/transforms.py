"""From what a stack publishes to the model's states: the physical corrections.

Rigid-body kinematics in the body frame (REP-103: x forward, y left, z up; yaw rate r about z).
The velocity of a point P at (x, y) from a reference point O is v_P = v_O + r z x (x, y), so
v_y,P = v_y,O + r x and v_x,P = v_x,O - r y; the acceleration is
a_P = a_O + r' z x (x, y) - r^2 (x, y), so a_y,P = a_y,O + r' x - r^2 y and
a_x,P = a_x,O - r' y - r^2 x.
"""
from __future__ import annotations

import math

from vehstab_core.inputs.specs import Geometry

__all__ = ["scaled", "lateral_velocity_at_cg", "lateral_acceleration_at_cg",
           "longitudinal_acceleration_at_cg", "sideslip_from_velocity"]


def scaled(raw: float, offset: float, ratio: float) -> float:
    """``(raw - offset) / ratio``: e.g. road wheel angle from a hand-wheel angle [rad]."""
    return (raw - offset) / ratio


def lateral_velocity_at_cg(lateral_velocity: float, yaw_rate: float, cg_offset_x: float
                           ) -> float:
    """v_y at the centre of gravity from v_y of a frame on the centre line [m/s].

    ``cg_offset_x`` is the centre of gravity's x in that frame [m] (l_r for a frame at the rear
    axle): v_y,cg = v_y + x_cg r.
    """
    return lateral_velocity + cg_offset_x * yaw_rate


def lateral_acceleration_at_cg(measured: float, yaw_rate: float, yaw_acceleration: float,
                               geometry: Geometry) -> float:
    """a_y at the centre of gravity from an accelerometer's a_y [m/s^2].

    Removes gravity seen through the roll of the sensor's y axis (a specific force holds
    + g sin(roll) on y for a roll of the left side up) and the lever-arm terms of the sensor's
    offset from the centre of gravity: a_y,cg = a_y - g sin(roll) - r' x + r^2 y.
    """
    g = geometry.gravity * math.sin(geometry.imu_roll_angle)
    return (measured - g - yaw_acceleration * geometry.imu_offset_x
            + yaw_rate * yaw_rate * geometry.imu_offset_y)


def longitudinal_acceleration_at_cg(measured: float, yaw_rate: float, yaw_acceleration: float,
                                    geometry: Geometry) -> float:
    """a_x at the centre of gravity from an accelerometer's a_x [m/s^2].

    Removes the lever-arm terms of the sensor's offset from the centre of gravity:
    a_x,cg = a_x + r' y + r^2 x. Gravity seen through pitch and road grade (g sin(pitch) on x) is
    not removed: no pitch is known here (docs/integration.md, limitations).
    """
    return (measured + yaw_acceleration * geometry.imu_offset_y
            + yaw_rate * yaw_rate * geometry.imu_offset_x)


def sideslip_from_velocity(lateral_velocity_cg: float, longitudinal_speed: float) -> float:
    """beta = atan2(v_y,cg, V_x) [rad]."""
    return math.atan2(lateral_velocity_cg, longitudinal_speed)
