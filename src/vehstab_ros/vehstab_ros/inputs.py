"""The ROS side of the input layer: parameters, message types by name, subscriptions.

``<node>.inputs.profile`` picks a built-in profile (:mod:`vehstab_core.inputs.profiles`);
every key of it is a parameter ``<node>.inputs.<quantity>.{topic,type,field,stamp,timeout,
offset,ratio,is_command}`` and ``<node>.inputs.{trigger,beta_source,cg_offset_x,imu_offset_x,
imu_offset_y,imu_roll_angle,sideslip_stddev}`` with the profile's value as default, so a
parameter file overrides any of them. The profile ``vehstab`` keeps the node's own VehicleState
path (its topic is the node's ``state_topic``) and declares no others.

Message types are resolved at run time by name with importlib (``pkg/msg/Type`` ->
``pkg.msg.Type``; nested types the same way), and each field path is checked at start against
``get_fields_and_field_types()``: a wrong type, field or index stops the node with a
:class:`SettingsError` naming the parameter. Any message package importable beside us works.
"""
from __future__ import annotations

import importlib
import math
import time
from collections.abc import Callable, Mapping
from typing import Any

from rclpy.node import Node
from vehstab_core.errors import ConfigError
from vehstab_core.inputs import (NUMERIC_TYPES, PROFILE_NAMES, TIME_TYPE,
                                 InputConfig, InputLayer, InputProblem, InputSpec, Reading,
                                 check_field_path, config_from_settings, profile_settings)

from vehstab_ros.qos import AdaptiveSubscription
from vehstab_ros.settings import ParamSpec, SettingsError, declare

__all__ = ["VEHSTAB_PROFILE", "message_class", "fields_of", "check_types", "declare_inputs",
           "InputSubscriptions"]

VEHSTAB_PROFILE = "vehstab"
"""The profile of the node's own VehicleState path."""

_RANGES = {"timeout": (0.001, 3600.0), "offset": (-1e6, 1e6), "ratio": (-1e6, 1e6),
           "cg_offset_x": (-100.0, 100.0), "imu_offset_x": (-100.0, 100.0),
           "imu_offset_y": (-100.0, 100.0), "imu_roll_angle": (-1.5, 1.5),
           "sideslip_stddev": (0.0, 1.0)}
_UNITS = {"timeout": "s", "cg_offset_x": "m", "imu_offset_x": "m", "imu_offset_y": "m",
          "imu_roll_angle": "rad", "sideslip_stddev": "rad"}
_TEXT = {
    "topic": "topic of this input; empty = not used", "type": "message type, pkg/msg/Type",
    "field": "field path of the value (nested and indexed, e.g. twist.twist.angular.z)",
    "stamp": "field path of its builtin_interfaces/Time stamp; empty = receipt time",
    "timeout": "STALE naming this input when none arrived for this long (steady clock)",
    "offset": "subtracted from the raw value (e.g. hand-wheel offset)",
    "ratio": "the raw value less offset is divided by this (e.g. steering ratio)",
    "is_command": "the field is a command, not a measurement (said in the status reason)",
    "trigger": "the input whose arrival starts an assessment",
    "beta_source": "measured (a sideslip_angle input), lateral_velocity (atan2(v_y + x_cg r, "
                   "V_x)) or estimator (falls back on lateral_velocity while none is available)",
    "cg_offset_x": "x of the centre of gravity in the twist's frame (l_r for base_link at the "
                   "rear axle)",
    "imu_offset_x": "x of the accelerometer from the centre of gravity",
    "imu_offset_y": "y of the accelerometer from the centre of gravity",
    "imu_roll_angle": "roll of the accelerometer's y axis (mounting plus road bank); its "
                      "g sin(roll) is removed from a_y",
    "sideslip_stddev": "sigma of beta when no sideslip_angle_stddev input is configured",
}


def message_class(type_name: str) -> Any:
    """``pkg/msg/Type`` (or ``pkg/Type``) -> the generated class, by importlib."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ConfigError(f"{type_name!r} is not a message type name (pkg/msg/Type)")
    try:
        module = importlib.import_module(f"{parts[0]}.{parts[1]}")
        cls = getattr(module, parts[2])
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"message type {type_name} is not installed here ({exc})") from None
    if not hasattr(cls, "get_fields_and_field_types"):
        raise ConfigError(f"{type_name} is not a generated message class")
    return cls


def fields_of(type_name: str) -> Mapping[str, str]:
    """The resolver of :func:`vehstab_core.inputs.check_field_path` over importlib."""
    return message_class(type_name).get_fields_and_field_types()


def _check_spec(spec: InputSpec) -> None:
    message_class(spec.type)  # refused here with the type's parameter named by the caller
    end = check_field_path(spec.path, spec.type, fields_of, f"{spec.parameter}.field")
    if end not in NUMERIC_TYPES:
        raise ConfigError(f"{spec.parameter}.field: {spec.field!r} of {spec.type} is a {end}, "
                          "not a number")
    if spec.stamp_path is not None:
        end = check_field_path(spec.stamp_path, spec.type, fields_of, f"{spec.parameter}.stamp")
        if end != TIME_TYPE:
            raise ConfigError(f"{spec.parameter}.stamp: {spec.stamp!r} of {spec.type} is a "
                              f"{end}, not a {TIME_TYPE}")


def check_types(config: InputConfig) -> dict[str, Any]:
    """Check every type and path of ``config``; return topic -> message class.

    Raises :class:`SettingsError` naming the parameter, ``inputs.<quantity>.<key>``.
    """
    for spec in config.inputs:
        try:
            message_class(spec.type)
        except ConfigError as exc:
            raise SettingsError(f"parameter {spec.parameter}.type: {exc}") from None
        try:
            _check_spec(spec)
        except ConfigError as exc:
            raise SettingsError(f"parameter {exc}") from None
    return {topic: message_class(type_name)
            for topic, (type_name, _) in config.topics().items()}


def _specs(section: str, defaults: Mapping[str, Any]) -> tuple[ParamSpec, ...]:
    out = []
    for key, default in defaults.items():
        leaf = key.rsplit(".", 1)[-1]
        out.append(ParamSpec(f"{section}inputs.{key}", default, _TEXT[leaf], _RANGES.get(leaf),
                             unit=_UNITS.get(leaf, "")))
    return tuple(out)


def declare_inputs(node: Node, section: str, rear_axle_distance: float,
                   default_profile: str = VEHSTAB_PROFILE) -> InputConfig | None:
    """Declare ``<section>inputs.*``; the configuration, or None for profile ``vehstab``.

    ``default_profile``: the profile when none is given (the estimator's is ``odometry+imu``).

    Raises :class:`SettingsError` naming the parameter for anything refused (unknown profile,
    wrong value, type or field path).
    """
    name = declare(node, (ParamSpec(f"{section}inputs.profile", default_profile,
                                    "built-in input profile (docs/integration.md); vehstab = "
                                    "VehicleState on the state topic", choices=PROFILE_NAMES),),
                   {})[f"{section}inputs.profile"]
    if name == VEHSTAB_PROFILE:
        return None
    defaults = profile_settings(name, rear_axle_distance)
    values = declare(node, _specs(section, defaults), {})
    settings = {k[len(section) + len("inputs."):]: v for k, v in values.items()}
    try:
        return config_from_settings(name, settings)
    except ConfigError as exc:
        raise SettingsError(f"parameter {exc}") from None


class InputSubscriptions:
    """One subscription per distinct topic of an :class:`InputLayer`, feeding it.

    ``on_result`` gets what :meth:`InputLayer.on_message` returns at the trigger (a Reading or
    an InputProblem). Each topic's reliability follows its publishers
    (:class:`~vehstab_ros.qos.AdaptiveSubscription`): sensor drivers often publish best effort.
    Offers ``reliability`` and ``publisher_count()`` as one AdaptiveSubscription does.
    """

    def __init__(self, node: Node, layer: InputLayer, classes: Mapping[str, Any],
                 on_result: Callable[[Reading | InputProblem], None], reliability: str,
                 depth: int, callback_group=None, timer_group=None, clock=None) -> None:
        self._node, self._layer, self._on_result = node, layer, on_result
        self.subscriptions = {
            topic: AdaptiveSubscription(node, classes[topic], topic, self._callback(topic),
                                        reliability, depth, callback_group=callback_group,
                                        timer_group=timer_group, clock=clock)
            for topic in layer.topics()}

    def _callback(self, topic: str) -> Callable[[Any], None]:
        clock = self._node.get_clock()
        # rclpy's Clock.now() was 5 % of the running monitor's input callbacks (py-spy,
        # bench/profile_monitor.py): read it only for a topic whose inputs need it
        receipt = self._layer.uses_receipt_time(topic)

        def callback(msg: Any) -> None:
            now = clock.now().nanoseconds * 1e-9 if receipt else math.nan
            result = self._layer.on_message(topic, msg, time.monotonic(), now)
            if result is not None:
                self._on_result(result)
        return callback

    def destroy(self) -> None:
        """Destroy every subscription (the node's lifecycle cleanup)."""
        for subscription in self.subscriptions.values():
            subscription.destroy()
        self.subscriptions = {}

    @property
    def reliability(self) -> str | None:
        """``topic=policy`` of each subscription (None until every one exists)."""
        found = {t: s.reliability for t, s in self.subscriptions.items()}
        if any(v is None for v in found.values()):
            return None
        return ", ".join(f"{t}={v}" for t, v in found.items())

    def publisher_count(self) -> int:
        """Publishers matched over all input topics."""
        return sum(s.publisher_count() for s in self.subscriptions.values())

