"""vehstab_core: lateral stability analysis of a single-track vehicle model (no ROS inside).

The subpackages show the architecture, lowest layer first (docs/architecture.md):

- :mod:`~vehstab_core.numerics` -- continuation and integrators, knowing nothing of vehicles;
- :mod:`~vehstab_core.model` -- parameters and presets, tyres, the equations of motion (units and
  sign conventions are stated once, in :mod:`vehstab_core.model.single_track`);
- :mod:`~vehstab_core.logs` -- MCAP logs without ROS;
- :mod:`~vehstab_core.region` -- the online path: region table and file, assessment, monitor;
- :mod:`~vehstab_core.analysis` -- equilibria, Lyapunov coefficients, branches, boundaries;
- :mod:`~vehstab_core.phaseplane` -- trajectories, manifolds, cycles, basins;
- :mod:`~vehstab_core.precompute` -- building a region from the analysis;
- :mod:`~vehstab_core.sim` -- simulation, manoeuvres, the envelope baseline, evaluation;
- :mod:`~vehstab_core.viz` and :mod:`~vehstab_core.cli` -- presentation and the `vehstab` command.

The names a user needs first are re-exported here. They load on first use (PEP 562), so that
``import vehstab_core.region`` stays free of the analysis and continuation machinery.
"""
from __future__ import annotations

import importlib
from typing import Any

from .errors import ConfigError, InputError, LogFileError, RegionError, VehstabError

__version__ = "0.1.0"

# Public name -> subpackage that defines it; imported on first attribute access.
_LAZY = {
    **dict.fromkeys(["ModelParams", "Preset", "Road", "Tyre", "Vehicle", "load_preset",
                     "model_hash"], "model"),
    **dict.fromkeys(["EquilibriaResult", "Equilibrium", "Kind", "StateBox", "find_equilibria",
                     "HopfCoefficient", "first_lyapunov_coefficient", "BifurcationDiagram",
                     "BifurcationPoint", "Parameter", "bifurcation_diagram", "StabilityBoundary",
                     "stability_boundary"], "analysis"),
    **dict.fromkeys(["Branch", "ContinuationOptions", "ContinuationProblem", "Event", "EventPoint",
                     "continuation"], "numerics"),
    **dict.fromkeys(["Region", "load_region", "assess", "Assessment", "Level",
                     "StabilityMonitor"], "region"),
}

__all__ = ["VehstabError", "ConfigError", "InputError", "RegionError", "LogFileError",
           *_LAZY, "__version__"]


def __getattr__(name: str) -> Any:
    try:
        package = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'vehstab_core' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{package}", __name__), name)  # lazy: PEP 562
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
