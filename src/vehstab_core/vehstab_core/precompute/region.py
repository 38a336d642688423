"""Precompute a stability region: everything a region file holds, from the analysis.

The layout of the result is described in :mod:`vehstab_core.region.table`, which loads it: the
bounding parts of the fold and Hopf curves (two-parameter continuation), the stable segments of
every branch on rows of speeds and columns of steering angles, the subcritical band, and the basin
shapes on a (|delta|, V_eff) grid. Rows, columns and basin nodes are independent tasks shared by a
process pool.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ..analysis.boundary import StabilityBoundary, stability_boundary
from ..analysis.branches import Parameter, StableSegment, bifurcation_diagram, stable_segments
from ..analysis.limits import GripLimit, GripLimitKind, Side, grip_limit
from ..model.axle import Axle
from ..model.params import ModelParams, model_hash
from ..numerics.continuation import ContinuationOptions
from ..phaseplane.basins import BasinOptions
from ..phaseplane.cycles import subcritical_band
from ..region.grip import LimitKind
from ..region.table import RegionGrid
from .basin_grid import NodeShape, node_basins, pack_nodes
from .prediction import escape_table, fold_piece_table

__all__ = ["precompute_region"]

Array = NDArray[np.float64]


def _pieces(param: Array, other: Array, mask: NDArray[np.bool_]) -> list[tuple[Array, Array]]:
    """Cut a curve (param, other) into runs where mask holds and param is strictly monotone.

    Returns (increasing param, other) per piece.
    """
    out = []
    n = param.size
    k = 0
    while k < n - 1:
        if not (mask[k] and mask[k + 1]) or param[k + 1] == param[k]:
            k += 1
            continue
        sign = np.sign(param[k + 1] - param[k])
        j = k + 1
        while j + 1 < n and mask[j + 1] and np.sign(param[j + 1] - param[j]) == sign:
            j += 1
        p, o = param[k:j + 1], other[k:j + 1]
        if sign < 0:
            p, o = p[::-1], o[::-1]
        out.append((p.copy(), o.copy()))
        k = j
    return out


# Rows and columns keep their branch points as the equilibrium's polyline: a finer step than a
# diagram's default makes the interpolated guess good enough for one or two Newton steps.
_LINE_OPTIONS = ContinuationOptions(step=0.005, max_step=0.015)


def _row_task(args) -> tuple[tuple[StableSegment, ...], GripLimit]:
    """A row's stable segments and the grip limit of its branch through delta = 0 (left side:
    the model is odd), from the one diagram."""
    params, v, dmax = args
    diag = bifurcation_diagram(params, Parameter.STEERING_ANGLE, longitudinal_speed=v,
                               parameter_range=(-dmax, dmax), options=_LINE_OPTIONS)
    grip = grip_limit(params, v, params.road.mu, side=Side.LEFT, max_steering_angle=dmax,
                      diagram=diag)
    return stable_segments(diag), grip


_KIND_CODE = {GripLimitKind.NONE: LimitKind.NONE, GripLimitKind.STABILITY: LimitKind.SPIN,
              GripLimitKind.PLOUGH: LimitKind.PLOUGH}


def _grip_arrays(grips: list[GripLimit]) -> dict[str, Array]:
    """The rows' grip limits as the region file stores them (region/grip.py)."""
    return {"row_grip_lateral_acceleration": np.array([g.max_lateral_acceleration
                                                       for g in grips], float),
            "row_grip_steering_angle": np.array([g.steering_angle for g in grips], float),
            "row_grip_kind": np.array([int(_KIND_CODE[g.kind]) for g in grips], np.int8),
            "row_grip_axle": np.array([int(g.limiting_axle or Axle.NONE) for g in grips],
                                      np.int8)}


def _column_task(args) -> tuple[StableSegment, ...]:
    params, d, vmin, vmax = args
    diag = bifurcation_diagram(params, Parameter.LONGITUDINAL_SPEED, steering_angle=d,
                               parameter_range=(vmin, vmax), options=_LINE_OPTIONS)
    return stable_segments(diag)


def _basin_task(args) -> list[NodeShape]:
    params, d, v, n_angles, band = args
    return node_basins(params, d, v, n_angles, band)


def _match_piece(pieces: list[tuple[Array, Array]], types: list[int], at: float, value: float,
                 kind: int) -> int:
    best, best_err = -1, 2e-3
    for i, (p, o) in enumerate(pieces):
        if types[i] != kind or not p[0] <= at <= p[-1]:
            continue
        err = abs(float(np.interp(at, p, o)) - value)
        if err < best_err:
            best, best_err = i, err
    return best


def _flatten_segments(per_line: list[tuple[StableSegment, ...]], at: Array, pieces, piece_types
                      ) -> dict[str, Array]:
    ptr, lo, hi, tlo, thi, plo, phi, poly_ptr, poly_p, poly_a = [0], [], [], [], [], [], [], [0], [], []
    for line, segs in zip(at, per_line):
        for s in segs:
            a, b, ta, tb = s.low, s.high, int(s.type_low), int(s.type_high)
            p, al = s.parameter, s.alpha_r
            lo.append(a)
            hi.append(b)
            tlo.append(ta)
            thi.append(tb)
            plo.append(_match_piece(pieces, piece_types, float(line), a, ta) if ta else -1)
            phi.append(_match_piece(pieces, piece_types, float(line), b, tb) if tb else -1)
            poly_p.extend(p.tolist())
            poly_a.extend(al.tolist())
            poly_ptr.append(len(poly_p))
        ptr.append(len(lo))
    return {"ptr": np.array(ptr, np.int32), "low": np.array(lo, float),
            "high": np.array(hi, float), "type_low": np.array(tlo, np.int32),
            "type_high": np.array(thi, np.int32), "piece_low": np.array(plo, np.int32),
            "piece_high": np.array(phi, np.int32), "poly_ptr": np.array(poly_ptr, np.int32),
            "poly_p": np.array(poly_p, float), "poly_a": np.array(poly_a, float)}


def _pack_pieces(pieces: list[tuple[Array, Array]], types: list[int]) -> dict[str, Array]:
    ptr = np.cumsum([0] + [p.size for p, _ in pieces]).astype(np.int32)
    cat = lambda k: np.concatenate([pc[k] for pc in pieces]) if pieces else np.empty(0)
    return {"ptr": ptr, "param": cat(0), "value": cat(1), "type": np.array(types, np.int32)}


@dataclass(frozen=True)
class _StoredCurves:
    """The boundary curves as a region file stores them, and their bounding pieces."""

    arrays: dict[str, Array]
    """curve_ptr, curve_type, curve_delta, curve_speed, curve_alpha_r, curve_bounds."""
    vpieces: list[tuple[Array, Array]] = field(default_factory=list)
    """Bounding pieces monotone in V_eff (rows): (V_eff, delta)."""
    vtypes: list[int] = field(default_factory=list)
    """BoundaryType value of each piece in vpieces."""
    dpieces: list[tuple[Array, Array]] = field(default_factory=list)
    """Bounding pieces monotone in delta (columns): (delta, V_eff)."""
    dtypes: list[int] = field(default_factory=list)
    """BoundaryType value of each piece in dpieces."""
    valpha: list[tuple[Array, Array]] = field(default_factory=list)
    """(V_eff, rear slip angle) along each piece of vpieces, same cuts (the fold states)."""


def _stored_curves(boundary: StabilityBoundary) -> _StoredCurves:
    """Curves as stored: bounding parts only; pieces monotone in V (rows) and in delta (columns)."""
    vpieces, vtypes, dpieces, dtypes, valpha = [], [], [], [], []
    curves: dict[str, list] = {"ptr": [0], "delta": [], "speed": [], "alpha_r": [], "bounds": [],
                               "type": []}
    for c in boundary.curves:
        kind = int(c.type)
        curves["delta"].extend(c.steering_angle.tolist())
        curves["speed"].extend(c.speed_eff.tolist())
        curves["alpha_r"].extend(c.alpha_r.tolist())
        curves["bounds"].extend(c.bounds_stability.astype(int).tolist())
        curves["ptr"].append(len(curves["delta"]))
        curves["type"].append(kind)
        for p in _pieces(c.speed_eff, c.steering_angle, c.bounds_stability):
            vpieces.append(p)
            vtypes.append(kind)
        valpha.extend(_pieces(c.speed_eff, c.alpha_r, c.bounds_stability))
        for p in _pieces(c.steering_angle, c.speed_eff, c.bounds_stability):
            dpieces.append(p)
            dtypes.append(kind)
    arrays = {"curve_ptr": np.array(curves["ptr"], np.int32),
              "curve_type": np.array(curves["type"], np.int32)}
    for k in ("delta", "speed", "alpha_r"):
        arrays[f"curve_{k}"] = np.array(curves[k], float)
    arrays["curve_bounds"] = np.array(curves["bounds"], np.uint8)
    return _StoredCurves(arrays, vpieces, vtypes, dpieces, dtypes, valpha)


class _TaskRunner:
    """Runs the row, column and basin tasks (in a process pool when worth it), reporting progress
    as the fraction of all tasks done."""

    def __init__(self, workers: int, total: int, say: Callable[[float, str], None]) -> None:
        self.workers, self.total, self.say, self.done = workers, total, say, 0

    def _tick(self, label: str) -> None:
        self.done += 1
        self.say(self.done / max(self.total, 1), f"region: {label}")

    def run(self, fn: Callable, tasks: list, label: str) -> list:
        """fn over tasks, results in task order."""
        out = []
        if self.workers > 1 and len(tasks) > 4:
            with ProcessPoolExecutor(max_workers=self.workers) as pool:
                for res in pool.map(fn, tasks,
                                    chunksize=max(1, len(tasks) // (8 * self.workers))):
                    out.append(res)
                    self._tick(label)
        else:
            for t in tasks:
                out.append(fn(t))
                self._tick(label)
        return out


def _line_arrays(rows: Array, cols: Array, row_segs: list, col_segs: list,
                 curves: _StoredCurves) -> dict[str, Array]:
    """The rows' and columns' stable segments and the curve pieces that bound them."""
    arrays: dict[str, Array] = {"row_speed": rows, "col_delta": cols}
    for k, v in _flatten_segments(row_segs, rows, curves.vpieces, curves.vtypes).items():
        arrays[f"row_{k}"] = v
    for k, v in _flatten_segments(col_segs, cols, curves.dpieces, curves.dtypes).items():
        arrays[f"col_{k}"] = v
    for k, v in _pack_pieces(curves.vpieces, curves.vtypes).items():
        arrays[f"vpiece_{k}"] = v
    for k, v in _pack_pieces(curves.dpieces, curves.dtypes).items():
        arrays[f"dpiece_{k}"] = v
    return arrays


def _band_and_basin_arrays(band_obj, bd: Array, bv: Array, basin_nodes: list,
                           n_angles: int) -> dict[str, Array]:
    """The subcritical band and the packed basin shapes."""
    ok = np.isfinite(band_obj.end_steering_angle)
    arrays = {"band_speed": band_obj.speed_eff[ok],
              "band_delta_hopf": band_obj.hopf_steering_angle[ok],
              "band_delta_end": band_obj.end_steering_angle[ok],
              "basin_delta": bd, "basin_speed": bv}
    for k, v in pack_nodes(basin_nodes, n_angles).items():
        arrays[f"basin_{k}"] = v
    return arrays


def precompute_region(params: ModelParams, grid: RegionGrid = RegionGrid(),
                      workers: int | None = None,
                      progress: Callable[[float, str], None] | None = None) -> dict[str, Any]:
    """Compute everything a region file holds; returns {"header": ..., "arrays": ...}.

    ``workers`` processes share the rows, columns and basin nodes (default: all cores).
    """
    ref = params.with_mu(params.road.mu_ref)
    workers = workers or os.cpu_count() or 1
    say = progress or (lambda f, t: None)
    say(0.0, "region: boundary curves")
    opts = ContinuationOptions(step=0.002, max_step=grid.curve_step)
    # Curves are traced a little beyond the table so that their pieces cover it to its edges
    # (a curve stops at the last continuation point inside its domain).
    boundary = stability_boundary(ref, speed_range=(0.9 * grid.speed_min, 1.05 * grid.speed_max),
                                  max_steering_angle=grid.max_steering_angle + 0.02, options=opts)
    curves = _stored_curves(boundary)
    rows, cols = grid.row_speeds(), grid.column_angles()
    bd, bv = grid.basin_grid()
    tasks_rows = [(ref, float(v), grid.max_steering_angle) for v in rows]
    tasks_cols = [(ref, float(d), grid.speed_min, grid.speed_max) for d in cols]
    say(0.02, "region: subcritical band")
    band_obj = _band_object(ref, grid)
    tasks_basin = [(ref, float(d), float(v), grid.basin_angles, band_obj) for v in bv for d in bd] \
        if grid.basins else []
    runner = _TaskRunner(workers, len(tasks_rows) + len(tasks_cols) + len(tasks_basin), say)
    row_out = runner.run(_row_task, tasks_rows, "steering structure")
    row_segs = [segs for segs, _ in row_out]
    col_segs = runner.run(_column_task, tasks_cols, "speed structure")
    basin_nodes = runner.run(_basin_task, tasks_basin, "basins") if tasks_basin else []
    arrays = _line_arrays(rows, cols, row_segs, col_segs, curves)
    arrays.update(curves.arrays)
    arrays.update(_grip_arrays([grip for _, grip in row_out]))
    arrays.update(_band_and_basin_arrays(band_obj, bd, bv, basin_nodes, grid.basin_angles))
    say(0.99, "region: fold normal forms")
    bound = params.region.loss_of_control_sideslip_angle
    arrays["vpiece_fold"] = fold_piece_table(ref, curves.vpieces, curves.valpha, curves.vtypes,
                                             bound)
    if grid.basins:  # the escape table is costly offline data like the basins (~30 CPU-s)
        speeds = min(grid.basin_speeds, grid.escape_speeds)
        escape = _TaskRunner(workers, speeds, lambda f, t: say(0.99 + 0.01 * f, t))
        arrays.update(escape_table(
            ref, grid.max_steering_angle, max(grid.basin_steering_step, grid.escape_steering_step),
            speeds, grid.speed_min, grid.speed_max, bound,
            map_fn=lambda fn, tasks: escape.run(fn, tasks, "escape table")))
    say(1.0, "region: done")
    header = {"model_hash": model_hash(params), "model": params.to_dict(),
              "grid": asdict(grid), "codim2_points": [p.to_dict() for p in boundary.points],
              "boundary_message": boundary.message,
              "basin_max_scaled_yaw_rate": BasinOptions().max_scaled_yaw_rate,
              "loss_of_control_sideslip_angle": bound}
    return {"header": header, "arrays": arrays}


def _band_object(params: ModelParams, grid: RegionGrid):
    """The subcritical band (delta > 0) on ``grid.band_speeds`` speeds (reference road)."""
    return subcritical_band(params, np.geomspace(grid.speed_min, grid.speed_max, grid.band_speeds),
                            max_steering_angle=grid.max_steering_angle)
