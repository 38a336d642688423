"""Fleet scale: many logs through the batch monitor on Dask, one table; variant sweeps.

dask.distributed is an optional extra (``vehstab_core[fleet]``), imported only when a scan or a
sweep runs."""

from .cluster import (
    PLUGIN_NAME, plugin_name, region_plugin, worker_region, connect, check_visible, Cluster
)
from .episodes import (
    RowKind, LogStatus, WARNING, Episode, LogSummaryRow, episodes, summarise, COLUMNS, to_record
)
from .logstates import (
    STATE_TYPE, StateSource, LogStates, LogExtent, log_extent, read_log_states
)
from .scan import ScanResult, find_logs, scan, Progress
from .scanlog import ScanOptions, WindowResult, scan_log, assess_window, finish_log, error_row
from .stacklog import (
    VEHSTAB_PROFILE, BETA_ORIGIN, StackInputs, stack_inputs, check_topics,
    read_stack_states
)
from .sweep import QUICK_GRID, Variant, precompute_variants, region_for_config, critical_curves
from .table import write_table, read_table

__all__ = [
    'PLUGIN_NAME', 'plugin_name', 'region_plugin', 'worker_region', 'connect', 'check_visible',
    'Cluster', 'RowKind', 'LogStatus', 'WARNING', 'Episode', 'LogSummaryRow', 'episodes',
    'summarise', 'COLUMNS', 'to_record', 'STATE_TYPE', 'StateSource', 'LogStates', 'LogExtent',
    'log_extent', 'read_log_states', 'ScanResult', 'find_logs', 'scan', 'Progress', 'ScanOptions',
    'WindowResult', 'scan_log', 'assess_window', 'finish_log', 'error_row', 'VEHSTAB_PROFILE',
    'BETA_ORIGIN', 'StackInputs', 'stack_inputs', 'check_topics',
    'read_stack_states', 'QUICK_GRID', 'Variant', 'precompute_variants', 'region_for_config',
    'critical_curves', 'write_table', 'read_table'
]
