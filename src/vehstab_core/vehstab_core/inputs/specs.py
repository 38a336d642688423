"""What an input is: which quantity, from which topic, type and field, stamped how.

An :class:`InputConfig` is the whole wiring of the monitor's (or an estimator's) inputs: one
:class:`InputSpec` per quantity, the trigger quantity whose arrival starts an assessment, where
the sideslip angle comes from (:class:`BetaSource`) and the geometry the physical corrections
need (:class:`Geometry`). Everything is validated on construction and a refusal names the
parameter (``inputs.<quantity>.<key>``), so a wrong configuration stops the node at start.
"""
from __future__ import annotations

import enum
import math
import re
from dataclasses import dataclass, field

from vehstab_core.errors import ConfigError
from vehstab_core.inputs.fields import FieldPath, parse_field_path

__all__ = ["Quantity", "BetaSource", "InputSpec", "Geometry", "InputConfig", "REQUIRED",
           "OPTIONAL", "STANDARD_GRAVITY", "PARAMETER_PREFIX"]

PARAMETER_PREFIX = "inputs."
"""Parameter names in refusals: ``inputs.<quantity>.<key>`` (the node adds its section)."""

STANDARD_GRAVITY = 9.80665
"""g [m/s^2]."""

_TYPE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*/msg/[A-Z][A-Za-z0-9_]*")


class Quantity(enum.Enum):
    """A quantity the layer reads (the value is the parameter name)."""

    STEERING_ANGLE = "steering_angle"
    """delta, road wheel angle [rad], positive left."""
    LONGITUDINAL_SPEED = "longitudinal_speed"
    """V_x [m/s]."""
    SIDESLIP_ANGLE = "sideslip_angle"
    """beta at the centre of gravity [rad] (a measured or estimated sideslip angle)."""
    SIDESLIP_STDDEV = "sideslip_angle_stddev"
    """Standard deviation of beta [rad]."""
    LATERAL_VELOCITY = "lateral_velocity"
    """v_y in the frame of the twist (moved to the centre of gravity by the layer) [m/s]."""
    YAW_RATE = "yaw_rate"
    """r [rad/s], positive counter-clockwise seen from above."""
    LATERAL_ACCELERATION = "lateral_acceleration"
    """a_y as an accelerometer measures it (corrected by the layer) [m/s^2]."""
    FRICTION = "friction"
    """Tyre-road friction estimate [-] (NaN = unknown)."""
    LONGITUDINAL_ACCELERATION = "longitudinal_acceleration"
    """a_x as an accelerometer measures it (lever arm corrected by the layer; not the
    g sin(pitch) of pitch and grade) [m/s^2], x forward; optional, NaN = not measured."""


REQUIRED = (Quantity.STEERING_ANGLE, Quantity.LONGITUDINAL_SPEED, Quantity.YAW_RATE)
"""Quantities every configuration needs."""

OPTIONAL = (Quantity.LONGITUDINAL_ACCELERATION,)
"""Quantities whose absence is "not measured": a late, missing or non-finite value is NaN with
the reason said, never STALE or INVALID (the monitor does not use a_x at all, the estimator
falls back to dV_x/dt)."""


class BetaSource(enum.Enum):
    """Where the sideslip angle comes from."""

    MEASURED = "measured"
    """A sideslip angle input (e.g. an optical sensor, or vehstab's VehicleState)."""
    LATERAL_VELOCITY = "lateral_velocity"
    """beta = atan2(v_y + x_cg r, V_x) from a lateral velocity input."""
    ESTIMATOR = "estimator"
    """A sideslip estimator fed by the layer (delta, V_x, r, a_y and a_x if configured)."""


@dataclass(frozen=True)
class InputSpec:
    """One input: a quantity read from a field of a message on a topic.

    The value used is ``(raw - offset) / ratio``: a hand-wheel angle with a steering ratio and
    offset, or a unit change (km/h: ratio 3.6).
    """

    quantity: Quantity
    topic: str
    type: str
    """Message type, ``pkg/msg/Type``."""
    field: str
    """Field path, e.g. ``twist.twist.angular.z`` (:mod:`vehstab_core.inputs.fields`)."""
    stamp: str = ""
    """Field path of a builtin_interfaces/Time stamp, e.g. ``header.stamp``; empty = the time
    the message was received (said in the status reason)."""
    timeout: float = 0.5
    """STALE when no message of this input was received for this long [s]."""
    offset: float = 0.0
    """Subtracted from the raw value (same unit as the raw field)."""
    ratio: float = 1.0
    """The raw value (less offset) is divided by this (steering ratio) [-]."""
    is_command: bool = False
    """The field is a command, not a measurement (said in the status reason)."""
    path: FieldPath = field(init=False, repr=False, compare=False)
    stamp_path: FieldPath | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        name = self.parameter
        if not isinstance(self.topic, str) or not self.topic.strip():
            raise ConfigError(f"{name}.topic: empty topic name")
        if not isinstance(self.type, str) or not _TYPE_NAME.fullmatch(self.type):
            raise ConfigError(f"{name}.type: {self.type!r} is not a message type name of the "
                              "form pkg/msg/Type (e.g. nav_msgs/msg/Odometry)")
        for key in ("timeout", "offset", "ratio"):
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"{name}.{key}: must be a finite number, got {value!r}")
        if self.timeout <= 0:
            raise ConfigError(f"{name}.timeout: must be > 0 s, got {self.timeout!r}")
        if self.ratio == 0:
            raise ConfigError(f"{name}.ratio: must not be 0")
        object.__setattr__(self, "path", parse_field_path(self.field, f"{name}.field"))
        object.__setattr__(self, "stamp_path", parse_field_path(self.stamp, f"{name}.stamp")
                           if self.stamp else None)

    @property
    def parameter(self) -> str:
        """This input's parameter prefix, ``inputs.<quantity>``."""
        return PARAMETER_PREFIX + self.quantity.value

    def describe(self) -> str:
        """``/topic field`` for reasons and logs."""
        return f"{self.topic} {self.field}"


@dataclass(frozen=True)
class Geometry:
    """Where the sensors are relative to the centre of gravity (REP-103 body axes)."""

    cg_offset_x: float = 0.0
    """x of the centre of gravity in the frame of the twist (its child_frame_id) [m]: l_r for
    a base_link at the rear axle (Autoware), 0 when the twist is at the centre of gravity."""
    imu_offset_x: float = 0.0
    """x of the accelerometer relative to the centre of gravity [m] (forward)."""
    imu_offset_y: float = 0.0
    """y of the accelerometer relative to the centre of gravity [m] (left)."""
    imu_roll_angle: float = 0.0
    """Roll of the accelerometer's y axis (mounting plus road bank) [rad]: its a_y holds
    g sin(roll), removed by the layer."""
    gravity: float = STANDARD_GRAVITY
    """g [m/s^2]."""

    def __post_init__(self) -> None:
        for key in ("cg_offset_x", "imu_offset_x", "imu_offset_y", "imu_roll_angle", "gravity"):
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"{PARAMETER_PREFIX}{key}: must be a finite number, "
                                  f"got {value!r}")
        if abs(self.imu_roll_angle) >= math.pi / 2:
            raise ConfigError(f"{PARAMETER_PREFIX}imu_roll_angle: must be within +-pi/2 rad")


@dataclass(frozen=True)
class InputConfig:
    """The inputs of one node (see the module docstring)."""

    profile: str
    inputs: tuple[InputSpec, ...]
    trigger: Quantity
    beta_source: BetaSource
    geometry: Geometry = Geometry()
    sideslip_stddev: float = 0.0
    """sigma of beta when no sideslip_angle_stddev input is configured [rad]."""
    note: str = ""
    """What the profile's numbers really are (said in the docs and the start-up log)."""

    def __post_init__(self) -> None:
        seen: set[Quantity] = set()
        for spec in self.inputs:
            if spec.quantity in seen:
                raise ConfigError(f"{spec.parameter}: configured twice")
            seen.add(spec.quantity)
        for q in REQUIRED:
            if q not in seen:
                raise ConfigError(f"{PARAMETER_PREFIX}{q.value}.topic: required (profile "
                                  f"{self.profile} sets none)")
        if self.trigger not in seen:
            raise ConfigError(f"{PARAMETER_PREFIX}trigger: {self.trigger.value} is not a "
                              "configured input")
        needs = {BetaSource.MEASURED: Quantity.SIDESLIP_ANGLE,
                 BetaSource.LATERAL_VELOCITY: Quantity.LATERAL_VELOCITY}.get(self.beta_source)
        if needs is not None and needs not in seen:
            raise ConfigError(f"{PARAMETER_PREFIX}beta_source: {self.beta_source.value} needs "
                              f"the input {needs.value}")
        if not (math.isfinite(self.sideslip_stddev) and self.sideslip_stddev >= 0):
            raise ConfigError(f"{PARAMETER_PREFIX}sideslip_stddev: must be finite and >= 0")
        self.topics()  # one type per topic

    def spec(self, quantity: Quantity) -> InputSpec | None:
        """The input of ``quantity``, or None if not configured."""
        return next((s for s in self.inputs if s.quantity is quantity), None)

    def topics(self) -> dict[str, tuple[str, tuple[InputSpec, ...]]]:
        """topic -> (message type, its inputs): one subscription each."""
        out: dict[str, tuple[str, tuple[InputSpec, ...]]] = {}
        for spec in self.inputs:
            known = out.get(spec.topic)
            if known is not None and known[0] != spec.type:
                raise ConfigError(f"{spec.parameter}.type: {spec.type} on topic {spec.topic}, "
                                  f"which {known[1][0].parameter}.type reads as {known[0]}; "
                                  "one topic has one type")
            out[spec.topic] = (spec.type, (known[1] if known else ()) + (spec,))
        return out
