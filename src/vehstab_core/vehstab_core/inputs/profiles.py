"""Built-in input profiles (the usual set-ups in one line) and the flat parameter form.

A profile is data: the inputs of a common stack with their topics, types, fields and stamps,
and what its numbers really are (:attr:`Profile.note`). The profiles with an IMU (``odometry+imu``,
``autoware``) read a_x from its ``linear_acceleration.x`` on the a_y topic: an accelerometer's
a_x holds g sin(pitch) of the car's pitch and the road's grade, which the layer does not remove
(no pitch is known), so on a slope the estimator's combined-slip factors see a wrong |a_x|. A node declares one parameter per key
of :func:`profile_settings` (``inputs.<quantity>.topic`` ...) with the profile's value as the
default, so any of them can be overridden in a parameter file; :func:`config_from_settings`
builds the validated :class:`~vehstab_core.inputs.specs.InputConfig` from the values.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from vehstab_core.errors import ConfigError
from vehstab_core.inputs.specs import (BetaSource, Geometry, InputConfig, InputSpec,
                                       PARAMETER_PREFIX, Quantity)

__all__ = ["Profile", "PROFILES", "PROFILE_NAMES", "INPUT_KEYS", "GLOBAL_KEYS",
           "profile_settings", "config_from_settings"]

Q = Quantity


@dataclass(frozen=True)
class Profile:
    """A built-in wiring of inputs."""

    name: str
    inputs: tuple[InputSpec, ...]
    trigger: Quantity
    beta_source: BetaSource
    frame_at_rear_axle: bool
    """The twist is in a frame at the rear axle (x_cg = l_r by default), else at the CG."""
    note: str


def _odometry(topic: str, *quantities: Quantity) -> tuple[InputSpec, ...]:
    fields = {Q.LONGITUDINAL_SPEED: "twist.twist.linear.x", Q.LATERAL_VELOCITY:
              "twist.twist.linear.y", Q.YAW_RATE: "twist.twist.angular.z"}
    return tuple(InputSpec(q, topic, "nav_msgs/msg/Odometry", fields[q], "header.stamp")
                 for q in quantities)


_VS = "vehstab_msgs/msg/VehicleState"
_STEER_F64 = InputSpec(Q.STEERING_ANGLE, "/steering_angle", "std_msgs/msg/Float64", "data")
_IMU_AY = InputSpec(Q.LATERAL_ACCELERATION, "/imu", "sensor_msgs/msg/Imu",
                    "linear_acceleration.y", "header.stamp")
_IMU_AX = InputSpec(Q.LONGITUDINAL_ACCELERATION, "/imu", "sensor_msgs/msg/Imu",
                    "linear_acceleration.x", "header.stamp")
_AX_NOTE = ("; a_x from the IMU's linear_acceleration.x (the estimator's combined slip), not "
            "corrected for pitch and grade (it holds g sin(pitch))")

PROFILES: dict[str, Profile] = {p.name: p for p in (
    Profile("vehstab", tuple(InputSpec(q, "/vehstab/state", _VS, f, "header.stamp") for q, f in (
        (Q.STEERING_ANGLE, "steering_angle"), (Q.LONGITUDINAL_SPEED, "longitudinal_speed"),
        (Q.SIDESLIP_ANGLE, "sideslip_angle"), (Q.SIDESLIP_STDDEV, "sideslip_angle_stddev"),
        (Q.YAW_RATE, "yaw_rate"), (Q.FRICTION, "friction_coefficient"))),
        Q.YAW_RATE, BetaSource.MEASURED, False,
        "vehstab's own VehicleState: every state in one message, beta measured or estimated "
        "upstream"),
    Profile("odometry", _odometry("/odom", Q.LONGITUDINAL_SPEED, Q.LATERAL_VELOCITY, Q.YAW_RATE)
            + (_STEER_F64,), Q.YAW_RATE, BetaSource.LATERAL_VELOCITY, False,
            "nav_msgs/Odometry twist at the CG; its v_y is taken as measured (true of a GNSS/INS "
            "with a slip-capable filter, not of wheel odometry); steering a std_msgs/Float64 "
            "road wheel angle, stamped on receipt"),
    Profile("odometry+imu", _odometry("/odom", Q.LONGITUDINAL_SPEED, Q.LATERAL_VELOCITY)
            + (InputSpec(Q.YAW_RATE, "/imu", "sensor_msgs/msg/Imu", "angular_velocity.z",
                         "header.stamp"), _IMU_AY, _STEER_F64, _IMU_AX),
            Q.YAW_RATE, BetaSource.ESTIMATOR, False,
            "V_x and v_y from nav_msgs/Odometry, r and a_y from the IMU (trigger: the IMU); "
            "beta from the estimator, from v_y while none is available" + _AX_NOTE),
    Profile("autoware", _odometry("/localization/kinematic_state", Q.LONGITUDINAL_SPEED,
                                  Q.YAW_RATE)
            + (InputSpec(Q.LATERAL_VELOCITY, "/vehicle/status/velocity_status",
                         "autoware_vehicle_msgs/msg/VelocityReport", "lateral_velocity",
                         "header.stamp"),
               InputSpec(Q.STEERING_ANGLE, "/vehicle/status/steering_status",
                         "autoware_vehicle_msgs/msg/SteeringReport", "steering_tire_angle",
                         "stamp"),
               InputSpec(Q.LATERAL_ACCELERATION, "/sensing/imu/imu_data",
                         "sensor_msgs/msg/Imu", "linear_acceleration.y", "header.stamp"),
               InputSpec(Q.LONGITUDINAL_ACCELERATION, "/sensing/imu/imu_data",
                         "sensor_msgs/msg/Imu", "linear_acceleration.x", "header.stamp")),
            Q.YAW_RATE, BetaSource.ESTIMATOR, True,
            "Autoware: kinematic state in base_link at the rear axle (x_cg = l_r), the vehicle "
            "interface's VelocityReport v_y and SteeringReport tyre angle (top-level stamp), the "
            "IMU's a_y; beta from the estimator, from the VelocityReport's v_y while none is "
            "available" + _AX_NOTE),
    Profile("ackermann+odometry", _odometry("/odom", Q.LONGITUDINAL_SPEED, Q.LATERAL_VELOCITY,
                                            Q.YAW_RATE)
            + (InputSpec(Q.STEERING_ANGLE, "/drive", "ackermann_msgs/msg/AckermannDriveStamped",
                         "drive.steering_angle", "header.stamp", is_command=True),),
            Q.YAW_RATE, BetaSource.ESTIMATOR, True,
            "F1TENTH-style: steering is the commanded drive.steering_angle (a command, not a "
            "measurement); V_x, v_y, r from the odometry in base_link at the rear axle; beta "
            "from the estimator, from the odometry's v_y while none is available"),
)}
"""The built-in profiles by name."""

PROFILE_NAMES = tuple(PROFILES)

INPUT_KEYS = ("topic", "type", "field", "stamp", "timeout", "offset", "ratio", "is_command")
"""Keys of each ``inputs.<quantity>.*``; an empty topic = the input is not used."""

GLOBAL_KEYS = ("trigger", "beta_source", "cg_offset_x", "imu_offset_x", "imu_offset_y",
               "imu_roll_angle", "sideslip_stddev")
"""Keys of ``inputs.*`` besides the inputs."""

_UNUSED = {"topic": "", "type": "", "field": "", "stamp": "", "timeout": 0.5, "offset": 0.0,
           "ratio": 1.0, "is_command": False}


def profile_settings(name: str, rear_axle_distance: float = 0.0) -> dict[str, Any]:
    """The flat settings of profile ``name`` (``inputs.``-relative names -> values).

    Every quantity has its keys (unused ones an empty topic); ``rear_axle_distance`` (l_r of
    the model [m]) is the default x_cg of profiles whose twist is at the rear axle.
    """
    try:
        p = PROFILES[name]
    except KeyError:
        raise ConfigError(f"{PARAMETER_PREFIX}profile: {name!r} is not one of "
                          f"{', '.join(PROFILE_NAMES)}") from None
    out: dict[str, Any] = {}
    for q in Quantity:
        spec = next((s for s in p.inputs if s.quantity is q), None)
        for key in INPUT_KEYS:
            out[f"{q.value}.{key}"] = _UNUSED[key] if spec is None else getattr(spec, key)
    out.update({"trigger": p.trigger.value, "beta_source": p.beta_source.value,
                "cg_offset_x": rear_axle_distance if p.frame_at_rear_axle else 0.0,
                "imu_offset_x": 0.0, "imu_offset_y": 0.0, "imu_roll_angle": 0.0,
                "sideslip_stddev": 0.0})
    return out


def _enum(kind, value: str, key: str):
    try:
        return kind(value)
    except ValueError:
        raise ConfigError(f"{PARAMETER_PREFIX}{key}: {value!r} is not one of "
                          f"{', '.join(m.value for m in kind)}") from None


def config_from_settings(name: str, settings: Mapping[str, Any]) -> InputConfig:
    """The validated configuration from flat settings (as :func:`profile_settings` names them).

    Raises :class:`ConfigError` naming the parameter for anything refused.
    """
    specs = []
    for q in Quantity:
        values = {key: settings[f"{q.value}.{key}"] for key in INPUT_KEYS}
        if values["topic"]:
            specs.append(InputSpec(q, **values))
    geometry = Geometry(**{k: settings[k] for k in ("cg_offset_x", "imu_offset_x",
                                                    "imu_offset_y", "imu_roll_angle")})
    return InputConfig(name, tuple(specs), _enum(Quantity, settings["trigger"], "trigger"),
                       _enum(BetaSource, settings["beta_source"], "beta_source"), geometry,
                       settings["sideslip_stddev"], PROFILES[name].note)
