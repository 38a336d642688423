"""The model's states of a rosbag2 MCAP log of another stack, through an input profile.

A log of another stack (nav_msgs/Odometry, sensor_msgs/Imu, a steering topic, ...) is read as
the monitor node would see it live: every message of the profile's topics, in log-time order,
goes to :class:`~vehstab_core.inputs.InputLayer` (which keeps the latest value of each input and
makes a :class:`~vehstab_core.inputs.Reading` at each trigger message), with the log time standing
in for the node's clocks (staleness and the stamp of inputs without a stamp field). Where the
profile's ``beta_source`` is ``estimator`` the layer's estimator slot holds the
:class:`~vehstab_core.estimation.estimator.SideslipEstimator` (EKF) on the region's model with
the preset's ``estimator`` settings, as in the estimator node. One reading is one state of the
series the scan assesses:

* a :class:`Reading`: its stamp (the trigger input's), delta, V_x, beta and sigma (measured, from
  v_y, or the filter's), the *measured* yaw rate, friction (NaN = unknown unless the profile has a
  friction input) -- what the monitor node assesses with a profile;
* an INVALID :class:`~vehstab_core.inputs.InputProblem` (a non-finite used input): a state of
  NaNs at the trigger's stamp, which the assessment reports INVALID (and which resets the
  hysteresis, as the node's update does);
* a STALE one (an input missing or late): no state; the monitor's own stale timeout reports the
  gap, as downstream of the estimator node, which publishes nothing then.

Messages are decoded from the schemas the log carries (``ros2msg``/``cdr``, as rosbag2 writes
them) by :class:`~vehstab_core.logs.reader.McapLogReader`; no ROS needed. A log without one of
the profile's topics, or with it under another type, raises :class:`LogSchemaError` naming the
topic and the type (the scan's error row). A log is read sequentially (the layer and the filter
are stateful): one scan task per log, never split into windows.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..estimation.estimator import EstimatorSettings, EstimatorSlot, SideslipEstimator
from ..estimation.presetfile import estimator_settings
from ..inputs import (GLOBAL_KEYS, INPUT_KEYS, BetaSource, InputConfig, InputLayer,
                      InputProblem, ProblemKind, config_from_settings, profile_settings)
from ..logs.errors import LogSchemaError, LogTruncatedError
from ..logs.reader import DecodedMessage, McapLogReader, StreamingLogReader
from ..model.params import ModelParams, Preset, flatten_section
from .logstates import STATE_TYPE, LogStates, StateSource, _series

__all__ = ["VEHSTAB_PROFILE", "BETA_ORIGIN", "StackInputs", "stack_inputs",
           "check_topics", "read_stack_states"]

VEHSTAB_PROFILE = "vehstab"
"""The profile of our own VehicleState logs (read by :mod:`.logstates`, not by the layer)."""

BETA_ORIGIN = {BetaSource.MEASURED: "measured", BetaSource.LATERAL_VELOCITY: "lateral_velocity",
               BetaSource.ESTIMATOR: "estimated"}
"""The summary row's ``beta_source`` for each source the layer uses."""

_SECTIONS = (("monitor", VEHSTAB_PROFILE), ("estimator", "odometry+imu"))
"""Preset sections that may hold an ``inputs`` section, and the node's default profile."""


@dataclass(frozen=True)
class StackInputs:
    """How a scan reads logs of another stack: the input wiring and the filter's settings."""

    config: InputConfig
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)

    @property
    def profile(self) -> str:
        """The profile's name."""
        return self.config.profile

    def topics_text(self) -> str:
        """``/topic type (quantities)`` of every topic read, for the summary row."""
        return "; ".join(f"{t} {ty} ({', '.join(s.quantity.value for s in specs)})"
                         for t, (ty, specs) in self.config.topics().items())


def _preset_section(preset: Preset | None) -> tuple[str, dict[str, Any]]:
    """(profile, flat ``inputs.``-relative overrides) of the preset's ``monitor`` inputs if
    they name a profile of another stack, else of its ``estimator`` inputs (profile default
    ``odometry+imu``, as the node's) if it has any; ("", {}) if neither does. Nested
    (``inputs: {yaw_rate: {topic: ...}}``) and dotted keys both count."""
    if preset is None:
        return "", {}
    for node, default in _SECTIONS:
        section = preset.nodes.get(node) or {}
        if not isinstance(section, Mapping):
            continue
        flat = {k[len("inputs."):]: v for k, v in flatten_section(section).items()
                if k.startswith("inputs.")}
        if not flat:  # no inputs section: the node's default profile is not a choice made
            continue
        name = str(flat.pop("profile", default))
        if name != VEHSTAB_PROFILE:
            return name, flat
    return "", {}


def stack_inputs(profile: str | None, preset: Preset | None, rear_axle_distance: float
                 ) -> StackInputs | None:
    """The scan's input wiring: ``profile`` (None: the preset's inputs section's), with the
    preset's ``inputs`` overrides when they are for the same profile; None for our own
    VehicleState logs (profile ``vehstab`` or none at all).

    ``rear_axle_distance``: l_r of the model [m] (x_cg of the profiles at the rear axle).
    Raises :class:`ConfigError` naming the setting for an unknown profile or a refused value.
    """
    found, overrides = _preset_section(preset)
    name = profile or found
    if not name or name == VEHSTAB_PROFILE:
        return None
    settings = profile_settings(name, rear_axle_distance)
    if name == found:
        unknown = sorted(set(overrides) - set(settings))
        if unknown:
            raise ConfigError(f"inputs.{unknown[0]}: not a setting of the input layer "
                              f"(inputs.<quantity>.{{{','.join(INPUT_KEYS)}}} or "
                              f"inputs.{{{','.join(GLOBAL_KEYS)}}})")
        settings.update(overrides)
    config = config_from_settings(name, settings)
    filter_settings = estimator_settings(preset.nodes) if preset is not None \
        else EstimatorSettings()
    return StackInputs(config, filter_settings)


def check_topics(path: str | os.PathLike[str], topics: Mapping[str, str],
                 config: InputConfig) -> None:
    """Raise :class:`LogSchemaError` naming the first of the profile's topics that the log
    (``topics``: topic -> type) lacks or has under another type."""
    for topic, (wanted, specs) in config.topics().items():
        have = topics.get(topic)
        what = ", ".join(s.quantity.value for s in specs)
        if have is None:
            ours = [t for t, ty in topics.items() if ty == STATE_TYPE]
            hint = f"; it has VehicleState on {', '.join(ours)}: scan it without a profile" \
                if ours else ""
            raise LogSchemaError(f"{path}: no topic {topic} ({wanted}: {what} of profile "
                                 f"{config.profile}){hint}; topics: "
                                 f"{', '.join(sorted(topics)) or 'none'}")
        if have != wanted:
            raise LogSchemaError(f"{path}: topic {topic} is {have}, profile {config.profile} "
                                 f"reads it as {wanted} ({what})")


def _layer(inputs: StackInputs, params: ModelParams) -> InputLayer:
    if inputs.config.beta_source is not BetaSource.ESTIMATOR:
        return InputLayer(inputs.config)
    slot = EstimatorSlot(SideslipEstimator(params, inputs.estimator))
    return InputLayer(inputs.config, slot, "the sideslip estimator (EKF, preset's tyres)")


_NAN_ROW = (math.nan,) * 6


def _states(layer: InputLayer, messages: Iterable[DecodedMessage]
            ) -> tuple[list[tuple], list[int]]:
    """The layer over the messages: one row (stamp, beta, r, delta, V_x, mu, sigma) per trigger
    that gives a reading (NaNs for an INVALID one), and its log time [ns]."""
    rows: list[tuple] = []
    times: list[int] = []
    wanted = set(layer.topics())
    trigger = layer.config.trigger
    for m in messages:
        if m.topic not in wanted:
            continue
        now = m.log_time_ns * 1e-9
        out = layer.on_message(m.topic, m.message, now, now)
        if out is None:
            continue
        if isinstance(out, InputProblem):
            if out.kind is ProblemKind.STALE:
                continue
            rows.append((layer.store.get(trigger).stamp,) + _NAN_ROW)
        else:
            rows.append((out.stamp, out.sideslip_angle, out.yaw_rate, out.steering_angle,
                         out.longitudinal_speed, out.friction, out.sideslip_angle_stddev))
        times.append(m.log_time_ns)
    return rows, times


def read_stack_states(path: str | os.PathLike[str], inputs: StackInputs, params: ModelParams
                      ) -> LogStates:
    """The states of the log at ``path`` through ``inputs`` (see the module docstring), as one
    series keyed by the trigger input's topic; ``params``: the model of the estimator.

    A file whose writer was killed is read front to back (complete chunks; every message is
    decoded) and marked ``recovered``. Raises :class:`LogFileError` for a file that cannot be
    read, :class:`LogSchemaError` for a missing or mistyped topic.
    """
    layer = _layer(inputs, params)
    trigger = inputs.config.spec(inputs.config.trigger).topic
    try:
        with McapLogReader(path) as reader:
            p = reader.path
            check_topics(p, {t: i.type_name for t, i in reader.summary.topics.items()},
                         inputs.config)
            rows, times = _states(layer, reader.decoded_messages(layer.topics()))
            recovered, note = False, ""
    except LogTruncatedError:
        stream = StreamingLogReader(path)
        p = stream.path
        rows, times = _states(layer, stream.decoded_messages())
        check_topics(p, stream.topics, inputs.config)
        recovered, note = True, stream.result.message
    source = StateSource(inputs.profile, BETA_ORIGIN[layer.beta_source], inputs.topics_text())
    series, log_time = _series(rows, times)
    return LogStates(Path(p), {trigger: series}, recovered, note, {trigger: log_time},
                     {trigger: source})
