"""Node parameters: one declared specification per parameter, defaults from the preset file.

Every node of this package takes its parameters from a preset file in ROS parameter-file form
(``config/<preset>.yaml``, installed to ``share/vehstab_ros/config/``): what all nodes share in
the ``/**`` entry, each node's own settings in an entry of its own, without the node's name
inside the parameter names::

    /**:
      ros__parameters:
        preset: vehicle            # the preset's name (also a parameter of every node)
        model: {...}               # the vehicle (vehstab_core validates it; its hash names a region)
    /**/simulator:                 # the simulator's parameters: rate, qos.depth, manoeuvre.type, ...
      ros__parameters: {...}
    /**/monitor:
      ros__parameters: {...}

Inside this package a node's parameters keep their section as a prefix (``ParamSpec`` names
``monitor.qos.depth``; the dicts :func:`declare` returns), so that one dict of a whole preset
(:func:`preset_defaults`) holds every node's values apart; :func:`ros_name` drops the prefix for
the name the node declares (``qos.depth``). A command line or parameter file that still uses the
prefixed name (the layout before node entries) is refused with a message saying the new name.

How a node gets its values: it declares ``preset`` first (default ``vehicle``), reads the installed
file of that preset, and declares each of its parameters (:class:`ParamSpec`) with the value found
there as the default (the specification's own default where the file has none). Values given on
the command line (``--ros-args --params-file F`` or ``-p name:=value``) override those defaults,
as ROS does for any declared parameter. Each parameter is declared with its description and, for
numbers, its range (``FloatingPointRange`` / ``IntegerRange``), so rclpy refuses an out-of-range
value; :func:`declare` turns any refusal into a :class:`SettingsError` that names the parameter,
the value and the rule, and the node's ``main`` prints it and exits with status 2.

This module has no numerics: it moves values between ROS parameters and plain dicts.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.node import Node
from vehstab_core.errors import ConfigError
from vehstab_core.model.params import (NODE_SECTIONS, ModelParams, RegionRange, flatten_section,
                                       parse_model_section, read_parameter_file)

from vehstab_ros import paths

__all__ = ["SettingsError", "ParamSpec", "declare", "declare_preset", "declare_model",
           "MODEL_SPECS", "flatten", "unflatten", "preset_defaults", "ros_name"]


class SettingsError(RuntimeError):
    """A node parameter is missing, of the wrong type, outside its range or inconsistent."""


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter: name (dotted, with the node's section: ``simulator.rate``, declared
    as ``rate``; see :func:`ros_name`), default and rules."""

    name: str
    default: Any
    description: str
    range: tuple[float, float] | None = None
    """Inclusive (low, high) for numbers; rclpy enforces it."""
    choices: tuple[str, ...] | None = None
    """Allowed values of a string parameter (checked by :func:`declare`)."""
    read_only: bool = True
    """Only parameters a node can apply at run time are writable."""
    unit: str = ""
    """Unit for the description and docs/config.md (SI)."""

    def descriptor(self) -> ParameterDescriptor:
        """The ROS parameter descriptor (description with unit and rule, range, read-only)."""
        text = self.description + (f" [{self.unit}]" if self.unit else "")
        if self.choices:
            text += f"; one of: {', '.join(self.choices)}"
        d = ParameterDescriptor(description=text, read_only=self.read_only)
        if self.range is not None and isinstance(self.default, bool) is False:
            lo, hi = self.range
            if isinstance(self.default, int):
                d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
            elif isinstance(self.default, float):
                d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                             to_value=float(hi), step=0.0)]
            d.additional_constraints = f"in [{lo}, {hi}]"
        return d


flatten = flatten_section
"""``{"a": {"b": 1}}`` -> ``{"a.b": 1}`` (vehstab_core.model.params.flatten_section)."""


def unflatten(flat: Mapping[str, Any]) -> dict[str, Any]:
    """Inverse of :func:`flatten`."""
    out: dict[str, Any] = {}
    for name, value in flat.items():
        node = out
        *parents, leaf = name.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def ros_name(name: str) -> str:
    """The name a node declares for a specification's name: its section dropped
    (``monitor.qos.depth`` -> ``qos.depth``); shared names (``preset``, ``model.*``) unchanged."""
    section, sep, rest = name.partition(".")
    return rest if sep and section in NODE_SECTIONS else name


def preset_defaults(path: Path) -> dict[str, Any]:
    """A preset file's values, flattened: the shared entry's as they are (``model.road.mu``),
    each node entry's under its section (``/**/monitor`` -> ``monitor.qos.depth``)."""
    try:
        entries = read_parameter_file(yaml.safe_load(path.read_text()), str(path))
    except (OSError, yaml.YAMLError, ConfigError) as exc:
        raise SettingsError(f"cannot read preset file {path}: {exc}") from None
    merged = flatten(entries.shared)
    for node, params in entries.nodes.items():
        merged.update(flatten(params, f"{node}."))
    return merged


def _coerce(spec: ParamSpec, value: Any) -> Any:
    """The preset file's value in the type of the specification's default (YAML 1 -> 1.0)."""
    if isinstance(spec.default, bool):
        return value
    if isinstance(spec.default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(spec.default, list) and isinstance(value, list) and spec.default \
            and isinstance(spec.default[0], float):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    return value


def declare_preset(node: Node) -> tuple[str, dict[str, Any]]:
    """Declare ``preset`` and return (its name, the flattened values of its installed file)."""
    p = node.declare_parameter(
        "preset", "vehicle",
        ParameterDescriptor(description="name of the installed preset (share/vehstab_ros/config/"
                                        "<preset>.yaml) that supplies the defaults of every "
                                        "other parameter", read_only=True))
    name = str(p.value)
    try:
        path = paths.preset_file(name)
    except paths.InstallationError as exc:
        raise SettingsError(str(exc)) from None
    return name, preset_defaults(path)


def declare(node: Node, specs: Iterable[ParamSpec], defaults: Mapping[str, Any]) -> dict[str, Any]:
    """Declare every parameter of ``specs`` (defaults from ``defaults``); return name -> value.

    Raises :class:`SettingsError` naming the parameter when a value is refused (type, range,
    choice).
    """
    values: dict[str, Any] = {}
    for spec in specs:
        name = ros_name(spec.name)
        _refuse_prefixed(node, spec.name, name)
        default = _coerce(spec, defaults.get(spec.name, spec.default))
        try:
            p = node.declare_parameter(name, default, spec.descriptor())
        except InvalidParameterValueException as exc:
            raise SettingsError(f"parameter {name}: {exc}") from None
        except (InvalidParameterTypeException, ParameterException, TypeError) as exc:
            raise SettingsError(f"parameter {name}: wrong type (expected "
                                f"{type(spec.default).__name__} like {spec.default!r}): {exc}"
                                ) from None
        value = p.value
        if isinstance(spec.default, float) and isinstance(value, int) \
                and not isinstance(value, bool):
            value = float(value)
        if isinstance(spec.default, (float, int)) and not isinstance(spec.default, bool) \
                and isinstance(value, float) and math.isnan(value) and spec.range is not None:
            raise SettingsError(f"parameter {name}: NaN is not allowed "
                                f"(range [{spec.range[0]}, {spec.range[1]}])")
        if spec.choices is not None and value not in spec.choices:
            raise SettingsError(f"parameter {name}: {value!r} is not one of "
                                f"{', '.join(spec.choices)}")
        values[spec.name] = value
    return values


def _refuse_prefixed(node: Node, prefixed: str, name: str) -> None:
    """Refuse a value given under the old, prefixed name: ROS would silently ignore it, since no
    node declares ``monitor.qos.depth`` any more."""
    # rclpy keeps the command line's and parameter files' values for this node in this private
    # dict; it has no public accessor, and without it an old name would be a silent no-op.
    if prefixed != name and prefixed in getattr(node, "_parameter_overrides", {}):
        section = prefixed.split(".", 1)[0]
        raise SettingsError(
            f"parameter {prefixed}: the node's own parameters no longer carry the node's name: "
            f"use {name} (-p {name}:=..., or in a parameter file in the node's own entry, "
            f"`/**/{section}:` then `ros__parameters:`; docs/config.md)")


def _model_specs() -> tuple[ParamSpec, ...]:
    doc = {
        "vehicle.mass": ("m, vehicle mass", "kg"),
        "vehicle.yaw_inertia": ("I_z, yaw moment of inertia", "kg m^2"),
        "vehicle.front_axle_distance": ("l_f, centre of gravity to front axle", "m"),
        "vehicle.rear_axle_distance": ("l_r, centre of gravity to rear axle", "m"),
        "road.mu": ("tyre-road friction of the preset", "-"),
        "road.mu_ref": ("friction at which the tyre coefficients were identified", "-"),
    }
    for axle in ("front", "rear"):
        doc[f"tyre_{axle}.b"] = (f"Pacejka stiffness factor B, {axle} axle", "1/rad")
        doc[f"tyre_{axle}.c"] = (f"Pacejka shape factor C, {axle} axle", "-")
        doc[f"tyre_{axle}.d"] = (f"Pacejka peak factor D at mu_ref, {axle} axle (negative)", "N")
        doc[f"tyre_{axle}.e"] = (f"Pacejka curvature factor E, {axle} axle", "-")
    specs = [ParamSpec(f"model.{k}", 0.0, f"{text} (validated by vehstab_core; "
                       "part of the region hash)", unit=unit) for k, (text, unit) in doc.items()]
    # model.region: the precomputed table's extent and spacing; optional in a preset file (the
    # defaults are vehstab_core's), part of the hash only where it differs from them.
    r = RegionRange()
    region = {
        "steering_angle_max": ("region table covers |delta| <= this", "rad"),
        "speed_min": ("lowest effective speed of the region table", "m/s"),
        "speed_max": ("highest effective speed of the region table", "m/s"),
        "rows": ("speeds of the region's steering structure", ""),
        "columns": ("steering angles of the region's speed structure", ""),
        "basin_steering_step": ("spacing of the region's basin grid in |delta|", "rad"),
        "basin_speeds": ("speeds of the region's basin grid", ""),
        "loss_of_control_sideslip_angle": ("|beta| beyond which control is lost (prediction)",
                                           "rad"),
    }
    specs += [ParamSpec(f"model.region.{k}", getattr(r, k), f"{text} (optional; validated by "
                        "vehstab_core; part of the region hash)", unit=unit)
              for k, (text, unit) in region.items()]
    return tuple(specs)


MODEL_SPECS: tuple[ParamSpec, ...] = _model_specs()
"""The model section as parameters (defaults always come from the preset file)."""


def declare_model(node: Node, defaults: Mapping[str, Any]) -> ModelParams:
    """Declare the ``model.*`` parameters and validate them with vehstab_core."""
    missing = [s.name for s in MODEL_SPECS
               if s.name not in defaults and not s.name.startswith("model.region.")]
    if missing:
        raise SettingsError(f"the preset file has no {', '.join(missing)}")
    values = declare(node, MODEL_SPECS, defaults)
    try:
        return parse_model_section(unflatten(values)["model"])
    except ConfigError as exc:
        raise SettingsError(str(exc)) from None
