"""The one definition of loss of control: the sideslip bound.

Its default: a preset may set another with ``model.region.loss_of_control_sideslip_angle``
(:class:`~vehstab_core.model.params.RegionRange`; part of the model hash only when it differs
from this). The precompute writes the preset's value to the region file's header (key
``loss_of_control_sideslip_angle``), the prediction (:mod:`vehstab_core.region.prediction`) reads
it from there, and the evaluation (:mod:`vehstab_core.sim.evaluation`) takes it as its ``bound``.
"""

from __future__ import annotations

__all__ = ["LOSS_OF_CONTROL_SIDESLIP_ANGLE"]

LOSS_OF_CONTROL_SIDESLIP_ANGLE: float = 0.3
"""|beta| [rad] beyond which the car has lost control (a spin): 17 deg, far beyond what a
road car reaches in control on any surface."""
