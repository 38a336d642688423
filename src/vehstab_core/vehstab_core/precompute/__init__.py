"""Building the stability region offline from the analysis and the phase plane (the input of :mod:`vehstab_core.region`)."""

from .basin_grid import NodeShape, NodeStar, node_basins, pack_nodes
from .prediction import (
    FOLD_COLUMNS, fold_piece_table, escape_table,
    ESCAPE_STATES, ESCAPE_MAX_SCALED_YAW_RATE, ESCAPE_STEP, ESCAPE_HORIZON
)
from .region import precompute_region

__all__ = [
    'NodeShape', 'NodeStar', 'node_basins', 'pack_nodes', 'FOLD_COLUMNS', 'fold_piece_table',
    'precompute_region', 'escape_table',
    'ESCAPE_STATES', 'ESCAPE_MAX_SCALED_YAW_RATE', 'ESCAPE_STEP', 'ESCAPE_HORIZON'
]
