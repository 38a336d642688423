"""The single-track vehicle model: parameters and presets, Pacejka tyres, the equations of motion, the reduction to one unknown."""

from .axle import Axle
from .escape import time_to_sideslip_bound
from .loss import LOSS_OF_CONTROL_SIDESLIP_ANGLE
from .params import (
    Vehicle, Tyre, Road, RegionRange, ModelParams, Preset, load_preset, parse_model_section,
    model_hash, preset_dir, flatten_section
)
from .planar import SPIN_OUT_SIDESLIP_ANGLE, PlanarField
from .reduction import (
    ReducedJet, reduced_jet, reduced_jet_scalar, linearisation_scalar, reduced_point,
    reduced_point_scalar, state_from_alpha_r, state_from_alpha_r_scalar
)
from .roots import StateBox, reference_equilibria
from .single_track import (
    TyreLaw, tyre_law, tyre_force, tyre_jet, tyre_jet_scalar, tyre_peak_force, rhs, jacobian,
    parameter_derivatives, multilinear_forms, slip_angles, axle_forces, utilisations,
    effective_speed, friction_scale, to_reference, from_reference, AxleGeometry
)

__all__ = [
    'Axle', 'time_to_sideslip_bound', 'LOSS_OF_CONTROL_SIDESLIP_ANGLE', 'Vehicle', 'Tyre', 'Road',
    'RegionRange', 'ModelParams', 'Preset', 'load_preset', 'parse_model_section', 'model_hash',
    'preset_dir', 'flatten_section', 'SPIN_OUT_SIDESLIP_ANGLE', 'PlanarField', 'ReducedJet', 'reduced_jet',
    'reduced_jet_scalar', 'linearisation_scalar', 'reduced_point', 'reduced_point_scalar',
    'state_from_alpha_r', 'state_from_alpha_r_scalar', 'StateBox', 'reference_equilibria',
    'TyreLaw', 'tyre_law', 'tyre_force', 'tyre_jet', 'tyre_jet_scalar', 'tyre_peak_force', 'rhs',
    'jacobian', 'parameter_derivatives', 'multilinear_forms', 'slip_angles', 'axle_forces',
    'utilisations', 'effective_speed', 'friction_scale', 'to_reference', 'from_reference',
    'AxleGeometry'
]
