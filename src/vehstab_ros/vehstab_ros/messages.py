"""Conversions at the edge: ROS messages <-> small dataclasses of plain floats.

Nodes convert a message as soon as it arrives and build one just before publishing; everything
in between (vehstab_core) sees dataclasses and floats only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from builtin_interfaces.msg import Time
from vehstab_core.region.assess import Assessment, Level
from vehstab_core.sim.simulation import Sample
from vehstab_msgs.msg import StabilityStatus, VehicleCommand, VehicleState

__all__ = ["StateSample", "Command", "state_from_msg", "state_to_msg", "command_from_msg",
           "status_to_msg", "stamp_to_seconds", "seconds_to_stamp"]


def stamp_to_seconds(stamp: Time) -> float:
    """builtin_interfaces/Time -> seconds (float)."""
    return stamp.sec + 1e-9 * stamp.nanosec


def seconds_to_stamp(seconds: float) -> Time:
    """Seconds (>= 0) -> builtin_interfaces/Time, rounded to the nanosecond."""
    ns = int(round(seconds * 1e9))
    sec, nanosec = divmod(ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


@dataclass(frozen=True)
class StateSample:
    """A VehicleState as plain values (field names and units of the message)."""

    stamp: float
    """header.stamp [s]."""
    sequence: int
    sideslip_angle: float
    yaw_rate: float
    steering_angle: float
    longitudinal_speed: float
    longitudinal_acceleration: float
    friction_coefficient: float
    sideslip_angle_stddev: float


def state_from_msg(msg: VehicleState) -> StateSample:
    """VehicleState -> :class:`StateSample`."""
    return StateSample(stamp_to_seconds(msg.header.stamp), int(msg.sequence), msg.sideslip_angle,
                       msg.yaw_rate, msg.steering_angle, msg.longitudinal_speed,
                       msg.longitudinal_acceleration, msg.friction_coefficient,
                       msg.sideslip_angle_stddev)


def state_to_msg(sample: Sample, sequence: int, frame_id: str, publish_friction: bool
                 ) -> VehicleState:
    """A simulator :class:`~vehstab_core.sim.simulation.Sample` -> VehicleState (stamp = its time)."""
    msg = VehicleState()
    msg.header.stamp = seconds_to_stamp(sample.time)
    msg.header.frame_id = frame_id
    msg.sequence = sequence
    msg.sideslip_angle = sample.sideslip_angle
    msg.yaw_rate = sample.yaw_rate
    msg.steering_angle = sample.steering_angle
    msg.longitudinal_speed = sample.longitudinal_speed
    msg.longitudinal_acceleration = sample.longitudinal_acceleration
    msg.friction_coefficient = sample.mu if publish_friction else math.nan
    msg.sideslip_angle_stddev = sample.sideslip_angle_stddev
    return msg


@dataclass(frozen=True)
class Command:
    """A VehicleCommand as plain values."""

    stamp: float
    steering_angle: float
    longitudinal_speed: float

    def problem(self) -> str | None:
        """Why the command cannot be applied, or None if it can."""
        if not (math.isfinite(self.steering_angle) and abs(self.steering_angle) < math.pi / 2):
            return f"steering_angle {self.steering_angle} is not finite within +-pi/2"
        if not (math.isfinite(self.longitudinal_speed) and self.longitudinal_speed > 0):
            return f"longitudinal_speed {self.longitudinal_speed} is not finite and > 0"
        return None


def command_from_msg(msg: VehicleCommand) -> Command:
    """VehicleCommand -> :class:`Command`."""
    return Command(stamp_to_seconds(msg.header.stamp), msg.steering_angle, msg.longitudinal_speed)


def status_to_msg(a: Assessment, sequence: int, source: StateSample | None, now: Time,
                  out: StabilityStatus | None = None, reason: str | None = None
                  ) -> StabilityStatus:
    """An :class:`~vehstab_core.region.assess.Assessment` -> StabilityStatus.

    ``source`` is the assessed state (None for a STALE status before any state: source fields
    stay zero). ``out``: a message to fill instead of a new one (every field is set), for a
    publisher that sends one status per input at up to 1 kHz: constructing the generated class
    was a third of the conversion's cost (bench/nodes.py ``input_profile``); ``publish``
    serialises it at once, so the one instance can be refilled for the next status.
    ``reason``: the status's reason instead of ``a.reason`` (the input layer's monitor adds
    where its inputs came from; ``dataclasses.replace`` of the 27-field Assessment for that
    was a fifth of its callback in the running node, bench/results/nodes_monitor_profile_car.json).
    """
    msg = StabilityStatus() if out is None else out
    msg.header.stamp = now
    msg.sequence = sequence
    if source is not None:
        msg.source_stamp = seconds_to_stamp(max(source.stamp, 0.0))
        msg.source_sequence = source.sequence
    else:
        msg.source_stamp = Time()
        msg.source_sequence = 0
    msg.level = int(a.level)
    msg.reason = a.reason if reason is None else reason
    msg.boundary_type_left = int(a.boundary_type_left)
    msg.boundary_type_right = int(a.boundary_type_right)
    msg.boundary_type_lower = int(a.boundary_type_lower)
    msg.boundary_type_upper = int(a.boundary_type_upper)
    msg.critical_steering_angle_left = float(a.critical_steering_angle_left)
    msg.critical_steering_angle_right = float(a.critical_steering_angle_right)
    msg.steering_margin = float(a.steering_margin)
    msg.critical_speed_lower = float(a.critical_speed_lower)
    msg.critical_speed_upper = float(a.critical_speed_upper)
    msg.speed_margin = float(a.speed_margin)
    msg.in_basin = bool(a.in_basin)
    msg.basin_distance = float(a.basin_distance)
    msg.basin_depth = float(a.basin_depth)
    msg.in_subcritical_region = bool(a.in_subcritical_region)
    msg.equilibrium_sideslip_angle = float(a.equilibrium_sideslip_angle)
    msg.equilibrium_yaw_rate = float(a.equilibrium_yaw_rate)
    msg.eigenvalues_real = [float(v) for v in a.eigenvalues_real]
    msg.eigenvalues_imag = [float(v) for v in a.eigenvalues_imag]
    msg.front_utilisation = float(a.front_utilisation)
    msg.rear_utilisation = float(a.rear_utilisation)
    msg.time_to_loss_of_control = float(a.time_to_loss_s)
    msg.lateral_acceleration_margin = float(a.lateral_acceleration_margin)
    msg.limit_kind = int(a.limit_kind)
    msg.saturating_axle = int(a.saturating_axle)
    return msg


LEVEL_NAMES = {int(level): level.name for level in Level}
"""StabilityStatus.level value -> name."""
