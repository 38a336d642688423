"""The online path: the precomputed region table and its file, the assessment of one state, the stateful monitor.

Importing this package pulls in neither the analysis nor continuation, matplotlib or rerun (a test checks)."""

from .assess import (
    Level, WarningRule, AssessOptions, Assessment, assess, steering_reference, StabilityMonitor,
    DecisionFlags, decision_flags, outside_reason, low_margin_reason, plough_reason, GripState,
    grip_state, limit_kind, not_applicable_reason,
    NO_BASIN_NOTE, REASON_SUBCRITICAL, REASON_STABLE, REASON_NO_EQUILIBRIUM, REASON_EDGE_OF_SEGMENT
)
from .basin_shapes import StarShape, BasinShape
from .basin_table import BasinTable
from .batch import BatchAssessment, assess_batch, concat_batches, warm_up
from .file import MAGIC, FORMAT_VERSION, write_region_file, read_region_file
from .grip import LimitKind, GripTable, GRIP_ARRAYS
from .prediction import (
    FoldTable, EscapeTable, MIX_WEIGHT, MAX_PREDICTION_TIME, NORMAL_FORM_MAX_COORDINATE,
    NORMAL_FORM_MAX_TRANSVERSE,
    fold_time_to_loss, integrated_time_to_loss
)
from .series import StateSeries, MonitorRun, run_monitor, stale_checks
from .table import RegionGrid, Region, load_region, region_from_computation, Segment

__all__ = [
    'Level', 'WarningRule', 'AssessOptions', 'Assessment', 'assess', 'steering_reference',
    'StabilityMonitor', 'DecisionFlags', 'decision_flags', 'outside_reason',
    'low_margin_reason', 'plough_reason', 'GripState', 'grip_state', 'limit_kind',
    'not_applicable_reason', 'NO_BASIN_NOTE', 'REASON_SUBCRITICAL', 'REASON_STABLE',
    'REASON_NO_EQUILIBRIUM', 'REASON_EDGE_OF_SEGMENT', 'StarShape', 'BasinShape', 'BasinTable',
    'BatchAssessment', 'assess_batch', 'concat_batches', 'warm_up', 'MAGIC', 'FORMAT_VERSION',
    'write_region_file', 'read_region_file', 'LimitKind', 'GripTable', 'GRIP_ARRAYS',
    'FoldTable', 'MAX_PREDICTION_TIME', 'NORMAL_FORM_MAX_COORDINATE',
    'NORMAL_FORM_MAX_TRANSVERSE', 'fold_time_to_loss', 'integrated_time_to_loss', 'StateSeries',
    'MonitorRun', 'run_monitor', 'stale_checks', 'RegionGrid', 'Region', 'load_region',
    'region_from_computation', 'Segment', 'EscapeTable', 'MIX_WEIGHT'
]
