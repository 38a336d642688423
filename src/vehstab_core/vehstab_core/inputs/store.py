"""The latest value of each input, with its stamp and the time it was received."""
from __future__ import annotations

from dataclasses import dataclass

from vehstab_core.inputs.specs import InputSpec, Quantity

__all__ = ["Sample", "LateInput", "LatestStore"]


@dataclass(frozen=True)
class Sample:
    """One value of an input."""

    value: float
    """After offset and ratio (:func:`vehstab_core.inputs.transforms.scaled`)."""
    stamp: float
    """Its message stamp, or the receipt time when the input has no stamp field [s]."""
    received: float
    """When it was received, on the caller's steady clock [s] (staleness is judged on it)."""


@dataclass(frozen=True)
class LateInput:
    """An input that is late: none received for longer than its timeout."""

    spec: InputSpec
    age: float | None
    """Seconds since its last value (None: never received)."""

    def lateness(self) -> str:
        """How late: ``late: last received 0.62 s ago (timeout 0.5 s)``."""
        when = "none received yet" if self.age is None else \
            f"last received {self.age:.2f} s ago"
        return f"late: {when} (timeout {self.spec.timeout:g} s)"

    def describe(self) -> str:
        """For a STALE reason: which input, on which topic, how late."""
        return f"input {self.spec.quantity.value} ({self.spec.describe()}) is {self.lateness()}"


class LatestStore:
    """Latest :class:`Sample` per quantity, and which inputs are late.

    Also keeps the yaw rate before the latest, for the yaw acceleration of the lever-arm
    correction.
    """

    def __init__(self, specs: tuple[InputSpec, ...]) -> None:
        self._specs = specs
        self._latest: dict[Quantity, Sample] = {}
        self._previous_yaw_rate: Sample | None = None
        self._started: float | None = None

    def put(self, quantity: Quantity, sample: Sample) -> None:
        """Record the newest value of ``quantity``."""
        if quantity is Quantity.YAW_RATE:
            self._previous_yaw_rate = self._latest.get(quantity)
        self._latest[quantity] = sample

    def get(self, quantity: Quantity) -> Sample | None:
        """The newest value of ``quantity`` (None before the first)."""
        return self._latest.get(quantity)

    def yaw_acceleration(self) -> float:
        """r' from the last two yaw rates by their stamps [rad/s^2]; 0 until there are two."""
        new, old = self._latest.get(Quantity.YAW_RATE), self._previous_yaw_rate
        if new is None or old is None or new.stamp <= old.stamp:
            return 0.0
        return (new.value - old.value) / (new.stamp - old.stamp)

    def late(self, now: float) -> list[LateInput]:
        """Inputs with no value for longer than their timeout at steady time ``now`` [s].

        An input never received counts from the first call (the start of the watch).
        """
        if self._started is None:
            self._started = now
        out = []
        for spec in self._specs:
            sample = self._latest.get(spec.quantity)
            since = self._started if sample is None else sample.received
            if now - since > spec.timeout:
                out.append(LateInput(spec, None if sample is None else now - sample.received))
        return out
