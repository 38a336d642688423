"""Two-parameter stability boundary: curves satisfy their defining equations; region shape."""

from __future__ import annotations

import numpy as np
import pytest

from vehstab_core.analysis.boundary import stability_boundary
from vehstab_core.analysis.branches import BoundaryType
from vehstab_core.analysis.equilibria import StateBox, find_equilibria
from vehstab_core.model.reduction import linearisation_scalar, reduced_jet_scalar


def test_curves_satisfy_their_equations(default_params, default_boundary):
    assert default_boundary.success
    kinds = sorted(c.type.label for c in default_boundary.curves)
    assert kinds.count("H") == 2 and kinds.count("LP") == 4  # mirror pairs
    for c in default_boundary.curves:
        for a, d, v in zip(c.alpha_r, c.steering_angle, c.speed_eff):
            j = reduced_jet_scalar(default_params, a, d, v)
            assert abs(j.h) < 1e-8
            if c.type is BoundaryType.SADDLE_NODE:
                assert abs(j.h_a) < 1e-8
            else:
                assert abs(linearisation_scalar(default_params, a, d, v)[0]) < 1e-9


def _crossings(boundary, v, kind, bounding=True):
    out = []
    for c in boundary.curves:
        if c.type != kind:
            continue
        q = c.speed_eff
        for k in np.nonzero((q[:-1] - v) * (q[1:] - v) <= 0)[0]:
            if bounding and not (c.bounds_stability[k] and c.bounds_stability[k + 1]):
                continue
            w = (v - q[k]) / (q[k + 1] - q[k])
            out.append(c.steering_angle[k] + w * (c.steering_angle[k + 1] - c.steering_angle[k]))
    return sorted(out)


def test_hopf_curve_passes_through_the_one_parameter_hopf_point(default_boundary):
    hopf = _crossings(default_boundary, 20.0, BoundaryType.HOPF)
    fold = _crossings(default_boundary, 20.0, BoundaryType.SADDLE_NODE)
    assert any(abs(d - 0.12053) < 2e-4 for d in hopf)
    assert any(abs(d - 0.03057) < 2e-4 for d in fold)


def test_region_is_not_a_simple_threshold(default_params):
    """At delta = 0.15: stable at 5-6 m/s, none at 7-11 m/s, stable again from about 12 m/s."""
    has = lambda v: bool(find_equilibria(default_params, 0.15, v).stable)
    assert has(5.0) and has(6.0)
    assert not any(has(v) for v in (7.0, 8.0, 9.0, 10.0, 11.0))
    assert all(has(v) for v in (12.5, 15.0, 20.0, 30.0))


def test_boundary_curves_explain_the_gap(default_params, default_boundary):
    # Along V at delta = 0.15 the stable set changes exactly where a bounding curve crosses.
    gap_lo, gap_hi = None, None
    for c in default_boundary.curves:
        if c.steering_angle.max() < 0.15 or c.steering_angle.min() > 0.15:
            continue
        d = c.steering_angle
        for k in np.nonzero((d[:-1] - 0.15) * (d[1:] - 0.15) <= 0)[0]:
            if not c.bounds_stability[k]:
                continue
            w = (0.15 - d[k]) / (d[k + 1] - d[k])
            v = c.speed_eff[k] + w * (c.speed_eff[k + 1] - c.speed_eff[k])
            if c.type is BoundaryType.SADDLE_NODE:
                gap_lo = v
            else:
                gap_hi = v
    assert gap_lo is not None and gap_hi is not None
    assert 6.0 < gap_lo < 7.0 and 11.0 < gap_hi < 12.5
    assert find_equilibria(default_params, 0.15, gap_lo - 0.01).stable
    assert not find_equilibria(default_params, 0.15, gap_lo + 0.01).stable
    assert not find_equilibria(default_params, 0.15, gap_hi - 0.01).stable
    assert find_equilibria(default_params, 0.15, gap_hi + 0.01).stable


@pytest.mark.parametrize("preset", ["printed_params", "bmw_params"])
def test_presets_without_a_stability_boundary(request, preset):
    """The as-printed paper car and the understeering BMW: folds exist (on saddle isolas and
    branches) but none bounds the stable set, and there is no Hopf curve."""
    b = stability_boundary(request.getfixturevalue(preset))
    assert b.success
    assert b.curves  # folds exist ...
    assert not any(c.bounds_stability.any() for c in b.curves)  # ... but bound nothing
    assert not any(c.type is BoundaryType.HOPF for c in b.curves)


def test_codim2_points_beyond_the_table(default_params):
    """Outside |delta| <= 0.3 the Hopf curve ends at a Bogdanov-Takens point near a cusp pair."""
    b = stability_boundary(default_params, speed_range=(2.0, 10.0), max_steering_angle=0.6,
                           box=StateBox(1.2, 4.0), seed_speeds=(3.0, 6.0, 9.0))
    types = {p.type for p in b.points}
    assert "BT" in types and "CP" in types
    for p in b.points:
        if p.type == "BT":
            tr, det = linearisation_scalar(default_params, p.alpha_r, p.steering_angle, p.speed_eff)
            assert abs(tr) < 1e-8 and abs(det) < 1e-6
