"""Model parameters (vehicle, tyres, road) as frozen dataclasses, loaded from the YAML presets.

A preset file is in ROS 2 parameter-file form: the values every node shares in the ``/**``
entry, and each node's own settings in an entry of its own (:data:`NODE_SECTIONS`), without the
node's name inside the parameter names::

    /**:
      ros__parameters:
        preset: vehicle
        model:        {vehicle: {...}, tyre_front: {...}, tyre_rear: {...}, road: {...},
                       region: {...}}  # region: optional, the precomputed table's extent
    /**/simulator:                      # node settings: never part of the hash
      ros__parameters: {...}
    /**/monitor:
      ros__parameters: {...}

The preset's name is the ``preset:`` key if the file has one, else the file name without
``.yaml``; a key that differs from the file name is used, with a :class:`PresetNameWarning`
(a copied file that kept the original's key would otherwise name the other car's region file
``<preset>.vsr`` without anyone noticing). Only the ``model`` section is read by the core. It is validated strictly: an unknown key, a missing
key, a non-numeric, non-finite or non-physical value raises :class:`ConfigError` naming the key.
Its canonical hash (:func:`model_hash`) identifies the region files computed from it.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import warnings
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any, Mapping

import yaml

from ..errors import ConfigError, PresetNameWarning
from .loss import LOSS_OF_CONTROL_SIDESLIP_ANGLE

__all__ = [
    "Vehicle",
    "Tyre",
    "Road",
    "RegionRange",
    "ModelParams",
    "Preset",
    "load_preset",
    "parse_model_section",
    "model_hash",
    "preset_dir",
    "flatten_section",
    "NODE_SECTIONS",
    "ParameterFile",
    "read_parameter_file",
]

G = 9.80665  # standard gravity [m/s^2]


@dataclass(frozen=True)
class Vehicle:
    """Rigid-body data of the single-track model."""

    mass: float
    """m, vehicle mass [kg]."""
    yaw_inertia: float
    """I_z, yaw moment of inertia about the centre of gravity [kg m^2]."""
    front_axle_distance: float
    """l_f, centre of gravity to front axle [m]."""
    rear_axle_distance: float
    """l_r, centre of gravity to rear axle [m]."""

    @property
    def wheelbase(self) -> float:
        """L = l_f + l_r [m]."""
        return self.front_axle_distance + self.rear_axle_distance


@dataclass(frozen=True)
class Tyre:
    """Pacejka magic-formula coefficients of one lumped axle, identified at ``Road.mu_ref``."""

    b: float
    """B, stiffness factor [1/rad]."""
    c: float
    """C, shape factor [-]."""
    d: float
    """D, peak factor [N]; negative in the paper's convention (force opposes slip angle)."""
    e: float
    """E, curvature factor [-]; must be below 1."""


@dataclass(frozen=True)
class Road:
    """Tyre-road friction."""

    mu: float
    """mu, friction coefficient of the road [-]."""
    mu_ref: float
    """mu_ref, friction at which the tyre coefficients were identified [-]; forces scale with mu/mu_ref."""


@dataclass(frozen=True)
class RegionRange:
    """Extent and resolution of the precomputed stability region (``model.region``, optional).

    On the reference road: speeds are effective speeds V_eff = V_x sqrt(mu_ref / mu), so a table
    up to ``speed_max`` covers V_x up to ``speed_max`` sqrt(mu / mu_ref) at friction mu. The
    defaults are the table every preset had before the key existed; a preset that leaves them
    out (or writes them unchanged) keeps its model hash.
    """

    steering_angle_max: float = 0.3
    """The table covers |delta| <= this [rad]."""
    speed_min: float = 2.5
    """Lowest effective speed [m/s]; V_x = 5 m/s at mu = 1.0 maps to 2.74 for mu_ref 0.3."""
    speed_max: float = 90.0
    """Highest effective speed [m/s]; V_x = 50 m/s at mu = 0.1 maps to 86.6 for mu_ref 0.3."""
    rows: int = 181
    """Speeds (geometric) at which the steering structure is computed."""
    columns: int = 121
    """Steering angles in [0, max] (denser near 0) at which the speed structure is computed."""
    basin_steering_step: float = 0.002
    """Spacing of the basin grid in |delta| [rad]."""
    basin_speeds: int = 40
    """Speeds (geometric) of the basin grid."""
    loss_of_control_sideslip_angle: float = LOSS_OF_CONTROL_SIDESLIP_ANGLE
    """|beta| [rad] beyond which the car has lost control (model/loss.py, 0.3): written to the
    region file's header, read from there by the prediction (time_to_loss_s)."""


@dataclass(frozen=True)
class ModelParams:
    """Everything the lateral model needs, and the range of its precomputed region."""

    vehicle: Vehicle
    tyre_front: Tyre
    tyre_rear: Tyre
    road: Road
    region: RegionRange = RegionRange()

    def with_mu(self, mu: float) -> "ModelParams":
        """Copy with another road friction mu [-]."""
        return replace(self, road=replace(self.road, mu=float(mu)))

    def to_dict(self) -> dict[str, dict[str, float]]:
        """Nested plain dict in the preset file's layout.

        ``region`` only if it differs from the defaults: the canonical form (and so the hash) of
        a preset without it is what it was before the key existed.
        """
        out = {name: asdict(getattr(self, name)) for name in _SECTIONS}
        if self.region != RegionRange():
            out["region"] = asdict(self.region)
        return out


@dataclass(frozen=True)
class Preset:
    """A loaded preset file: its name, model parameters, hash and the raw node sections."""

    name: str
    path: Path | None
    model: ModelParams
    hash: str
    nodes: Mapping[str, Any]
    """The node settings: node name -> its entry's parameters (``/**/monitor`` -> ``monitor``),
    and the shared entry's keys other than ``model`` (``preset``)."""


_SECTIONS: dict[str, type] = {
    "vehicle": Vehicle,
    "tyre_front": Tyre,
    "tyre_rear": Tyre,
    "road": Road,
}

# (key, predicate, what it must be) per section; checked after finiteness.
_CHECKS: dict[str, list[tuple[str, Any, str]]] = {
    "vehicle": [
        ("mass", lambda v: v > 0, "> 0"),
        ("yaw_inertia", lambda v: v > 0, "> 0"),
        ("front_axle_distance", lambda v: v > 0, "> 0"),
        ("rear_axle_distance", lambda v: v > 0, "> 0"),
    ],
    "tyre_front": [
        ("b", lambda v: v > 0, "> 0"),
        ("c", lambda v: 0 < v < 2, "in (0, 2)"),
        ("d", lambda v: v != 0, "non-zero"),
        ("e", lambda v: v < 1, "< 1"),
    ],
    "road": [
        ("mu", lambda v: 0 < v <= 2, "in (0, 2]"),
        ("mu_ref", lambda v: 0 < v <= 2, "in (0, 2]"),
    ],
}
_CHECKS["tyre_rear"] = _CHECKS["tyre_front"]
_REGION_CHECKS: list[tuple[str, Any, str]] = [
    ("steering_angle_max", lambda v: 0 < v < math.pi / 2, "in (0, pi/2)"),
    ("speed_min", lambda v: v > 0, "> 0"),
    ("speed_max", lambda v: v > 0, "> 0"),
    ("rows", lambda v: v >= 3, ">= 3"),
    ("columns", lambda v: v >= 3, ">= 3"),
    ("basin_steering_step", lambda v: v > 0, "> 0"),
    ("basin_speeds", lambda v: v >= 2, ">= 2"),
    ("loss_of_control_sideslip_angle", lambda v: 0 < v < math.pi / 2, "in (0, pi/2)"),
]


def _number(value: Any, key: str) -> float:
    # bool is an int subclass: a YAML `true` is not a mass.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"model.{key}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"model.{key}: must be finite, got {value!r}")
    return value


def parse_model_section(section: Any) -> ModelParams:
    """Validate a ``model`` mapping and build :class:`ModelParams`; raises :class:`ConfigError`."""
    if not isinstance(section, Mapping):
        raise ConfigError(f"model: expected a mapping, got {type(section).__name__}")
    unknown = sorted(set(map(str, section)) - set(_SECTIONS) - {"region"})
    if unknown:
        raise ConfigError(f"model: unknown key(s) {', '.join(unknown)}")
    parts: dict[str, Any] = {}
    for name, cls in _SECTIONS.items():
        if name not in section:
            raise ConfigError(f"model.{name}: missing")
        sub = section[name]
        if not isinstance(sub, Mapping):
            raise ConfigError(f"model.{name}: expected a mapping, got {type(sub).__name__}")
        wanted = [f.name for f in fields(cls)]
        unknown = sorted(set(map(str, sub)) - set(wanted))
        if unknown:
            raise ConfigError(f"model.{name}: unknown key(s) {', '.join(unknown)}")
        values = {}
        for key in wanted:
            if key not in sub:
                raise ConfigError(f"model.{name}.{key}: missing")
            values[key] = _number(sub[key], f"{name}.{key}")
        for key, ok, what in _CHECKS[name]:
            if not ok(values[key]):
                raise ConfigError(f"model.{name}.{key}: must be {what}, got {values[key]!r}")
        parts[name] = cls(**values)
    if "region" in section:
        parts["region"] = _parse_region(section["region"])
    return ModelParams(**parts)


def _parse_region(sub: Any) -> RegionRange:
    """``model.region``: every key optional (defaults of :class:`RegionRange`)."""
    if not isinstance(sub, Mapping):
        raise ConfigError(f"model.region: expected a mapping, got {type(sub).__name__}")
    defaults = RegionRange()
    unknown = sorted(set(map(str, sub)) - {f.name for f in fields(RegionRange)})
    if unknown:
        raise ConfigError(f"model.region: unknown key(s) {', '.join(unknown)}")
    values: dict[str, Any] = {}
    for f in fields(RegionRange):
        if f.name not in sub:
            values[f.name] = getattr(defaults, f.name)
            continue
        value = _number(sub[f.name], f"region.{f.name}")
        if isinstance(getattr(defaults, f.name), int):
            if value != int(value):
                raise ConfigError(f"model.region.{f.name}: expected an integer, got {value!r}")
            value = int(value)
        values[f.name] = value
    for key, ok, what in _REGION_CHECKS:
        if not ok(values[key]):
            raise ConfigError(f"model.region.{key}: must be {what}, got {values[key]!r}")
    if values["speed_max"] <= values["speed_min"]:
        raise ConfigError(f"model.region: speed_max ({values['speed_max']!r}) must exceed "
                          f"speed_min ({values['speed_min']!r})")
    if values["basin_steering_step"] > values["steering_angle_max"]:
        raise ConfigError("model.region.basin_steering_step: must not exceed steering_angle_max")
    return RegionRange(**values)


def model_hash(model: ModelParams) -> str:
    """SHA-256 of the canonical JSON of the model section (floats as repr): identifies a region."""
    canonical = json.dumps(model.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


NODE_SECTIONS = ("simulator", "monitor", "estimator", "recorder", "rerun_bridge", "bringup")
"""The nodes whose own settings a preset file may hold, each in its entry ``/**/<node>``."""


@dataclass(frozen=True)
class ParameterFile:
    """The entries of a ROS parameter file: what all nodes share, and per node its own."""

    shared: Mapping[str, Any]
    """``ros__parameters`` of the wildcard entries (``/**``, ``/*``), merged in file order."""
    nodes: Mapping[str, Mapping[str, Any]]
    """Node name (the last component of an entry's key, ``/**/monitor`` -> ``monitor``) ->
    that entry's ``ros__parameters`` (entries of the same name merged in file order)."""


def _entry_node(key: Any) -> str | None:
    """The node an entry key names, None for a wildcard (all nodes)."""
    last = str(key).rstrip("/").rsplit("/", 1)[-1]
    return None if last in ("", "*", "**") else last


def read_parameter_file(doc: Any, path: str) -> ParameterFile:
    """Split a parsed ROS parameter file into its shared and per-node entries; raises
    :class:`ConfigError` for a malformed file or a node section in the shared entry (the
    layout before node entries: ``/**: ros__parameters: monitor: {...}``)."""
    if not isinstance(doc, Mapping) or not doc:
        raise ConfigError(f"{path}: expected a ROS parameter file (`/**: ros__parameters: ...`)")
    shared: dict[str, Any] = {}
    nodes: dict[str, dict[str, Any]] = {}
    for key, body in doc.items():
        if not isinstance(body, Mapping) or "ros__parameters" not in body:
            raise ConfigError(f"{path}: node entry {key!r} has no ros__parameters")
        params = body["ros__parameters"]
        if not isinstance(params, Mapping):
            raise ConfigError(f"{path}: {key}.ros__parameters must be a mapping")
        node = _entry_node(key)
        if node is None:
            shared.update(params)
        else:
            nodes.setdefault(node, {}).update(params)
    old = [k for k in NODE_SECTIONS if isinstance(shared.get(k), Mapping)]
    if old:
        raise ConfigError(
            f"{path}: `{old[0]}:` under the shared entry is the old layout of node settings; "
            f"each node's settings now go in an entry of their own, without the node's name "
            f"in the parameter names: `/**/{old[0]}:` with `ros__parameters:` (docs/config.md)")
    return ParameterFile(shared=shared, nodes=nodes)


def flatten_section(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}``: a nested preset section under the dotted names ROS
    gives the parameters of a nested parameter file."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_section(value, name + "."))
        else:
            out[name] = value
    return out


def load_preset(path: str | Path) -> Preset:
    """Read a preset YAML file and validate its model section; raises :class:`ConfigError`."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read preset file ({exc.strerror or exc})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from None
    entries = read_parameter_file(doc, str(path))
    params = entries.shared
    if "model" not in params:
        raise ConfigError(f"{path}: no `model` section in the shared entry (`/**: "
                          "ros__parameters: model: ...`)")
    try:
        model = parse_model_section(params["model"])
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    nodes = {**{k: v for k, v in params.items() if k != "model"}, **entries.nodes}
    return Preset(name=_preset_name(params, path), path=path, model=model,
                  hash=model_hash(model), nodes=nodes)


_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


def _preset_name(params: Mapping[str, Any], path: Path) -> str:
    """The ``preset:`` key (it names the region file <preset>.vsr), else the file's stem."""
    if "preset" not in params:
        return path.stem
    name = params["preset"]
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ConfigError(f"{path}: preset: expected a name of letters, digits, '_', '.' or "
                          f"'-' (it names the region file <preset>.vsr), got {name!r}")
    if name != path.stem:
        warnings.warn(f"{path}: the preset: key says {name!r} but the file is named "
                      f"{path.name!r}; using {name!r} (region file {name}.vsr). Rename the "
                      f"file or change the key if that is not what you meant.",
                      PresetNameWarning, stacklevel=3)
    return name


def preset_dir() -> Path:
    """Directory of the shipped presets: the repository's config/ or VEHSTAB_CONFIG_DIR."""
    env = os.environ.get("VEHSTAB_CONFIG_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[4] / "config"
