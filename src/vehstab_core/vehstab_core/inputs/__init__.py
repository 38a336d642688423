"""The input layer: which topic, type and field each model input comes from, and how a stack's numbers become the model's (ROS-free; the ROS adapter is vehstab_ros.inputs)."""

from .fields import (
    FieldPath, Segment, TypeResolver, parse_field_path, check_field_path, extract, NUMERIC_TYPES,
    TIME_TYPE
)
from .layer import SideslipEstimator, Reading, ProblemKind, InputProblem, InputLayer, stamp_seconds
from .profiles import (
    Profile, PROFILES, PROFILE_NAMES, INPUT_KEYS, GLOBAL_KEYS, profile_settings,
    config_from_settings
)
from .specs import (
    Quantity, BetaSource, InputSpec, Geometry, InputConfig, REQUIRED, OPTIONAL,
    STANDARD_GRAVITY, PARAMETER_PREFIX
)
from .store import Sample, LateInput, LatestStore
from .transforms import (
    scaled, lateral_velocity_at_cg, lateral_acceleration_at_cg, longitudinal_acceleration_at_cg,
    sideslip_from_velocity
)

__all__ = [
    'FieldPath', 'Segment', 'TypeResolver', 'parse_field_path', 'check_field_path', 'extract',
    'NUMERIC_TYPES', 'TIME_TYPE', 'SideslipEstimator', 'Reading', 'ProblemKind', 'InputProblem',
    'InputLayer', 'stamp_seconds', 'Profile', 'PROFILES', 'PROFILE_NAMES', 'INPUT_KEYS',
    'GLOBAL_KEYS', 'profile_settings', 'config_from_settings', 'Quantity', 'BetaSource',
    'InputSpec', 'Geometry', 'InputConfig', 'REQUIRED', 'OPTIONAL', 'STANDARD_GRAVITY',
    'PARAMETER_PREFIX',
    'Sample', 'LateInput', 'LatestStore', 'scaled', 'lateral_velocity_at_cg',
    'lateral_acceleration_at_cg', 'longitudinal_acceleration_at_cg', 'sideslip_from_velocity'
]
