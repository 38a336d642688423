"""The basin shapes of a region as padded arrays, and the star-polygon kernels over them.

:class:`BasinArrays` holds every basin shape of a region's table padded to the same number of
stars and rays; its :meth:`~BasinArrays.signed_distance` and :meth:`~BasinArrays.contains` are
:meth:`BasinShape.signed_distance <vehstab_core.region.basin_shapes.BasinShape.signed_distance>`
and ``contains`` for shape ``sh[i]`` at element i (the same arithmetic, equal to rounding). They
are where the batch assessment spends most of its time (the edge distances: every element
against every edge of its shape's stars).

Two backends compute them:

* ``numpy``: array operations on (N, stars x rays) temporaries (always available);
* ``numba``: the same arithmetic compiled, one element at a time (no temporaries, one pass over
  the edges), when the optional extra ``vehstab_core[fast]`` (numba) is installed. The compiled
  code is cached on disk (``cache=True``: the first use on a machine compiles for a few seconds,
  later processes load it in well under a second). The scalar :func:`~vehstab_core.region.assess`
  calls the compiled per-shape kernels too (those of :meth:`BasinArrays.distance_one` and
  :meth:`BasinArrays.contains_one`), for its four basin nodes in one call
  (:meth:`BasinArrays.corners_one`); without numba it keeps the shapes' own scalar methods.

``VEHSTAB_KERNELS=numpy`` in the environment (read on first use) or :func:`use_backend` forces
the numpy backend; a test runs the same inputs through both and requires equality to 1e-12 and
identical levels. Importing this module does not import numba (``import vehstab_core.region``
stays light; a test checks).
"""

from __future__ import annotations

import math
import os

import numpy as np
from numpy.typing import NDArray

__all__ = ["BasinArrays", "basin_arrays", "compiled_basins", "kernel_backend", "use_backend",
           "KERNELS_ENV"]

Array = NDArray[np.float64]
KERNELS_ENV = "VEHSTAB_KERNELS"
"""Environment variable: ``numpy`` forces the numpy backend (else numba when installed)."""
_TWO_PI = 2.0 * math.pi
_state: dict = {"backend": None, "jit": None}


def use_backend(name: str | None) -> str:
    """Force the kernels' backend: ``"numpy"``, ``"numba"`` (raises ImportError without numba)
    or None (choose again: numba when installed unless ``VEHSTAB_KERNELS=numpy``); returns the
    backend in use."""
    if name not in (None, "numpy", "numba"):
        raise ValueError(f"unknown kernel backend {name!r} (numpy or numba)")
    if name == "numba" and _jit() is None:
        raise ImportError("the numba backend needs numba (pip install 'vehstab_core[fast]')")
    _state["backend"] = name
    return kernel_backend()


def kernel_backend() -> str:
    """The backend in use: ``"numba"`` or ``"numpy"``."""
    b = _state["backend"]
    if b is None:
        forced = os.environ.get(KERNELS_ENV, "").strip().lower()
        b = "numpy" if forced == "numpy" or _jit() is None else "numba"
        _state["backend"] = b
    return b


def basin_arrays(region) -> "BasinArrays":
    """The region's :class:`BasinArrays`, built on first use and kept beside the region
    (read-only after loading)."""
    ka = region.__dict__.get("_basin_arrays")
    if ka is None:
        ka = BasinArrays(region)
        region._basin_arrays = ka
    return ka


def compiled_basins(region) -> "BasinArrays | None":
    """The arrays for the scalar assessment: only with the compiled backend and once built
    (:meth:`Region.preload_basins <vehstab_core.region.table.Region.preload_basins>`, which the
    monitor calls at start-up, builds them then); None otherwise (the shapes' own methods)."""
    ka = region.__dict__.get("_basin_arrays")
    if ka is None or not ka.uniform or kernel_backend() != "numba":
        return None
    return ka


def _jit():
    """The compiled kernels (a dict of numba dispatchers), or None without numba."""
    if _state["jit"] is None:
        try:
            import numba  # optional accelerator (vehstab_core[fast]): loaded on first use only
        except ImportError:
            _state["jit"] = False
        else:
            _state["jit"] = _compile(numba)
    return _state["jit"] or None


def _compile(numba) -> dict:
    """njit the loop kernels below; the per-element ones first, so that the loops over elements
    find them compiled under their global names (numba resolves globals when it compiles)."""
    jit = numba.njit(cache=True, nogil=True)
    g = globals()
    for name in ("_star_one", "_distance_one", "_contains_one"):
        g[name] = jit(g[name])
    return {"distance_one": g["_distance_one"], "contains_one": g["_contains_one"],
            "corners_one": jit(_corners_one),
            "stars_many": jit(_stars_many), "distance_many": jit(_distance_many),
            "contains_many": jit(_contains_many)}


# ---------------------------------------------------------------------------------------------
# The compiled backend: plain loops over scalars (numba compiles them; never run as Python)
# ---------------------------------------------------------------------------------------------


def _star_one(edges, frames, rays, nstars, k, s, b, psi, want_dist):
    """(max over the stars of shape s of the signed distance [rad] (-inf without stars; 0.0 if
    not ``want_dist``), inside any star) at the scaled state (b, psi)."""
    best = -np.inf
    inside_any = False
    for j in range(nstars[s]):
        db, dp = b - frames[s, j, 0], psi - frames[s, j, 1]
        wx = frames[s, j, 2] * db + frames[s, j, 3] * dp
        wy = frames[s, j, 4] * db + frames[s, j, 5] * dp
        th = math.atan2(wy, wx)
        if th < 0:
            th = th + _TWO_PI
        ray = int(th * k / _TWO_PI) % k
        inside = rays[s, j, 2, ray] * (wy - rays[s, j, 1, ray]) - rays[s, j, 3, ray] * (
            wx - rays[s, j, 0, ray]) >= 0.0
        inside_any = inside_any or inside
        if want_dist:
            m = np.inf
            for q in range(j * k, (j + 1) * k):
                ex, ey = edges[2, s, q], edges[3, s, q]
                dx, dy = b - edges[0, s, q], psi - edges[1, s, q]
                t = (dx * ex + dy * ey) * edges[4, s, q]
                t = min(max(t, 0.0), 1.0)
                dx = dx - t * ex
                dy = dy - t * ey
                m = min(m, dx * dx + dy * dy)
            d = math.sqrt(m)
            best = max(best, d if inside else -d)
    return (best if want_dist else 0.0), inside_any


def _distance_one(edges, frames, rays, nstars, k, box, s, b, rr, v, stars, known):
    """``BasinShape.signed_distance`` of shape s at (beta, r, V_x); ``stars``: the stars' part if
    ``known``."""
    wheelbase, bmax, rmax, pmax = box[0], box[1], box[2], box[3]
    if not (v > 0 and math.isfinite(b) and math.isfinite(rr) and math.isfinite(v)
            and nstars[s] > 0):
        return -np.inf
    psi = wheelbase * rr / v
    psi_box = min(wheelbase * rmax / v, pmax)
    best = stars if known else _star_one(edges, frames, rays, nstars, k, s, b, psi, True)[0]
    gb = bmax - abs(b)
    gp = psi_box - abs(psi)
    if gb >= 0 and gp >= 0:
        d_box = min(gb, gp)
    else:
        d_box = -math.hypot(max(-gb, 0.0), max(-gp, 0.0))
    return min(best, d_box)


def _contains_one(edges, frames, rays, nstars, k, box, s, b, rr, v):
    """``BasinShape.contains`` of shape s at (beta, r, V_x)."""
    wheelbase, bmax, rmax, pmax = box[0], box[1], box[2], box[3]
    if not (abs(b) <= bmax and abs(rr) <= rmax and v > 0):
        return False
    psi = wheelbase * rr / v
    if not abs(psi) <= pmax:
        return False
    return _star_one(edges, frames, rays, nstars, k, s, b, psi, False)[1]


def _corners_one(edges, frames, rays, nstars, k, box, eq, eq_stars, s0, s1, s2, s3, to_r, v,
                 offset_b, offset_k, bound, missing):
    """``assess._basin``'s loop over the matching nodes' shapes s0..s3 (nearest first, -1 for
    none), compiled: (inside, distance, depth) before the edge margin. One call instead of one
    per kernel and node: the dispatch of a compiled function costs about as much as its work
    here. The same operations in the same order as ``assess._corner_shapes``."""
    inside = True
    dist = depth = np.nan
    node_depth = 0.0
    for rank in range(4):
        s = s0 if rank == 0 else s1 if rank == 1 else s2 if rank == 2 else s3
        if s < 0:
            break
        cb, ck = eq[s, 0], eq[s, 1]
        if rank == 0 or missing:  # the other corners need it only to shrink towards a saddle
            node_depth = _distance_one(edges, frames, rays, nstars, k, box, s, cb, ck * to_r, v,
                                       eq_stars[s], True)
        scale = max(1.0, node_depth / bound) if missing and node_depth > 0 else 1.0
        sb, sr = cb + scale * offset_b, (ck + scale * offset_k) * to_r
        if rank == 0:
            dist = _distance_one(edges, frames, rays, nstars, k, box, s, sb, sr, v, 0.0,
                                 False) / scale
            depth = node_depth / scale
            if dist < 0:
                inside = False
        elif not _contains_one(edges, frames, rays, nstars, k, box, s, sb, sr, v):
            inside = False
    return inside, dist, depth


def _stars_many(edges, frames, rays, nstars, k, sh, b, psi):
    out = np.empty(sh.size)
    for i in range(sh.size):
        out[i] = _star_one(edges, frames, rays, nstars, k, sh[i], b[i], psi[i], True)[0]
    return out


def _distance_many(edges, frames, rays, nstars, k, box, sh, b, rr, v, stars, known):
    out = np.empty(sh.size)
    for i in range(sh.size):
        out[i] = _distance_one(edges, frames, rays, nstars, k, box, sh[i], b[i], rr[i], v[i],
                               stars[i], known)
    return out


def _contains_many(edges, frames, rays, nstars, k, box, sh, b, rr, v):
    out = np.empty(sh.size, np.bool_)
    for i in range(sh.size):
        out[i] = _contains_one(edges, frames, rays, nstars, k, box, sh[i], b[i], rr[i], v[i])
    return out


# ---------------------------------------------------------------------------------------------
# The padded arrays, and the numpy backend
# ---------------------------------------------------------------------------------------------


class BasinArrays:
    """Every basin shape of a region's table padded to the same number of stars and rays,
    built from the table's packed arrays (no shape objects: about a second for 4,700 shapes,
    where rebuilding the shapes takes several).

    ``uniform`` False (no shapes): nothing else is built and the callers keep the shapes' own
    methods.
    """

    def __init__(self, region) -> None:
        table = region.basins
        m = len(table)
        star_ptr = np.asarray(table.star_ptr, np.int64)
        self.nstars = np.diff(star_ptr)
        radii = np.asarray(table._radii, float)
        self.uniform = m > 0 and radii.ndim == 2 and radii.shape[1] > 0
        self._corners = None  # (compiled corners_one, its array arguments), on first use
        if not self.uniform:
            return
        k = radii.shape[1]
        ns = int(self.nstars.max())
        self.k, self.ns = k, ns
        self.node_ptr = np.asarray(table.node_ptr)
        self.eq = np.asarray(table.eq, float).reshape(m, 2)
        self.ok = np.asarray(table.ok, bool)
        wx, wy, wex, wey, px, py, ex, ey, inv = _star_geometry(radii, np.asarray(table._frame))
        centre, frame = np.asarray(table._centre, float), np.asarray(table._frame, float)
        # frames[s, j] = (centre beta, centre psi, M00, M01, M10, M11); rays[s, j] = (wx, wy,
        # wex, wey) per ray; edges = (px, py, ex, ey, 1 / |e|^2) per edge of every star
        self.frames = np.zeros((m, ns, 6))
        self.rays = np.zeros((m, ns, 4, k))
        self.edges = np.zeros((5, m, ns * k))
        self.edges[4] = 1.0
        for j in range(ns):  # star slot j of every shape that has one
            shp = np.flatnonzero(self.nstars > j)
            g = star_ptr[shp] + j
            self.frames[shp, j, :2], self.frames[shp, j, 2:] = centre[g], frame[g]
            self.rays[shp, j] = np.stack([wx[g], wy[g], wex[g], wey[g]], axis=1)
            cut = slice(j * k, (j + 1) * k)
            for c, val in enumerate((px[g] + centre[g, :1], py[g] + centre[g, 1:], ex[g], ey[g],
                                     inv[g])):
                self.edges[c, shp, cut] = val
        self.wheelbase = table.wheelbase
        self.bmax, self.rmax, self.pmax = table.box
        self.box = np.array([self.wheelbase, self.bmax, self.rmax, self.pmax])
        self.has_stars = self.nstars > 0
        self._args = (self.edges, self.frames, self.rays, self.nstars, self.k)
        # The stars' part of each node's depth (its equilibrium's distance), used by every
        # element at that node: computed once here, in chunks
        self.eq_stars = np.concatenate([
            self._stars_distance(c, self.eq[c, 0], self.eq[c, 1])
            for c in np.array_split(np.arange(m), max(1, m // 512))])

    # -- one shape, scalars (the scalar assess; compiled backend only) -------------------------
    def distance_one(self, s: int, b: float, rr: float, v: float) -> float:
        """``BasinShape.signed_distance`` of shape ``s`` at (beta [rad], r [rad/s], V_x [m/s])
        (compiled backend: call only when :func:`kernel_backend` is numba)."""
        return _jit()["distance_one"](*self._args, self.box, s, b, rr, v, 0.0, False)

    def depth_one(self, s: int, to_r: float, v: float) -> float:
        """:meth:`distance_one` at shape ``s``'s own equilibrium (r = psi* ``to_r``)."""
        return _jit()["distance_one"](*self._args, self.box, s, self.eq[s, 0],
                                      self.eq[s, 1] * to_r, v, self.eq_stars[s], True)

    def corners_one(self, shapes: list[int], to_r: float, v: float, offset_b: float,
                    offset_k: float, bound: float, missing: bool) -> tuple[bool, float, float]:
        """``assess._basin``'s rule over its matching nodes' ``shapes`` (nearest first, one to
        four): (inside, signed distance, depth) before the edge margin (compiled backend only;
        ``to_r`` = V_x / L, offsets in the scaled state, ``bound`` the saddle distance)."""
        if self._corners is None:  # per call the lookups cost half as much as the kernel
            self._corners = (_jit()["corners_one"], (*self._args, self.box, self.eq,
                                                     self.eq_stars))
        kernel, arrays = self._corners
        s = shapes if len(shapes) == 4 else shapes + [-1] * (4 - len(shapes))
        return kernel(*arrays, *s, to_r, v, offset_b, offset_k, bound, missing)

    def contains_one(self, s: int, b: float, rr: float, v: float) -> bool:
        """``BasinShape.contains`` of shape ``s`` (compiled backend only)."""
        return _jit()["contains_one"](*self._args, self.box, s, b, rr, v)

    # -- many elements, each its own shape -----------------------------------------------------
    def contains(self, sh, b, rr, v) -> NDArray[np.bool_]:
        """``BasinShape.contains`` for shape ``sh[i]`` at each element."""
        if kernel_backend() == "numba":
            return _jit()["contains_many"](*self._args, self.box, *_c(sh, b, rr, v))
        with np.errstate(divide="ignore", invalid="ignore"):
            psi = self.wheelbase * rr / v
        ok = (np.abs(b) <= self.bmax) & (np.abs(rr) <= self.rmax) & (v > 0) & (
            np.abs(psi) <= self.pmax)
        return ok & self._inside_stars(sh, b, np.where(ok, psi, 0.0)).any(axis=1)

    def signed_distance(self, sh, b, rr, v, stars: Array | None = None) -> Array:
        """``BasinShape.signed_distance`` (the scalar path's arithmetic) for shape ``sh[i]``;
        ``stars``: the stars' part if known (:attr:`eq_stars` at a node's own equilibrium)."""
        if kernel_backend() == "numba":
            known = stars is not None
            st = np.ascontiguousarray(stars, float) if known else np.zeros(np.size(sh))
            return _jit()["distance_many"](*self._args, self.box, *_c(sh, b, rr, v), st, known)
        good = (v > 0) & np.isfinite(b) & np.isfinite(rr) & np.isfinite(v) & self.has_stars[sh]
        with np.errstate(divide="ignore", invalid="ignore"):
            psi = np.where(good, self.wheelbase * rr / v, 0.0)
            psi_box = np.minimum(self.wheelbase * self.rmax / v, self.pmax)
        b = np.where(good, b, 0.0)
        best = self._stars_distance(sh, b, psi) if stars is None else stars
        gb = self.bmax - np.abs(b)
        gp = psi_box - np.abs(psi)
        d_box = np.where((gb >= 0) & (gp >= 0), np.minimum(gb, gp),
                         -np.hypot(np.maximum(-gb, 0.0), np.maximum(-gp, 0.0)))
        return np.where(good, np.minimum(best, d_box), -np.inf)

    def _stars_distance(self, sh, b, psi) -> Array:
        """max over the stars of shape ``sh[i]`` of the signed distance to the star [rad]."""
        if kernel_backend() == "numba":
            return _jit()["stars_many"](*self._args, *_c(sh, b, psi))
        # The scalar path's complex arithmetic in real terms, the nearest point of each edge from
        # the squared distance (the same to rounding: sqrt of the minimum, not the minimum of
        # hypot): a third of the work
        px, py, ex, ey, inv = (self.edges[c][sh] for c in range(5))
        dx, dy = b[:, None] - px, psi[:, None] - py
        t = dx * ex
        t += dy * ey
        t *= inv
        np.clip(t, 0.0, 1.0, out=t)
        dx -= t * ex
        dy -= t * ey
        dx *= dx
        dy *= dy
        dx += dy
        dist = np.sqrt(dx.reshape(b.size, self.ns, self.k).min(axis=2))
        inside = self._inside_stars(sh, b, psi)
        real = np.arange(self.ns)[None, :] < self.nstars[sh][:, None]
        return np.where(real, np.where(inside, dist, -dist), -np.inf).max(axis=1)

    def _inside_stars(self, sh, zb, zp) -> NDArray[np.bool_]:
        """(N, n_stars) ``StarShape.inside_scalar`` of each star of shape ``sh``."""
        f = self.frames[sh]
        db, dp = zb[:, None] - f[..., 0], zp[:, None] - f[..., 1]
        wx = f[..., 2] * db + f[..., 3] * dp
        wy = f[..., 4] * db + f[..., 5] * dp
        th = np.arctan2(wy, wx)
        th = np.where(th < 0, th + _TWO_PI, th)
        k = self.k
        ray = (th * k / _TWO_PI).astype(np.int64) % k
        wv = self.rays[sh[:, None], np.arange(self.ns)[None, :], :, ray]  # (N, ns, 4)
        px, py, ex, ey = wv[..., 0], wv[..., 1], wv[..., 2], wv[..., 3]
        real = np.arange(self.ns)[None, :] < self.nstars[sh][:, None]
        return real & (ex * (wy - py) - ey * (wx - px) >= 0.0)

    def node_shape(self, node, b_eq, k_eq) -> NDArray[np.int64]:
        """``assess._node_shape``: the index of the matching shape at each node, or -1."""
        lo, hi = self.node_ptr[node], self.node_ptr[node + 1]
        best = np.full(node.size, np.inf)
        idx = np.full(node.size, -1)
        for slot in range(int((hi - lo).max(initial=0))):
            has = lo + slot < hi
            i = np.where(has, lo + slot, 0)
            e = np.hypot(self.eq[i, 0] - b_eq, self.eq[i, 1] - k_eq)
            win = has & (e < best)
            best[win], idx[win] = e[win], i[win]
        keep = (idx >= 0) & (best <= 0.05)
        keep[keep] = self.ok[idx[keep]]
        return np.where(keep, idx, -1)


def _star_geometry(radii: Array, frames: Array) -> tuple[Array, ...]:
    """``StarShape.__post_init__`` for every star at once (the same operations, element by
    element): (wx, wy, wex, wey) in the frame, (px, py) relative to the centre, the edges
    (ex, ey) and 1 / |e|^2 (1 for a degenerate edge), each (stars, K)."""
    k = radii.shape[1]
    th = 2.0 * np.pi * np.arange(k) / max(k, 1)
    wx, wy = radii * np.cos(th), radii * np.sin(th)
    wex, wey = np.roll(wx, -1, axis=1) - wx, np.roll(wy, -1, axis=1) - wy
    inv = np.linalg.inv(frames.reshape(-1, 2, 2))
    px = inv[:, 0, 0, None] * wx + inv[:, 0, 1, None] * wy
    py = inv[:, 1, 0, None] * wx + inv[:, 1, 1, None] * wy
    ex, ey = np.roll(px, -1, axis=1) - px, np.roll(py, -1, axis=1) - py
    len2 = ex * ex + ey * ey
    return wx, wy, wex, wey, px, py, ex, ey, 1.0 / np.where(len2 > 0, len2, 1.0)


def _c(sh, *xs):
    """Contiguous int64 shape indices and float64 values for the compiled loops."""
    return (np.ascontiguousarray(sh, np.int64),) + tuple(
        np.ascontiguousarray(np.broadcast_to(x, np.shape(sh)), float) for x in xs)
