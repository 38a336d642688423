"""Presentation (optional extras): matplotlib figures, rerun recordings and live views, region overlays."""

from .canvas import new_figure, save_figure
from .early_warning import MONITOR_STYLE, plot_operating_points
from .figures import plot_diagram, plot_diagrams, plot_boundary
from .fit_figures import plot_fit, plot_sideslip
from .fleet_figures import plot_critical_angles, write_report, WORST_EPISODES
from .limits import plot_limits
from .overlay import RegionFileOverlay, load_overlay
from .portrait import plot_phase_portrait, plot_cycle_family, plot_subcritical_band
from .rerun_live import DEFAULT_VIEWER_URL, LiveOptions, LiveSummary, LiveRerunView
from .rerun_view import (
    STATE_TYPE, COMMAND_TYPE, STATUS_TYPE, LEVEL_NAMES, LEVEL_COLORS, REGION_DELTA_SCALE,
    SERIES_STYLE, RegionOverlay, ConversionOptions, ConversionResult, ViewerError, log_to_rerun,
    build_blueprint, add_rerun_arguments, main_rerun
)

__all__ = [
    'new_figure', 'save_figure', 'MONITOR_STYLE', 'plot_operating_points', 'plot_diagram', 'plot_diagrams', 'plot_boundary', 'plot_fit',
    'plot_sideslip', 'plot_critical_angles', 'write_report', 'WORST_EPISODES', 'plot_limits',
    'RegionFileOverlay', 'load_overlay', 'plot_phase_portrait', 'plot_cycle_family',
    'plot_subcritical_band', 'DEFAULT_VIEWER_URL', 'LiveOptions', 'LiveSummary', 'LiveRerunView',
    'STATE_TYPE', 'COMMAND_TYPE', 'STATUS_TYPE', 'LEVEL_NAMES', 'LEVEL_COLORS',
    'REGION_DELTA_SCALE', 'SERIES_STYLE', 'RegionOverlay', 'ConversionOptions', 'ConversionResult',
    'ViewerError', 'log_to_rerun', 'build_blueprint', 'add_rerun_arguments', 'main_rerun'
]
