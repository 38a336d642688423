"""The precomputed stability region: what the monitor consults instead of solving anything.

Contents (all on the reference road; friction enters through V_eff = V_x sqrt(mu_ref / mu)):

* the bounding parts of the fold and Hopf curves from two-parameter continuation, stored as
  curves and cut into pieces monotone in V_eff (for steering lookups) and in delta (for speed
  lookups);
* the branch structure: on ``rows`` speeds, the stable segments in delta of every branch, each
  end tied to the curve piece that bounds it (or NONE at the edge of the table), with the
  equilibrium's rear slip angle along the segment; on ``columns`` steering angles (delta >= 0, the
  model is odd-symmetric) the stable segments in V_eff likewise;
* the subcritical band (between the Hopf curve and the curve where its unstable cycle ends);
* on every row, the grip limit of the stable branch through delta = 0 (largest steady a_y, the
  steering angle of its peak, plough or spin, the axle saturating first: region/grip.py);
* on a (delta, V_eff) grid, the stable equilibria and a radial basin shape around each, in the
  scaled state (beta, L r / V_x) [rad, rad], invariant under the friction scaling.

Critical values at an input come from the curve pieces (linear interpolation along curves traced
with a small step); the segment structure comes from the nearest row or column.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import __version__
from ..errors import RegionError
from ..model.loss import LOSS_OF_CONTROL_SIDESLIP_ANGLE
from ..model.params import ModelParams, RegionRange, parse_model_section
from ..model.roots import StateBox
from .basin_table import BasinTable
from .file import read_region_file, write_region_file
from .grip import GripTable
from .kernels import basin_arrays, kernel_backend
from .prediction import EscapeTable, FoldTable

__all__ = ["RegionGrid", "Region", "load_region", "region_from_computation", "Segment"]

Array = NDArray[np.float64]


_RANGE = RegionRange()


@dataclass(frozen=True)
class RegionGrid:
    """Resolution and extent of a region (stored in the file).

    The extent and spacing defaults are those of :class:`vehstab_core.model.params.RegionRange`
    (the preset's ``model.region``); :meth:`for_model` builds the grid a preset asks for.
    """

    speed_min: float = _RANGE.speed_min
    """Lowest effective speed of the table [m/s]."""
    speed_max: float = _RANGE.speed_max
    """Highest effective speed [m/s]."""
    max_steering_angle: float = _RANGE.steering_angle_max
    """Table covers |delta| <= this [rad]."""
    rows: int = _RANGE.rows
    """Speeds (geometric) at which the steering structure is computed."""
    columns: int = _RANGE.columns
    """Steering angles in [0, max] (denser near 0) at which the speed structure is computed."""
    basin_steering_step: float = _RANGE.basin_steering_step
    """Spacing of the basin grid in |delta| [rad]."""
    basin_speeds: int = _RANGE.basin_speeds
    """Speeds (geometric) of the basin grid."""
    basin_angles: int = 64
    """Rays of each star of a basin shape (see basin.py: up to three stars per shape)."""
    curve_step: float = 0.004
    """Largest continuation step of the stored curves (scaled arclength)."""
    basins: bool = True
    """Whether basin shapes are computed at all."""
    band_speeds: int = 48
    """Speeds (geometric) at which the end of the subcritical cycle is located."""
    escape_steering_step: float = 0.01
    """Finest spacing in |delta| of the prediction's escape table [rad] (the basin grid's
    spacing where that is coarser)."""
    escape_speeds: int = 16
    """Most speeds (geometric) of the escape table (the basin grid's count where fewer)."""

    @classmethod
    def for_model(cls, params: ModelParams, quick: bool = False, basins: bool = True
                  ) -> "RegionGrid":
        """The grid of a preset's ``model.region``; ``quick``: the same extent, coarse spacing
        (tests, previews: 61 rows, 41 columns, basin grid 0.01 rad x 16 speeds, subcritical
        band at 16 speeds, escape table 0.02 rad x 8 speeds)."""
        r = params.region
        grid = cls(speed_min=r.speed_min, speed_max=r.speed_max,
                   max_steering_angle=r.steering_angle_max, rows=r.rows, columns=r.columns,
                   basin_steering_step=r.basin_steering_step, basin_speeds=r.basin_speeds,
                   basins=basins)
        if quick:
            grid = replace(grid, rows=61, columns=41, basin_speeds=16,
                           basin_steering_step=max(0.01, r.basin_steering_step),
                           band_speeds=16, escape_steering_step=0.02, escape_speeds=8)
        return grid

    def row_speeds(self) -> Array:
        """The row speeds [m/s]."""
        return np.geomspace(self.speed_min, self.speed_max, self.rows)

    def column_angles(self) -> Array:
        """The column steering angles [rad]: quadratic spacing, dense at small |delta|."""
        return self.max_steering_angle * np.linspace(0.0, 1.0, self.columns) ** 2

    def basin_grid(self) -> tuple[Array, Array]:
        """(|delta| nodes [rad], V_eff nodes [m/s]) of the basin grid."""
        n = int(round(self.max_steering_angle / self.basin_steering_step)) + 1
        return (np.linspace(0.0, self.max_steering_angle, n),
                np.geomspace(self.speed_min, self.speed_max, self.basin_speeds))


@dataclass(frozen=True)
class Segment:
    """A stable segment at one row (in delta) or column (in V_eff) with its ends' curve pieces."""

    low: float
    high: float
    type_low: int
    type_high: int
    piece_low: int
    piece_high: int
    parameter: Array
    alpha_r: Array


# ---------------------------------------------------------------------------------------------
# Loaded region
# ---------------------------------------------------------------------------------------------


class _Pieces:
    """Curve pieces as Python lists (hot-path lookups use bisect, not numpy scalars)."""

    def __init__(self, arrays: dict[str, Array], prefix: str) -> None:
        ptr = arrays[f"{prefix}_ptr"].tolist()
        param, value = arrays[f"{prefix}_param"].tolist(), arrays[f"{prefix}_value"].tolist()
        self.param = [param[a:b] for a, b in zip(ptr[:-1], ptr[1:])]
        self.value = [value[a:b] for a, b in zip(ptr[:-1], ptr[1:])]
        self.type = arrays[f"{prefix}_type"].tolist()
        # (samples, values, first, last sample) per piece: values_at runs on every assessment
        # (twice), and a loop over these with the bounds at hand costs a third of calling at().
        self._spans = [(p, v, p[0], p[-1]) for p, v in zip(self.param, self.value)]

    def at(self, i: int, x: float) -> float | None:
        """The piece's value at x (linear interpolation), or None if x is outside it."""
        p = self.param[i]
        if not p[0] <= x <= p[-1]:
            return None
        k = min(max(bisect_right(p, x) - 1, 0), len(p) - 2)
        w = (x - p[k]) / (p[k + 1] - p[k])
        v = self.value[i]
        return v[k] + w * (v[k + 1] - v[k])

    def values_at(self, x: float) -> list[float | None]:
        """:meth:`at` of every piece at x (the segment ends of a line need several of them)."""
        out: list[float | None] = []
        for p, v, first, last in self._spans:  # at(), inlined: the same arithmetic
            if not first <= x <= last:
                out.append(None)
                continue
            k = min(max(bisect_right(p, x) - 1, 0), len(p) - 2)
            w = (x - p[k]) / (p[k + 1] - p[k])
            out.append(v[k] + w * (v[k + 1] - v[k]))
        return out


class _Lines:
    """Rows or columns of stable segments as lists of :class:`Segment`."""

    def __init__(self, arrays: dict[str, Array], prefix: str, at: Array) -> None:
        g = lambda k: arrays[f"{prefix}_{k}"].tolist()
        ptr, poly_ptr = g("ptr"), g("poly_ptr")
        lo, hi, tlo, thi, plo, phi = g("low"), g("high"), g("type_low"), g("type_high"), \
            g("piece_low"), g("piece_high")
        pp, pa = g("poly_p"), g("poly_a")
        self.at = at.tolist()
        self.lines: list[list[Segment]] = []
        for a, b in zip(ptr[:-1], ptr[1:]):
            self.lines.append([Segment(lo[s], hi[s], tlo[s], thi[s], plo[s], phi[s],
                                       pp[poly_ptr[s]:poly_ptr[s + 1]],
                                       pa[poly_ptr[s]:poly_ptr[s + 1]]) for s in range(a, b)])

    def nearest(self, x: float, log: bool) -> int:
        """Index of the line nearest to x (in log scale for speeds)."""
        return nearest_index(self.at, x, log)


def nearest_index(at: list[float], x: float, log: bool) -> int:
    """Index of the value of the increasing list ``at`` nearest to x (log scale if ``log``)."""
    k = bisect_right(at, x)
    if k <= 0:
        return 0
    if k >= len(at):
        return len(at) - 1
    if log:
        return k if math.log(at[k] / x) < math.log(x / at[k - 1]) else k - 1
    return k if at[k] - x < x - at[k - 1] else k - 1


@dataclass
class Region:
    """A loaded region file (see :func:`load_region`); read-only after construction."""

    header: dict[str, Any]
    arrays: dict[str, Array]
    path: Path | None = None
    params: ModelParams = field(init=False)
    grid: RegionGrid = field(init=False)

    def __post_init__(self) -> None:
        a = self.arrays
        try:
            self.params = parse_model_section(self.header["model"])
            self.grid = RegionGrid(**self.header["grid"])
            self.vpieces = _Pieces(a, "vpiece")
            self.dpieces = _Pieces(a, "dpiece")
            self.rows = _Lines(a, "row", a["row_speed"])
            self.cols = _Lines(a, "col", a["col_delta"])
            self.band = (a["band_speed"].tolist(), a["band_delta_hopf"].tolist(),
                         a["band_delta_end"].tolist())
            self.basin_delta = a["basin_delta"].tolist()
            self.basin_speed = a["basin_speed"].tolist()
            # Prediction data (absent from files computed before it existed: NaN times).
            self.folds = FoldTable(a, self.vpieces) if "vpiece_fold" in a else None
            self.escape = EscapeTable(a) if "escape_time" in a else None
            # Grip limits per row (absent from older files: NaN / NONE).
            self.grip = GripTable(a, self.rows.at)
            self.loss_bound = float(self.header.get("loss_of_control_sideslip_angle",
                                                    LOSS_OF_CONTROL_SIDESLIP_ANGLE))
            box = StateBox()
            self.basins = BasinTable(a, "basin", self.params.vehicle.wheelbase,
                                     (box.max_sideslip_angle, box.max_yaw_rate,
                                      float(self.header.get("basin_max_scaled_yaw_rate", 1.5))))
            self._has_basins = len(self.basins) > 0  # read on every assessment: kept
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            where = f"{self.path}: " if self.path else ""
            raise RegionError(f"{where}corrupt region file (missing or malformed {exc})") from None

    @property
    def hash(self) -> str:
        """Model hash the region was computed from."""
        return str(self.header["model_hash"])

    @property
    def has_basins(self) -> bool:
        """Whether basin shapes are stored."""
        return self._has_basins

    def preload_basins(self) -> None:
        """Build now, not on first use in the hot path, what the basin rule will use.

        With the compiled kernels (numba installed, region/kernels.py) that is their padded
        arrays alone: the scalar assessment then never touches the shapes, and rebuilding all
        of them (4661 in vehicle.vsr, ~0.5 ms each) was 2.2 s of every monitor's start for
        nothing. Without them (or with shapes the arrays cannot hold), every basin shape."""
        if self.has_basins and kernel_backend() == "numba" and basin_arrays(self).uniform:
            return
        for i in range(len(self.basins)):
            self.basins.shape(i)

    def save(self, path: str | Path) -> int:
        """Write the region to ``path``; returns the file size in bytes."""
        return write_region_file(path, self.header, self.arrays)


def load_region(path: str | Path, expected_hash: str | None = None) -> Region:
    """Load and verify a region file; raises :class:`RegionError` with a clear message."""
    head, arrays = read_region_file(path, expected_hash)
    return Region(head, dict(arrays), Path(path))


def region_from_computation(result: dict[str, Any], preset: str | None = None) -> Region:
    """Wrap the output of :func:`vehstab_core.precompute.precompute_region` as a :class:`Region` (not yet saved)."""


    header = dict(result["header"])
    header["preset"] = preset
    header["software_version"] = __version__
    return Region(header, dict(result["arrays"]))
