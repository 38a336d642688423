"""The packed basin grid of a region file, with shapes rebuilt on first use.

Layout of the arrays (written by :func:`vehstab_core.precompute.basin_grid.pack_nodes`): per node
of the (|delta|, V_eff) grid its stable equilibria's shapes, each the equilibrium (beta*, psi*)
[rad] and up to ``n_stars`` star polygons (a centre (2), a frame matrix (4) and ``K`` radii).
"""

from __future__ import annotations

import numpy as np

from .basin_shapes import BasinShape, StarShape

__all__ = ["BasinTable"]


class BasinTable:
    """The packed basin grid of a region, with lazily rebuilt shapes."""

    def __init__(self, arrays: dict[str, np.ndarray], prefix: str, wheelbase: float,
                 box: tuple[float, float, float]) -> None:
        g = lambda k: arrays[f"{prefix}_{k}"]
        self.node_ptr = g("node_ptr").tolist()
        self.eq = [tuple(e) for e in g("shape_eq").tolist()]
        self.ok = g("shape_ok").tolist()
        self.cycle = g("shape_cycle").tolist()
        self.star_ptr = g("star_ptr").tolist()
        self._centre, self._frame, self._radii = g("star_centre"), g("star_frame"), g("star_radii")
        self.wheelbase = wheelbase
        self.box = box
        self._cache: dict[int, BasinShape] = {}
        # Per node its shapes as (index, beta*, psi*): the scalar assessment matches four nodes'
        # equilibria per call, and these tuples save it the index arithmetic and lookups.
        eq, ptr = self.eq, self.node_ptr
        self.candidates = [tuple((i, *eq[i]) for i in range(a, b))
                           for a, b in zip(ptr[:-1], ptr[1:])]

    def __len__(self) -> int:
        return len(self.eq)

    def shapes_at(self, node: int) -> range:
        """Indices of the shapes stored at a node."""
        return range(self.node_ptr[node], self.node_ptr[node + 1])

    def shape(self, i: int) -> BasinShape:
        """The i-th basin shape (rebuilt on first use)."""
        s = self._cache.get(i)
        if s is None:
            stars = tuple(StarShape(tuple(self._centre[k]), self._frame[k].reshape(2, 2),
                                    self._radii[k]) for k in range(self.star_ptr[i],
                                                                   self.star_ptr[i + 1]))
            bmax, rmax, pmax = self.box
            s = BasinShape(float("nan"), float("nan"), self.eq[i], stars, self.wheelbase, bmax,
                           rmax, pmax, bool(self.cycle[i]), bool(self.ok[i]), "")
            self._cache[i] = s
        return s
