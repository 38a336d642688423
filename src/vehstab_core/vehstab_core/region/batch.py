"""The assessment of many states at once: :func:`assess` over numpy arrays.

:func:`assess_batch` gives, for every element, the fields :func:`~vehstab_core.region.assess.assess`
gives for one state (levels identical, floats equal to rounding; a test checks 10,000 random
inputs and the edge cases). The common path is array-shaped and runs as numpy operations:

* the checks of the inputs, the expansion over unknown friction and beta +/- k sigma, and the
  worst case over that expansion;
* the nearest row's segments with their ends from the curve pieces (``_segment_ends``), the
  interpolated guess and the Newton refinement on h (every element iterates until its own step is
  below the tolerance, masks keep the converged ones fixed), eigenvalues, the speed limits from
  the nearest column, the subcritical band, the utilisations;
* the four-node basin rule when all four bracketing nodes hold the equilibrium: node shapes chosen
  by gather, the star polygons' signed distances and membership on padded arrays
  (:mod:`~vehstab_core.region.kernels`: compiled with numba when installed, else numpy).

  A node beyond a fold (missing the equilibrium) shrinks the others towards the saddle, found by
  a masked Newton from the other root of h's local parabola.

Elements on the rare paths are handed, one by one, to the scalar code (``_assess_one``), so that
there is one copy of those algorithms: the INVALID early returns (cheap, and their reasons quote
the input), and the complete root searches: Newton falling back to it within a hair of a fold,
or finding no saddle near one. :attr:`BatchAssessment.scalar_share` says how many took that road.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model.axle import Axle
from ..model.reduction import reduced_jet, reduced_point
from ..model.single_track import _NP, _jet, tyre_peak_force
from .assess import (NO_BASIN_NOTE, REASON_NO_EQUILIBRIUM, REASON_STABLE, REASON_SUBCRITICAL,
                     AssessOptions, Assessment, GripState, Level, _SEVERITY, _assess_one,
                     _basin_time_to_loss, _past_boundary_time_to_loss, _predicting, _row_segments,
                     WarningRule, assess, decision_flags, low_margin_reason,
                     not_applicable_reason, outside_reason, predictive_suffix)
from .grip import LimitKind
from .kernels import basin_arrays
from .table import Region

__all__ = ["BatchAssessment", "assess_batch", "concat_batches", "warm_up"]

Array = NDArray[np.float64]
_CHUNK = 4096
"""Elements per pass of the array path: bounds the padded basin arrays (3 stars x 64 rays)."""
_FLOATS = ("critical_steering_angle_left", "critical_steering_angle_right", "steering_margin",
           "critical_speed_lower", "critical_speed_upper", "speed_margin", "basin_distance",
           "basin_depth", "equilibrium_sideslip_angle", "equilibrium_yaw_rate",
           "front_utilisation", "rear_utilisation", "mu_used", "lateral_acceleration_margin",
           "time_to_loss_s")
_INTS = ("boundary_type_left", "boundary_type_right", "boundary_type_lower",
         "boundary_type_upper", "limit_kind", "saturating_axle")
_BOOLS = ("in_basin", "in_subcritical_region")
_SEV = np.array([_SEVERITY[Level(i)] for i in range(len(Level))])


@dataclass(frozen=True)
class BatchAssessment:
    """Every :class:`Assessment` field as an array of shape (N,) (eigenvalues (N, 2)).

    ``level`` holds the :class:`Level` values (int8), ``reason`` Python strings (object array).
    """

    level: NDArray[np.int8]
    reason: NDArray[np.object_]
    boundary_type_left: NDArray[np.int8]
    boundary_type_right: NDArray[np.int8]
    boundary_type_lower: NDArray[np.int8]
    boundary_type_upper: NDArray[np.int8]
    critical_steering_angle_left: Array
    critical_steering_angle_right: Array
    steering_margin: Array
    critical_speed_lower: Array
    critical_speed_upper: Array
    speed_margin: Array
    in_basin: NDArray[np.bool_]
    basin_distance: Array
    basin_depth: Array
    in_subcritical_region: NDArray[np.bool_]
    equilibrium_sideslip_angle: Array
    equilibrium_yaw_rate: Array
    eigenvalues_real: Array
    eigenvalues_imag: Array
    front_utilisation: Array
    rear_utilisation: Array
    mu_used: Array
    lateral_acceleration_margin: Array
    time_to_loss_s: Array
    """As :attr:`Assessment.time_to_loss_s` [s] (NaN unless the options predict)."""
    limit_kind: NDArray[np.int8]
    """:class:`LimitKind` values."""
    saturating_axle: NDArray[np.int8]
    """:class:`Axle` values."""
    scalar_share: float = 0.0
    """Fraction of the (expanded) evaluations that took the scalar road [-]."""
    early_share: float = 0.0
    """Fraction of the evaluations that were NOT_APPLICABLE (outside the table) [-]."""

    def __len__(self) -> int:
        return int(self.level.size)

    def at(self, i: int) -> Assessment:
        """Element ``i`` as an :class:`Assessment`."""
        kw = {k: float(getattr(self, k)[i]) for k in _FLOATS}
        kw.update({k: int(getattr(self, k)[i]) for k in _INTS})
        kw["limit_kind"] = LimitKind(kw["limit_kind"])
        kw["saturating_axle"] = Axle(kw["saturating_axle"])
        kw.update({k: bool(getattr(self, k)[i]) for k in _BOOLS})
        kw["eigenvalues_real"] = tuple(float(x) for x in self.eigenvalues_real[i])
        kw["eigenvalues_imag"] = tuple(float(x) for x in self.eigenvalues_imag[i])
        return Assessment(Level(int(self.level[i])), str(self.reason[i]), **kw)


def concat_batches(parts: list[BatchAssessment]) -> BatchAssessment:
    """The assessments of consecutive pieces of a series as one (scalar share weighted)."""
    names = [k for k in BatchAssessment.__dataclass_fields__
             if k not in ("scalar_share", "early_share")]
    n = sum(len(p) for p in parts)
    share = sum(p.scalar_share * len(p) for p in parts) / n if n else 0.0
    early = sum(p.early_share * len(p) for p in parts) / n if n else 0.0
    if not parts:
        empty = _Out(0)
        return BatchAssessment(**{k: getattr(empty, k) for k in empty.names()})
    return BatchAssessment(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in names},
                           scalar_share=share, early_share=early)


class _Out:
    """Mutable arrays being filled (one row per evaluation)."""

    def __init__(self, n: int) -> None:
        self.level = np.zeros(n, np.int8)
        self.reason = np.empty(n, object)
        for k in _FLOATS:
            setattr(self, k, np.full(n, np.nan))
        for k in _INTS:
            setattr(self, k, np.zeros(n, np.int8))
        for k in _BOOLS:
            setattr(self, k, np.zeros(n, bool))
        self.eigenvalues_real = np.full((n, 2), np.nan)
        self.eigenvalues_imag = np.full((n, 2), np.nan)

    def put_many(self, idx: NDArray[np.int64], items: list[Assessment]) -> None:
        """Assessment ``items[j]`` into row ``idx[j]``, one assignment per field."""
        if not items:
            return
        self.level[idx] = [int(a.level) for a in items]
        self.reason[idx] = [a.reason for a in items]
        for k in _FLOATS + _INTS + _BOOLS:
            getattr(self, k)[idx] = [getattr(a, k) for a in items]
        self.eigenvalues_real[idx] = [a.eigenvalues_real for a in items]
        self.eigenvalues_imag[idx] = [a.eigenvalues_imag for a in items]

    def names(self) -> tuple[str, ...]:
        return ("level", "reason") + _FLOATS + _INTS + _BOOLS + ("eigenvalues_real",
                                                                 "eigenvalues_imag")


def assess_batch(region: Region, steering_angle: ArrayLike, longitudinal_speed: ArrayLike,
                 sideslip_angle: ArrayLike, yaw_rate: ArrayLike, mu: ArrayLike | None = None,
                 sideslip_angle_stddev: ArrayLike = 0.0,
                 options: AssessOptions = AssessOptions()) -> BatchAssessment:
    """:func:`assess` on arrays (broadcast together, flattened): delta [rad], V_x [m/s], beta
    [rad], r [rad/s], mu [-] (None: the preset's for all; NaN elements: unknown, worst case),
    sigma_beta [rad]. Never raises for bad values: those elements are INVALID with the reason.
    """
    m_in = region.params.road.mu if mu is None else mu
    d, v, b, r, m, s = (a.ravel() for a in np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (steering_angle, longitudinal_speed,
                                                sideslip_angle, yaw_rate, m_in,
                                                sideslip_angle_stddev))))
    n = d.size
    out = _Out(n)
    bad = _invalid(d, v, b, r, m, s, options)
    bad_idx = np.flatnonzero(bad)  # the reason quotes the input: the scalar code words it
    out.put_many(bad_idx, [assess(region, d[i], v[i], b[i], r[i], m[i], s[i], options)
                           for i in bad_idx])
    good = np.flatnonzero(~bad)
    rows, owner, mus, betas = _expand(good, m[good], b[good], s[good], options)
    ev = _Out(rows)
    scalar = early = 0
    for a0 in range(0, rows, _CHUNK):
        sl = slice(a0, min(a0 + _CHUNK, rows))
        e = owner[sl]
        k, k_early = _evaluate(region, options, d[e], v[e], betas[sl], r[e], mus[sl], ev, sl)
        scalar, early = scalar + k, early + k_early
    _reduce_worst(ev, owner, out, good, m, s, options)
    return BatchAssessment(**{k: getattr(out, k) for k in out.names()},
                           scalar_share=scalar / rows if rows else 0.0,
                           early_share=early / rows if rows else 0.0)


def _invalid(d, v, b, r, m, s, opt: AssessOptions) -> NDArray[np.bool_]:
    with np.errstate(invalid="ignore"):
        return ~(np.isfinite(d) & np.isfinite(v) & np.isfinite(b) & np.isfinite(r)
                 & np.isfinite(s) & (s >= 0) & (v > 0) & (np.abs(b) < math.pi / 2)
                 & (np.abs(d) < opt.max_steering_angle) & ~np.isinf(m) & ~(m <= 0))


def _expand(good, m, b, s, opt: AssessOptions):
    """Rows of the worst-case expansion in the scalar order (mu outer, beta inner)."""
    lo, hi = opt.mu_interval
    k = max(opt.mu_samples, 2)
    grid = np.array([lo * (hi / lo) ** (i / (k - 1)) for i in range(k)])
    nm = np.where(np.isnan(m), k, 1)
    nb = np.where(s == 0, 1, 3)
    count = nm * nb
    owner_pos = np.repeat(np.arange(good.size), count)
    start = np.cumsum(count) - count
    c = np.arange(owner_pos.size) - start[owner_pos]
    im, ib = c // nb[owner_pos], c % nb[owner_pos]
    mus = np.where(nm[owner_pos] > 1, grid[np.minimum(im, k - 1)], m[owner_pos])
    ks = opt.sideslip_sigma_factor * s[owner_pos]
    b_own = b[owner_pos]
    betas = np.where(nb[owner_pos] == 1, b_own,
                     np.where(ib == 0, b_own - ks, np.where(ib == 1, b_own, b_own + ks)))
    return owner_pos.size, good[owner_pos], mus, betas


def _reduce_worst(ev: _Out, owner, out: _Out, good, m, s, opt: AssessOptions) -> None:
    """The worst row of each element (first wins ties, as in the scalar loop), reason suffixes."""
    if owner.size == 0:
        return
    start = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    count = np.diff(np.r_[start, owner.size])
    best = start.copy()
    sev = _SEV[ev.level]
    sm = np.where(np.isfinite(ev.steering_margin), ev.steering_margin, np.inf)
    bd = np.where(np.isfinite(ev.basin_distance), ev.basin_distance, np.inf)
    for c in range(1, int(count.max())):
        has = np.flatnonzero(count > c)
        cand, cur = start[has] + c, best[has]
        worse = (sev[cand] > sev[cur]) | ((sev[cand] == sev[cur]) & (
            (sm[cand] < sm[cur]) | ((sm[cand] == sm[cur]) & (bd[cand] < bd[cur]))))
        best[has[worse]] = cand[worse]
    dest = owner[start]
    for k in out.names():
        getattr(out, k)[dest] = getattr(ev, k)[best]
    lo, hi = opt.mu_interval
    mu_note = f" (mu unknown: worst case over [{lo:g}, {hi:g}])"
    sig_note = f" (beta +/- {opt.sideslip_sigma_factor:g} sigma)"
    unknown, sig = np.isnan(m[dest]), s[dest] > 0
    for flag, text in ((unknown & ~sig, mu_note), (sig & ~unknown, sig_note),
                       (unknown & sig, mu_note + sig_note)):
        idx = dest[flag]
        out.reason[idx] = out.reason[idx] + text


# ---------------------------------------------------------------------------------------------
# The array path of one evaluation (``_assess_one``)
# ---------------------------------------------------------------------------------------------


def _gather_interp(xs: Array, ys: Array, ptr: Array, seg: NDArray[np.int64], x: Array) -> Array:
    """``_interp`` of segment ``seg``'s polyline at x, for many segments at once (same rounding:
    the bracketing index comes from a search within the segment, the formula is the scalar's)."""
    lo, hi = ptr[seg], ptr[seg + 1]
    # bisect_right within each element's own segment, all elements at once
    a, z = lo.copy(), hi.copy()
    while True:
        open_ = a < z
        if not open_.any():
            break
        mid = (a + z) // 2
        right = open_ & (xs[np.minimum(mid, xs.size - 1)] <= x)
        a = np.where(right, mid + 1, a)
        z = np.where(open_ & ~right, mid, z)
    k = a - 1
    one = hi - lo == 1
    k = np.minimum(np.maximum(k, lo), np.maximum(hi - 2, lo))
    k1 = np.where(one, k, k + 1)
    dx = xs[k1] - xs[k]
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(dx != 0, (x - xs[k]) / np.where(dx != 0, dx, 1.0), 0.0)
    return np.where(one, ys[k], ys[k] + w * (ys[k1] - ys[k]))


class _Tables:
    """The region's segments, curve pieces and basin shapes as flat arrays (built once)."""

    def __init__(self, region: Region) -> None:
        self.vp = _PieceArrays(region.vpieces)
        self.dp = _PieceArrays(region.dpieces)
        self.rows = _LineArrays(region.rows)
        self.cols = _LineArrays(region.cols)
        self.band = tuple(np.asarray(x, float) for x in region.band)
        self.basin_delta = np.asarray(region.basin_delta)
        self.basin_speed = np.asarray(region.basin_speed)
        self.shapes = basin_arrays(region) if region.has_basins else None
        self.grip = _GripArrays(region)


class _GripArrays:
    """``region.grip`` (region/grip.py) on arrays, same rounding."""

    def __init__(self, region: Region) -> None:
        g = region.grip
        self.speed = np.asarray(g.speed, float)
        self.ay, self.delta = np.asarray(g.ay, float), np.asarray(g.delta, float)
        self.kind, self.axle = np.asarray(g.kind, np.int8), np.asarray(g.axle, np.int8)

    def state(self, v_eff, nearest, v, r, mu_scale) -> GripState:
        """``assess.grip_state`` of every element (``nearest``: the nearest rows)."""
        sp = self.speed
        k = np.clip(np.searchsorted(sp, v_eff, side="right") - 1, 0, sp.size - 2)
        w = (v_eff - sp[k]) / (sp[k + 1] - sp[k])

        def blend(ys):
            lo, hi = ys[k], ys[k + 1]
            return np.where(np.isnan(lo) | np.isnan(hi), ys[nearest], lo + w * (hi - lo))

        limit = blend(self.ay) * mu_scale
        return GripState(limit, limit - np.abs(v * r), blend(self.delta), self.kind[nearest],
                         self.axle[nearest])


class _PieceArrays:
    def __init__(self, pieces) -> None:
        self.n = len(pieces.param)
        self.param = [np.asarray(p, float) for p in pieces.param]
        self.value = [np.asarray(v, float) for v in pieces.value]
        self.type = np.asarray(pieces.type, np.int64)

    def at(self, x: Array) -> tuple[Array, NDArray[np.bool_]]:
        """(values (n_pieces, N), defined (n_pieces, N)): ``_Pieces.at`` of every piece."""
        # one row at least: a region without curves still indexes row 0 (never defined)
        val = np.full((max(self.n, 1), x.size), np.nan)
        ok = np.zeros((max(self.n, 1), x.size), bool)
        for i, (p, v) in enumerate(zip(self.param, self.value)):
            inside = (p[0] <= x) & (x <= p[-1])
            k = np.clip(np.searchsorted(p, x, side="right") - 1, 0, p.size - 2)
            w = (x - p[k]) / (p[k + 1] - p[k])
            val[i] = np.where(inside, v[k] + w * (v[k + 1] - v[k]), np.nan)
            ok[i] = inside
        return val, ok


class _LineArrays:
    def __init__(self, lines) -> None:
        self.at = np.asarray(lines.at, float)
        segs = [s for line in lines.lines for s in line]
        self.ptr = np.cumsum([0] + [len(line) for line in lines.lines])
        self.width = max(len(line) for line in lines.lines)
        g = lambda name: np.asarray([getattr(s, name) for s in segs])
        self.low, self.high = g("low").astype(float), g("high").astype(float)
        self.type_low, self.type_high = g("type_low").astype(int), g("type_high").astype(int)
        self.piece_low, self.piece_high = g("piece_low").astype(int), g("piece_high").astype(int)
        self.poly_ptr = np.cumsum([0] + [len(s.parameter) for s in segs])
        self.poly_p = np.concatenate([np.asarray(s.parameter, float) for s in segs])
        self.poly_a = np.concatenate([np.asarray(s.alpha_r, float) for s in segs])

    def nearest(self, x: Array, log: bool) -> NDArray[np.int64]:
        """:func:`~vehstab_core.region.table.nearest_index` on arrays."""
        at = self.at
        k = np.searchsorted(at, x, side="right")
        kc = np.clip(k, 1, at.size - 1)
        if log:
            up = np.log(at[kc] / x) < np.log(x / at[kc - 1])
        else:
            up = at[kc] - x < x - at[kc - 1]
        return np.where(k <= 0, 0, np.where(k >= at.size, at.size - 1, np.where(up, kc, kc - 1)))


def _segment_ends(lines: _LineArrays, pieces: _PieceArrays, pv, pok, seg, x, edges):
    """``assess._segment_ends`` for one segment per element (``seg`` indices)."""
    e_lo, e_hi = edges
    n = x.size
    col = np.arange(n)

    def end(piece, fallback):
        has = piece >= 0
        pi = np.where(has, piece, 0)
        val, ok = pv[pi, col], pok[pi, col]
        return np.where(has & ok, val, fallback), has & ~ok

    lo, out_lo = end(lines.piece_low[seg], lines.low[seg])
    hi, out_hi = end(lines.piece_high[seg], lines.high[seg])
    t_lo, t_hi = lines.type_low[seg].copy(), lines.type_high[seg].copy()
    lo = np.where(out_lo, e_lo, lo)
    t_lo[out_lo] = 0
    hi = np.where(out_hi, e_hi, hi)
    t_hi[out_hi] = 0
    clamp = lo <= e_lo
    lo, t_lo = np.where(clamp, e_lo, lo), np.where(clamp, 0, t_lo)
    clamp = hi >= e_hi
    hi, t_hi = np.where(clamp, e_hi, hi), np.where(clamp, 0, t_hi)
    within = (lo < x) & (x < hi)
    for i in range(pieces.n):  # crossings of other pieces cut the segment, in piece order
        val = pv[i]
        cut = within & (lines.piece_low[seg] != i) & (lines.piece_high[seg] != i) & pok[i] & (
            lo < val) & (val < hi)
        below = cut & (val <= x)
        above = cut & ~(val <= x)
        lo, t_lo = np.where(below, val, lo), np.where(below, pieces.type[i], t_lo)
        hi, t_hi = np.where(above, val, hi), np.where(above, pieces.type[i], t_hi)
    return lo, hi, t_lo, t_hi


def _newton(p, a, d, v_eff, max_step: float, tol: float, iterations: int):
    """``assess._newton_on_h`` element-wise: (root, trace, det, r_ref, converged)."""
    n = a.size
    a = a.copy()
    done = np.zeros(n, bool)
    fail = np.zeros(n, bool)
    tr, det, r_ref = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    act = np.arange(n)
    for _ in range(iterations):
        if act.size == 0:
            break
        h, h_a, t_, d_, r_ = reduced_point(p, a[act], d[act], v_eff[act])
        zero = h_a == 0
        fail[act[zero]] = True
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.maximum(-max_step, np.minimum(max_step, h / h_a))
        keep = ~zero
        a[act[keep]] -= step[keep]
        conv = keep & (np.abs(step) < tol)
        ca = act[conv]
        done[ca] = True
        tr[ca], det[ca], r_ref[ca] = t_[conv], d_[conv], r_[conv]
        act = act[keep & ~conv]
    return a, tr, det, r_ref, done & ~fail


def _utilisations(p, d, v, beta, r):
    veh = p.vehicle
    af = beta + veh.front_axle_distance * r / v - d
    ar = beta - veh.rear_axle_distance * r / v
    ff = _jet(_NP, p.tyre_front, af, 0)[0]
    fr = _jet(_NP, p.tyre_rear, ar, 0)[0]
    return np.abs(ff) / tyre_peak_force(p.tyre_front), np.abs(fr) / tyre_peak_force(p.tyre_rear)


def warm_up(region: Region) -> None:
    """Build the batch path's flat tables now (about a second with basins) rather than in the
    first call, and compile or load the basin kernels (region/kernels.py). The basin shapes
    themselves are not rebuilt: the array path reads the packed arrays, and the rare elements
    on the scalar road rebuild the few shapes they use."""
    t = _tables(region)
    if t.shapes is not None and t.shapes.uniform:  # the first call compiles or loads the kernels
        t.shapes.signed_distance(np.zeros(1, np.int64), np.zeros(1), np.zeros(1), np.ones(1))
        t.shapes.contains(np.zeros(1, np.int64), np.zeros(1), np.zeros(1), np.ones(1))


def _tables(region: Region) -> _Tables:
    t = getattr(region, "_batch_tables", None)
    if t is None:
        t = _Tables(region)
        region._batch_tables = t  # the region is read-only after loading: cache beside it
    return t


def _evaluate(region: Region, opt: AssessOptions, d, v, beta, r, mu, ev: _Out, sl: slice
              ) -> tuple[int, int]:
    """Fill rows ``sl`` of ``ev`` (one ``_assess_one`` each); returns how many went scalar, and
    how many were NOT_APPLICABLE (on the array path too)."""
    t = _tables(region)
    p, g, veh = region.params, region.grid, region.params.vehicle
    n = d.size
    root = np.sqrt(mu / p.road.mu_ref)
    v_eff = v / root
    uf, ur = _utilisations(p, d, v, beta, r)
    low, high = v_eff < g.speed_min, v_eff > g.speed_max
    wide = np.abs(d) > g.max_steering_angle
    na = low | high | wide
    early = int(na.sum())
    slow = np.zeros(n, bool)  # the rare paths below: the scalar code
    kappa = veh.wheelbase * r / v
    eq = _equilibrium(region, t, d, v_eff, beta, kappa, na)
    slow |= eq.none
    fast = ~slow & ~eq.noeq & ~na
    grip = t.grip.state(v_eff, t.rows.nearest(np.where(na, g.speed_min, v_eff), log=True), v, r,
                        mu / p.road.mu_ref)
    res = _structure(region, t, opt, d, v, v_eff, root, beta, r, eq, fast, grip)
    slow |= res.pop("scalar")
    idx = np.arange(sl.start, sl.stop)
    done = fast & ~slow
    for k, val in res.items():
        getattr(ev, k)[idx[done]] = val[done]
    _no_equilibrium(region, t, ev, idx, d, v_eff, eq, grip)
    _not_applicable(g, ev, idx, v, v_eff, d, low, high, wide)
    ev.front_utilisation[idx[~slow]] = uf[~slow]
    ev.rear_utilisation[idx[~slow]] = ur[~slow]
    ev.mu_used[idx[~slow]] = mu[~slow]
    road = np.flatnonzero(slow)
    ev.put_many(idx[road], [_assess_one(region, float(d[i]), float(v[i]), float(beta[i]),
                                        float(r[i]), float(mu[i]), opt) for i in road])
    if _predicting(opt):
        _time_to_loss(region, opt, ev, idx, d, v_eff, beta, r / root, root, eq, done, eq.noeq)
    return int(slow.sum()), early


def _time_to_loss(region: Region, opt: AssessOptions, ev: _Out, idx, d, v_eff, beta, r_ref,
                  root, eq: _Eq, with_eq, no_eq) -> None:
    """``time_to_loss_s`` of the array-path rows (the scalar rows have theirs), by the scalar
    functions element by element (the prediction's integrations are scalar code), then the
    PREDICTIVE rule on every row."""
    for i in np.flatnonzero(with_eq):
        j = int(idx[i])
        t = _basin_time_to_loss(region, opt, bool(ev.in_basin[j]),
                                bool(ev.in_subcritical_region[j]), float(d[i]),
                                float(v_eff[i]), float(beta[i]), float(r_ref[i]),
                                (float(eq.b_eq[i]), float(eq.r_ref[i])))
        ev.time_to_loss_s[j] = t / float(root[i])
    for i in np.flatnonzero(no_eq):
        di, vi = float(d[i]), float(v_eff[i])
        t = _past_boundary_time_to_loss(region, _row_segments(region, di, vi), di, vi,
                                        float(beta[i]), float(r_ref[i]))
        ev.time_to_loss_s[int(idx[i])] = t / float(root[i])
    if opt.warning_rule is not WarningRule.PREDICTIVE:
        return
    t, h = ev.time_to_loss_s[idx], opt.prediction_horizon
    for k in np.flatnonzero((ev.level[idx] == Level.UNSTABLE) & ~np.isnan(t) & (t > h)):
        j = int(idx[k])
        ev.level[j] = Level.LOW_MARGIN
        ev.reason[j] = ev.reason[j] + predictive_suffix(float(t[k]), h)


def _not_applicable(g, ev: _Out, idx, v, v_eff, d, low, high, wide) -> None:
    """The NOT_APPLICABLE rows, reasons worded by the scalar code's function."""
    for i in np.flatnonzero(low | high | wide):
        ev.level[idx[i]] = Level.NOT_APPLICABLE
        ev.reason[idx[i]] = not_applicable_reason(g, d[i], v[i], v_eff[i])


@dataclass
class _Eq:
    none: NDArray[np.bool_]
    lo: Array
    hi: Array
    t_lo: NDArray[np.int64]
    t_hi: NDArray[np.int64]
    a: Array
    b_eq: Array
    r_ref: Array
    tr: Array
    det: Array
    noeq: NDArray[np.bool_] | None = None
    """No segment of the nearest row holds delta (``_no_equilibrium``'s second case)."""
    ends: list | None = None
    """(has, lo, hi, t_lo, t_hi) of every slot of the nearest row."""


def _equilibrium(region: Region, t: _Tables, d, v_eff, beta, kappa, skip) -> _Eq:
    """The nearest row's segments holding delta and the stable equilibrium nearest the state."""
    p, g, veh = region.params, region.grid, region.params.vehicle
    n = d.size
    row = t.rows.nearest(np.where(skip, g.speed_min, v_eff), log=True)
    pv, pok = t.vp.at(v_eff)
    best = np.full(n, np.inf)
    found = np.zeros(n, bool)
    shape = lambda: np.full(n, np.nan)
    e = _Eq(np.zeros(n, bool), shape(), shape(), np.zeros(n, np.int64), np.zeros(n, np.int64),
            shape(), shape(), shape(), shape(), shape())
    fallback = np.zeros(n, bool)
    edges = (-g.max_steering_angle, g.max_steering_angle)
    any_inside = np.zeros(n, bool)
    ends = []
    for j in range(t.rows.width):
        has = ~skip & (t.rows.ptr[row] + j < t.rows.ptr[row + 1])
        seg = np.where(has, t.rows.ptr[row] + j, 0)
        lo, hi, t_lo, t_hi = _segment_ends(t.rows, t.vp, pv, pok, seg, d, edges)
        ends.append((has, lo, hi, t_lo, t_hi))
        holds = has & (lo < d) & (d < hi)
        any_inside |= holds
        cand = np.flatnonzero(holds)
        if cand.size == 0:
            continue
        guess = _gather_interp(t.rows.poly_p, t.rows.poly_a, t.rows.poly_ptr, seg[cand], d[cand])
        a, tr, det, r_ref, ok = _newton(p, guess, d[cand], v_eff[cand], 0.05, 1e-9, 12)
        good = ok & (tr < 0) & (det > 0) & (np.abs(a - guess) < 0.1)
        fallback[cand[~good]] = True  # the complete root search: scalar
        stable = good & (tr < 0) & (det > 0)
        c = cand[stable]
        b_eq = a[stable] + veh.rear_axle_distance * r_ref[stable] / v_eff[c]
        k_eq = veh.wheelbase * r_ref[stable] / v_eff[c]
        dist = np.hypot(beta[c] - b_eq, kappa[c] - k_eq)
        win = dist < best[c]
        w = c[win]
        best[w] = dist[win]
        found[w] = True
        e.lo[w], e.hi[w], e.t_lo[w], e.t_hi[w] = lo[w], hi[w], t_lo[w], t_hi[w]
        e.a[w], e.b_eq[w], e.r_ref[w] = a[stable][win], b_eq[win], r_ref[stable][win]
        e.tr[w], e.det[w] = tr[stable][win], det[stable][win]
    e.noeq = ~skip & ~any_inside
    # a holding segment without a stable root from Newton: the complete search (scalar)
    e.none = ~skip & any_inside & (~found | fallback)
    e.ends = ends
    return e


def _no_equilibrium(region: Region, t: _Tables, ev: _Out, rows, d, v_eff, eq: _Eq,
                    grip: GripState) -> None:
    """``assess._no_equilibrium`` when no segment holds delta: the nearest segment ends above
    and below (the smallest (low, type) at or above delta, the largest (high, type) at or
    below), where stability is regained."""
    m = eq.noeq
    n = d.size
    left, tl = np.full(n, np.inf), np.zeros(n, np.int64)
    right, tr = np.full(n, -np.inf), np.zeros(n, np.int64)
    for has, lo, hi, t_lo, t_hi in eq.ends:
        up = has & (lo >= d) & ((lo < left) | ((lo == left) & (t_lo < tl)))
        left, tl = np.where(up, lo, left), np.where(up, t_lo, tl)
        dn = has & (hi <= d) & ((hi > right) | ((hi == right) & (t_hi > tr)))
        right, tr = np.where(dn, hi, right), np.where(dn, t_hi, tr)
    idx = rows[m]
    ev.level[idx] = Level.UNSTABLE
    ev.reason[idx] = REASON_NO_EQUILIBRIUM
    ev.boundary_type_left[idx], ev.boundary_type_right[idx] = tl[m], tr[m]
    ev.critical_steering_angle_left[idx] = left[m]
    ev.critical_steering_angle_right[idx] = right[m]
    ev.steering_margin[idx] = -np.minimum(left - d, d - right)[m]
    ev.in_basin[idx] = False
    ev.in_subcritical_region[idx] = _in_band(t, np.abs(d), v_eff)[m]
    ev.lateral_acceleration_margin[idx] = grip.margin[m]
    ev.saturating_axle[idx] = grip.axle[m]
    ev.limit_kind[idx] = np.where((tl[m] != 0) | (tr[m] != 0), LimitKind.SPIN, LimitKind.NONE)


def _structure(region: Region, t: _Tables, opt: AssessOptions, d, v, v_eff, root, beta, r,
               eq: _Eq, fast, grip: GripState) -> dict:
    """Every field but the utilisations and mu of the elements with an equilibrium (``fast``)."""
    veh = region.params.vehicle
    n = d.size
    disc = 0.25 * eq.tr * eq.tr - eq.det
    sq = np.sqrt(np.abs(disc))
    real = disc >= 0
    ev_re = np.where(real[:, None], np.stack([(0.5 * eq.tr - sq) * root,
                                              (0.5 * eq.tr + sq) * root], axis=1),
                     np.stack([0.5 * eq.tr * root] * 2, axis=1))
    ev_im = np.where(real[:, None], 0.0, np.stack([-sq * root, sq * root], axis=1))
    left = np.where(eq.t_hi != 0, eq.hi, np.inf)
    right = np.where(eq.t_lo != 0, eq.lo, -np.inf)
    steer_margin = np.minimum(d - right, left - d)
    a_signed = np.where(d >= 0, eq.a, -eq.a)
    v_lo, v_hi, t_lo, t_hi = _speed_limits(region, t, np.abs(d), v_eff, a_signed, fast)
    crit_lower = np.where(t_lo != 0, v_lo * root, -np.inf)
    crit_upper = np.where(t_hi != 0, v_hi * root, np.inf)
    speed_margin = np.minimum(v - crit_lower, crit_upper - v)
    in_band = _in_band(t, np.abs(d), v_eff)
    k_eq = veh.wheelbase * eq.r_ref / v_eff
    margin = np.where(in_band, 0.0, opt.basin_edge_margin)
    if t.shapes is not None:
        in_basin, bdist, bdepth, missing = _basin(region, t, d, v_eff, beta, r, v, eq.b_eq,
                                                  k_eq, margin, fast)
    else:
        in_basin, bdist, bdepth = np.zeros(n, bool), np.full(n, np.nan), np.full(n, np.nan)
        missing = np.zeros(n, bool)
    level, reason, kind = _decide(region, opt, d, left, right, steer_margin, speed_margin,
                                  in_basin, bdist, bdepth, in_band, fast & ~missing, grip)
    return dict(level=level, reason=reason, boundary_type_left=eq.t_hi,
                boundary_type_right=eq.t_lo, boundary_type_lower=t_lo, boundary_type_upper=t_hi,
                critical_steering_angle_left=left, critical_steering_angle_right=right,
                steering_margin=steer_margin, critical_speed_lower=crit_lower,
                critical_speed_upper=crit_upper, speed_margin=speed_margin, in_basin=in_basin,
                basin_distance=bdist, basin_depth=bdepth, in_subcritical_region=in_band,
                equilibrium_sideslip_angle=eq.b_eq, equilibrium_yaw_rate=eq.r_ref * root,
                eigenvalues_real=ev_re, eigenvalues_imag=ev_im,
                lateral_acceleration_margin=grip.margin, limit_kind=kind,
                saturating_axle=grip.axle, scalar=missing)


def _speed_limits(region: Region, t: _Tables, d_abs, v_eff, a_eq, fast):
    """``assess._speed_limits``: the nearest column's segment holding V_eff whose equilibrium is
    nearest to ours; (V_eff, V_eff, 1, 1) when none holds it."""
    g = region.grid
    n = d_abs.size
    col = t.cols.nearest(np.where(fast, d_abs, 0.0), log=False)
    pv, pok = t.dp.at(d_abs)
    best = np.full(n, np.inf)
    found = np.zeros(n, bool)
    out = [v_eff.copy(), v_eff.copy(), np.ones(n, np.int64), np.ones(n, np.int64)]
    for j in range(t.cols.width):
        has = fast & (t.cols.ptr[col] + j < t.cols.ptr[col + 1])
        seg = np.where(has, t.cols.ptr[col] + j, 0)
        lo, hi, t_lo, t_hi = _segment_ends(t.cols, t.dp, pv, pok, seg, v_eff,
                                           (g.speed_min, g.speed_max))
        c = np.flatnonzero(has & (lo <= v_eff) & (v_eff <= hi))
        if c.size == 0:
            continue
        err = np.abs(_gather_interp(t.cols.poly_p, t.cols.poly_a, t.cols.poly_ptr, seg[c],
                                    v_eff[c]) - a_eq[c])
        win = ~found[c] | (err < best[c])
        w = c[win]
        best[w], found[w] = err[win], True
        for arr, val in zip(out, (lo, hi, t_lo, t_hi)):
            arr[w] = val[w]
    return tuple(out)


def _interp_sorted(xs: Array, ys: Array, x: Array) -> Array:
    """``assess._interp`` on arrays, same rounding."""
    if xs.size == 1:
        return np.full(x.shape, ys[0])
    k = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, xs.size - 2)
    dx = xs[k + 1] - xs[k]
    w = np.where(dx != 0, (x - xs[k]) / np.where(dx != 0, dx, 1.0), 0.0)
    return ys[k] + w * (ys[k + 1] - ys[k])


def _in_band(t: _Tables, d_abs, v_eff):
    speeds, dh, de = t.band
    if speeds.size < 2:
        return np.zeros(d_abs.shape, bool)
    a, b = _interp_sorted(speeds, dh, v_eff), _interp_sorted(speeds, de, v_eff)
    return (speeds[0] <= v_eff) & (v_eff <= speeds[-1]) & (np.minimum(a, b) < d_abs) & (
        d_abs < np.maximum(a, b))


def _decide(region: Region, opt: AssessOptions, d, left, right, steer_margin, speed_margin,
            in_basin, bdist, bdepth, in_band, rows, grip: GripState
            ) -> tuple[NDArray[np.int8], NDArray, NDArray[np.int8]]:
    """Level, reason and limit kind of the elements ``rows``: the scalar rule
    (``decision_flags``, ``limit_kind``) on arrays, its reasons worded by the same functions."""
    n = d.size
    level = np.zeros(n, np.int8)
    reason = np.empty(n, object)
    note = "" if region.has_basins else NO_BASIN_NOTE
    steer_ref = np.where(left - d <= d - right, np.abs(left), np.abs(right))
    steer_abs = np.abs(d)
    f = decision_flags(opt, region.has_basins, in_basin, in_band, steer_margin, steer_ref,
                       speed_margin, bdist, bdepth, steer_abs, grip)
    kind = np.where(f.outside, LimitKind.SPIN, np.where(
        grip.kind == LimitKind.PLOUGH, LimitKind.PLOUGH,
        np.where(steer_ref < np.inf, LimitKind.SPIN, LimitKind.NONE))).astype(np.int8)
    unstable = rows & f.outside
    band = rows & f.subcritical
    low = rows & ~unstable & ~band & (f.low_steering | f.low_speed | f.low_basin | f.low_grip)
    stable = rows & ~unstable & ~band & ~low
    level[unstable] = Level.UNSTABLE
    level[band] = Level.SUBCRITICAL
    level[low] = Level.LOW_MARGIN
    level[stable] = Level.STABLE
    for i in np.flatnonzero(unstable):
        reason[i] = outside_reason(bdist[i])
    reason[band] = REASON_SUBCRITICAL + note
    reason[stable] = REASON_STABLE + note
    for i in np.flatnonzero(low):  # the reason quotes the margins
        gi = GripState(grip.limit[i], grip.margin[i], grip.peak_steering_angle[i],
                       grip.kind[i], grip.axle[i])
        reason[i] = low_margin_reason(bool(f.low_steering[i]), bool(f.low_speed[i]),
                                      bool(f.low_basin[i]), steer_margin[i], steer_ref[i],
                                      speed_margin[i], bdist[i], bdepth[i], note,
                                      bool(f.low_grip[i]), steer_abs[i], gi)
    return level, reason, kind


# ---------------------------------------------------------------------------------------------
# Basins (``assess._basin`` when all four bracketing nodes hold the equilibrium)
# ---------------------------------------------------------------------------------------------


def _basin(region: Region, t: _Tables, d, v_eff, beta, r, v, b_eq, k_eq, margin, fast):
    """(inside, distance, depth, needs the scalar road) of ``assess._basin``; the scalar road
    when a bracketing node lacks the equilibrium and Newton finds no saddle (the complete
    search)."""
    sa = t.shapes
    n = d.size
    inside = np.zeros(n, bool)
    dist, depth = np.full(n, np.nan), np.full(n, np.nan)
    missing = np.zeros(n, bool)
    if not sa.uniform:
        return inside, dist, depth, fast.copy()
    e = np.flatnonzero(fast)
    if e.size == 0:
        return inside, dist, depth, missing
    sgn = np.where(d[e] < 0, -1.0, 1.0)
    de, be, re_, bq, kq = (sgn * x[e] for x in (d, beta, r, b_eq, k_eq))
    ve, vv = v_eff[e], v[e]
    bd, bv = t.basin_delta, t.basin_speed
    nd = bd.size
    i = np.clip(np.searchsorted(bd, de, side="right") - 1, 0, nd - 2)
    j = np.clip(np.searchsorted(bv, ve, side="right") - 1, 0, bv.size - 2)
    wi = (de - bd[i]) / (bd[i + 1] - bd[i])
    wj = np.log(ve / bv[j]) / np.log(bv[j + 1] / bv[j])
    wheelbase = region.params.vehicle.wheelbase
    to_r = vv / wheelbase
    off_b, off_k = be - bq, wheelbase * re_ / vv - kq
    corners = [(jj, ii) for jj in (0, 1) for ii in (0, 1)]
    sh = np.stack([sa.node_shape((j + jj) * nd + i + ii, bq, kq) for jj, ii in corners], axis=1)
    far = np.stack([np.abs(ii - wi) + np.abs(jj - wj) for jj, ii in corners], axis=1)
    present = sh >= 0
    miss = ~present.all(axis=1)
    none = ~present.any(axis=1)
    bound = np.full(e.size, np.inf)
    fail = np.zeros(e.size, bool)
    m = np.flatnonzero(miss & ~none)
    if m.size:
        bound[m], fail[m] = _saddle_distance(region, de[m], ve[m], bq[m], kq[m])
    missing[e[fail]] = True  # no saddle from Newton: the complete search, scalar
    # no node has the equilibrium, or one lost it and no saddle explains why: at the edge
    edge = none | (miss & np.isinf(bound) & ~fail)
    inside[e[edge]], dist[e[edge]] = False, 0.0
    keep = ~edge & ~fail
    e, sh, far, present, miss, bound = (x[keep] for x in (e, sh, far, present, miss, bound))
    vv, to_r, off_b, off_k = vv[keep], to_r[keep], off_b[keep], off_k[keep]
    order = np.argsort(np.where(present, far, np.inf), axis=1, kind="stable")
    ranked = np.take_along_axis(sh, order, axis=1)
    count = present.sum(axis=1)

    def scale(s):  # a corner's own depth, and the factor shrinking it towards the saddle
        cb, ck = sa.eq[s, 0], sa.eq[s, 1]
        depth_s = sa.signed_distance(s, cb, ck * to_r, vv, sa.eq_stars[s])
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.where(miss & (depth_s > 0), np.maximum(1.0, depth_s / bound), 1.0)
        return cb, ck, depth_s, k

    s0 = ranked[:, 0]
    cb, ck, node_depth, k = scale(s0)
    dst = sa.signed_distance(s0, cb + k * off_b, (ck + k * off_k) * to_r, vv) / k
    dep = node_depth / k
    ins = ~(dst < 0)
    for rank in (1, 2, 3):
        has = rank < count
        s = np.where(has, ranked[:, rank], s0)
        cb, ck, _, k = scale(s)
        ins &= ~has | sa.contains(s, cb + k * off_b, (ck + k * off_k) * to_r, vv)
    mg = margin[e]
    mg = np.where(dep > 0, np.minimum(mg, 0.5 * dep), mg)
    dst, dep = dst - mg, dep - mg
    le = dst <= 0
    ins &= ~le
    dst = np.where(~le & ~ins, 0.0, dst)
    inside[e], dist[e], depth[e] = ins, dst, dep
    return inside, dist, depth, missing


def _saddle_distance(region: Region, d, v_eff, b_eq, k_eq):
    """``assess._saddle_distance`` by Newton from the other root of the local parabola of h:
    (distance [rad, scaled state], failed: Newton found no saddle, the complete search needed)."""
    p, veh = region.params, region.params.vehicle
    a_eq = b_eq - veh.rear_axle_distance * k_eq / veh.wheelbase
    jet = reduced_jet(p, a_eq, d, v_eff, second=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = 2.0 * jet.h_a / jet.h_aa
    near = (jet.h_aa != 0.0) & (np.abs(x) < 0.05)
    bound = np.full(d.size, np.inf)
    fail = ~near
    i = np.flatnonzero(near)
    a, _, det, _, ok = _newton(p, a_eq[i] - x[i], d[i], v_eff[i], 0.01, 1e-12, 20)
    good = ok & (det < 0) & (np.abs(a - a_eq[i]) > 1e-9)
    fail[i[~good]] = True
    g, a = i[good], a[good]
    r_ref = reduced_point(p, a, d[g], v_eff[g])[4]
    bound[g] = np.hypot(a + veh.rear_axle_distance * r_ref / v_eff[g] - b_eq[g],
                        veh.wheelbase * r_ref / v_eff[g] - k_eq[g])
    return bound, fail
