"""The input layer: messages in, one :class:`Reading` (or an :class:`InputProblem`) out.

A node feeds every message of a configured topic to :meth:`InputLayer.on_message`; the layer
extracts the values of the inputs on that topic into its :class:`LatestStore`, and when the
message carries the trigger input it returns what to assess: a :class:`Reading` of the model's
inputs at the centre of gravity, or an :class:`InputProblem` (STALE naming the late input,
INVALID naming the input with a non-finite or missing value). The reading's ``reason`` says
where the numbers came from (beta measured, from v_y, or estimated; commands; receipt times).
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any, Protocol

from vehstab_core.errors import ConfigError
from vehstab_core.inputs.fields import extract
from vehstab_core.inputs.specs import OPTIONAL, BetaSource, InputConfig, InputSpec, Quantity
from vehstab_core.inputs.store import LateInput, LatestStore, Sample
from vehstab_core.inputs.transforms import (lateral_acceleration_at_cg, lateral_velocity_at_cg,
                                            longitudinal_acceleration_at_cg, scaled,
                                            sideslip_from_velocity)

__all__ = ["SideslipEstimator", "Reading", "ProblemKind", "InputProblem", "InputLayer",
           "stamp_seconds"]


class SideslipEstimator(Protocol):
    """The slot of a sideslip estimator (e.g. ``vehstab_core.estimation``'s).

    Called at every trigger with delta [rad], V_x [m/s], r [rad/s], a_y at the centre of
    gravity [m/s^2] (NaN if not configured), the stamp t [s] and, by keyword, a_x at the centre
    of gravity [m/s^2] (NaN if not configured or not finite: the estimator then does without);
    returns (beta [rad], its standard deviation [rad]).
    """

    def __call__(self, steering_angle: float, longitudinal_speed: float, yaw_rate: float,
                 lateral_acceleration: float, stamp: float, *,
                 longitudinal_acceleration: float = math.nan) -> tuple[float, float]: ...


@dataclass(frozen=True)
class Reading:
    """The model's inputs at one trigger, at the centre of gravity (SI units, radians)."""

    stamp: float
    """The trigger input's stamp [s]."""
    steering_angle: float
    longitudinal_speed: float
    sideslip_angle: float
    sideslip_angle_stddev: float
    yaw_rate: float
    friction: float
    """NaN: unknown (no friction input, or NaN on it)."""
    lateral_acceleration: float
    """NaN when not configured."""
    reason: str
    """Where the numbers came from, for the status reason."""
    longitudinal_acceleration: float = math.nan
    """a_x at the centre of gravity [m/s^2]; NaN when not configured or not finite (optional:
    never INVALID)."""


class ProblemKind(enum.Enum):
    """Why no reading could be made."""

    STALE = "stale"
    INVALID = "invalid"


@dataclass(frozen=True)
class InputProblem:
    """No reading: which kind and why (naming the input)."""

    kind: ProblemKind
    reason: str


def stamp_seconds(stamp: Any) -> float:
    """A builtin_interfaces/Time (anything with ``sec`` and ``nanosec``) -> seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


_FINITE = (Quantity.STEERING_ANGLE, Quantity.LONGITUDINAL_SPEED, Quantity.YAW_RATE,
           Quantity.SIDESLIP_ANGLE, Quantity.LATERAL_VELOCITY, Quantity.LATERAL_ACCELERATION)
"""Quantities that must be finite when used (friction NaN means unknown, a_x NaN not measured:
the estimator falls back on dV_x/dt; stddev NaN is refused by the assessment itself)."""


class InputLayer:
    """Latest values, trigger, staleness and beta for one :class:`InputConfig`.

    ``estimator`` fills the slot of :class:`BetaSource.ESTIMATOR`; without one, a profile that
    asks for it takes beta from its lateral velocity input and says so (ConfigError if it has
    none). ``estimator_name`` is for the reason.
    """

    def __init__(self, config: InputConfig, estimator: SideslipEstimator | None = None,
                 estimator_name: str = "estimator") -> None:
        self.config = config
        self.store = LatestStore(config.inputs)
        self._by_topic = {topic: specs for topic, (_, specs) in config.topics().items()}
        self._estimator = estimator
        self.beta_source = self._effective_beta_source(estimator is not None)
        self._errors: dict[Quantity, str] = {}
        self.provenance = self._provenance(estimator_name)

    def _effective_beta_source(self, has_estimator: bool) -> BetaSource:
        source = self.config.beta_source
        if source is BetaSource.ESTIMATOR and not has_estimator:
            if self.config.spec(Quantity.LATERAL_VELOCITY) is None:
                raise ConfigError("inputs.beta_source: estimator, but no estimator is available "
                                  "in this node and no inputs.lateral_velocity is configured "
                                  "to fall back on")
            return BetaSource.LATERAL_VELOCITY
        return source

    def _provenance(self, estimator_name: str) -> str:
        c = self.config
        if self.beta_source is BetaSource.MEASURED:
            parts = [f"beta measured ({c.spec(Quantity.SIDESLIP_ANGLE).describe()})"]
        elif self.beta_source is BetaSource.LATERAL_VELOCITY:
            fallback = " (no estimator available)" if c.beta_source is BetaSource.ESTIMATOR \
                else ""
            parts = [f"beta from v_y ({c.spec(Quantity.LATERAL_VELOCITY).describe()}) moved to "
                     f"the CG by x_cg {c.geometry.cg_offset_x:g} m{fallback}"]
        else:
            parts = [f"beta estimated by {estimator_name}"]
        parts += [f"{s.quantity.value} is a command ({s.describe()}), not a measurement"
                  for s in c.inputs if s.is_command]
        no_stamp = sorted({s.topic for s in c.inputs if s.stamp_path is None})
        if no_stamp:
            parts.append(f"receipt time stamps {', '.join(no_stamp)}")
        return "; ".join(parts)

    def topics(self) -> tuple[str, ...]:
        """The topics to subscribe (one subscription each)."""
        return tuple(self._by_topic)

    def uses_receipt_time(self, topic: str) -> bool:
        """Whether an input of ``topic`` has no stamp field, so that its samples are stamped
        with the time of receipt (``receipt_stamp`` of :meth:`on_message`)."""
        return any(spec.stamp_path is None for spec in self._by_topic[topic])

    def on_message(self, topic: str, msg: Any, now: float, receipt_stamp: float
                   ) -> Reading | InputProblem | None:
        """Take one message of ``topic``; return what to assess if it carries the trigger.

        ``now`` is the steady clock [s] (staleness), ``receipt_stamp`` the node's clock [s]
        (the stamp of inputs without a stamp field; NaN will do where
        :meth:`uses_receipt_time` is false).
        """
        triggered = False
        for spec in self._by_topic[topic]:
            self.store.put(spec.quantity, self._sample(spec, msg, now, receipt_stamp))
            triggered |= spec.quantity is self.config.trigger
        return self.reading(now) if triggered else None

    def _sample(self, spec: InputSpec, msg: Any, now: float, receipt_stamp: float) -> Sample:
        try:
            raw = float(extract(msg, spec.path))
            stamp = receipt_stamp if spec.stamp_path is None \
                else stamp_seconds(extract(msg, spec.stamp_path))
            self._errors.pop(spec.quantity, None)
        except (IndexError, TypeError, ValueError, AttributeError) as exc:
            self._errors[spec.quantity] = f"cannot read it: {exc}"
            return Sample(math.nan, receipt_stamp, now)
        return Sample(scaled(raw, spec.offset, spec.ratio), stamp, now)

    def reading(self, now: float) -> Reading | InputProblem:
        """What to assess now (normally called by :meth:`on_message` at the trigger)."""
        late = self.store.late(now)
        absent = {x.spec.quantity: x for x in late if x.spec.quantity in OPTIONAL}
        late = [x for x in late if x.spec.quantity not in OPTIONAL]
        if late:
            return InputProblem(ProblemKind.STALE, "; ".join(x.describe() for x in late))
        missing = [LateInput(s, None) for s in self.config.inputs
                   if self.store.get(s.quantity) is None]
        absent.update({x.spec.quantity: x for x in missing if x.spec.quantity in OPTIONAL})
        missing = [x for x in missing if x.spec.quantity not in OPTIONAL]
        if missing:  # within its timeout of the start: not late yet, but nothing to assess
            return InputProblem(ProblemKind.STALE, "; ".join(x.describe() for x in missing))
        values = {spec.quantity: math.nan if spec.quantity in absent
                  else self.store.get(spec.quantity).value for spec in self.config.inputs}
        for quantity, why in absent.items():  # "not measured", said in the reason
            self._errors[quantity] = why.lateness()
        for spec in self.config.inputs:
            if spec.quantity in _FINITE and not math.isfinite(values[spec.quantity]):
                why = self._errors.get(spec.quantity, f"value {values[spec.quantity]}")
                return InputProblem(ProblemKind.INVALID, f"input {spec.quantity.value} "
                                    f"({spec.describe()}): {why}")
        return self._reading(values)

    def _reading(self, v: dict[Quantity, float]) -> Reading | InputProblem:
        g = self.config.geometry
        delta, speed, r = (v[Quantity.STEERING_ANGLE], v[Quantity.LONGITUDINAL_SPEED],
                           v[Quantity.YAW_RATE])
        a_y = v.get(Quantity.LATERAL_ACCELERATION, math.nan)
        if math.isfinite(a_y):
            a_y = lateral_acceleration_at_cg(a_y, r, self.store.yaw_acceleration(), g)
        a_x, reason = self._longitudinal_acceleration(v, r)
        stamp = self.store.get(self.config.trigger).stamp
        sigma = v.get(Quantity.SIDESLIP_STDDEV, self.config.sideslip_stddev)
        if self.beta_source is BetaSource.MEASURED:
            beta = v[Quantity.SIDESLIP_ANGLE]
        elif self.beta_source is BetaSource.LATERAL_VELOCITY:
            v_y = lateral_velocity_at_cg(v[Quantity.LATERAL_VELOCITY], r, g.cg_offset_x)
            beta = sideslip_from_velocity(v_y, speed)
        else:
            beta, sigma = self._estimator(delta, speed, r, a_y, stamp,
                                          longitudinal_acceleration=a_x)
            if not math.isfinite(beta):
                return InputProblem(ProblemKind.INVALID, f"the estimator returned beta {beta}")
        return Reading(stamp, delta, speed, beta, sigma, r, v.get(Quantity.FRICTION, math.nan),
                       a_y, reason, a_x)

    def _longitudinal_acceleration(self, v: dict[Quantity, float], r: float
                                   ) -> tuple[float, str]:
        """a_x at the CG (NaN if not configured or not finite) and the reason to give."""
        spec = self.config.spec(Quantity.LONGITUDINAL_ACCELERATION)
        if spec is None:
            return math.nan, self.provenance
        a_x = v[Quantity.LONGITUDINAL_ACCELERATION]
        if math.isfinite(a_x):
            return longitudinal_acceleration_at_cg(a_x, r, self.store.yaw_acceleration(),
                                                   self.config.geometry), self.provenance
        # optional: a bad value means "not measured" (said), not an INVALID reading
        why = self._errors.get(spec.quantity, f"value {a_x}")
        return math.nan, (f"{self.provenance}; input {spec.quantity.value} ({spec.describe()}) "
                          f"not used: {why}")
