"""Write an identified model as a complete preset file (ROS parameter-file form).

The ``model`` section is the identified one; the node sections (simulator, monitor, bringup, ...)
are copied from a template preset (the shipped default), so that ``vehstab precompute --config``
and every node accept the file; an ``estimator`` section carries the estimator's settings. The
file is checked by reading it back with :func:`vehstab_core.model.params.load_preset`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import yaml

from ..errors import ConfigError, InputError
from ..model.params import NODE_SECTIONS, ModelParams, Preset, load_preset
from .estimator import EstimatorSettings

__all__ = ["write_preset", "estimator_settings", "ZERO_ALLOWED"]

ZERO_ALLOWED = ("front_combined_slip", "rear_combined_slip")
"""Filter settings for which 0 is valid (combined slip off); every other one must be > 0."""

_NODE_KEYS = ("frame_id", "input_reliability", "input_depth", "qos", "diagnostics_period", "inputs")
"""Keys of the ``estimator`` section that are the estimator node's own settings (frame, QoS,
its input layer: vehstab_ros.estimator), not the filter's; skipped by :func:`estimator_settings`.
Topic names are not among them: the nodes' topics are relative names set by remapping."""


def write_preset(path: str | Path, params: ModelParams, name: str, template: Preset,
                 estimator: EstimatorSettings, header: list[str]) -> Preset:
    """Write the preset to ``path`` and return it as loaded back; ``header`` lines become
    comments at the top (provenance)."""
    path = Path(path)
    doc: dict[str, Any] = {"/**": {"ros__parameters": {"preset": name,
                                                        "model": params.to_dict()}}}
    nodes = {k: dict(v) for k, v in template.nodes.items() if k in NODE_SECTIONS}
    # the template's node settings of the estimator stay; the filter's values are the new ones
    nodes["estimator"] = {**nodes.get("estimator", {}), **estimator.to_dict()}
    doc.update({f"/**/{node}": {"ros__parameters": body} for node, body in nodes.items()})
    text = "".join(f"# {line}\n" for line in header)
    text += yaml.safe_dump(doc, sort_keys=False)
    try:
        path.write_text(text)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return load_preset(path)


def estimator_settings(nodes: Mapping[str, Any]) -> EstimatorSettings:
    """The filter's settings from the ``estimator`` section of a preset's node settings
    (defaults for missing keys; the node's own keys, the node keys, skipped); raises
    :class:`ConfigError` for an unknown key or a non-positive value (negative for
    :data:`ZERO_ALLOWED`)."""
    section = nodes.get("estimator", {}) or {}
    if not isinstance(section, Mapping):
        raise ConfigError("estimator: expected a mapping")
    known = EstimatorSettings.__dataclass_fields__
    section = {k: v for k, v in section.items() if k not in _NODE_KEYS}
    unknown = sorted(set(map(str, section)) - set(known))
    if unknown:
        raise ConfigError(f"estimator: unknown key(s) {', '.join(unknown)}")
    values = {}
    for key, value in section.items():
        zero_ok = key in ZERO_ALLOWED
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not (value >= 0 if zero_ok else value > 0) or value == float("inf"):
            kind = "non-negative" if zero_ok else "positive"
            raise ConfigError(f"estimator.{key}: must be a {kind} finite number, got {value!r}")
        values[key] = float(value)
    return EstimatorSettings(**values)
