"""The scalar assessment's shortcuts (issue 13, scalar path) build what the plain code builds."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from region_fixtures import region_for
from vehstab_core.region.assess import (Assessment, Level, _assessment, _node_shape,
                                        _relabelled, assess)


@pytest.fixture(scope="module")
def region(tmp_path_factory):
    return region_for("vehicle", tmp_path_factory.mktemp("regions"), basins=True)


def test_hot_path_assessment_is_the_dataclass():
    """_assessment skips the frozen __init__: every field, equality, hash and immutability stay
    those of Assessment(...), and a field added later gets its default."""
    fields = dict(steering_margin=0.05, in_basin=True, eigenvalues_real=(-1.0, -2.0))
    fast = _assessment(Level.LOW_MARGIN, "low margin: x", fields)
    plain = Assessment(Level.LOW_MARGIN, "low margin: x", **fields)
    assert fast == plain and hash(fast) == hash(plain)
    assert fast.to_dict().keys() == plain.to_dict().keys()
    assert all(fast.to_dict()[k] == plain.to_dict()[k] or (
        isinstance(plain.to_dict()[k], float) and math.isnan(plain.to_dict()[k]))
        for k in plain.to_dict())
    with pytest.raises(AttributeError):
        fast.level = Level.STABLE  # type: ignore[misc]


def test_relabelled_is_dataclasses_replace(region):
    """_relabelled (the hysteresis, the PREDICTIVE rule, the sigma suffix) equals replace() on
    real assessments of every kind, and leaves the original as it was."""
    inputs = [(0.02, 20.0, 0.0, 0.05, 0.6), (0.3, 20.0, 0.2, 0.5, 0.6), (0.02, 1.0, 0, 0, 0.6),
              (math.nan, 20.0, 0.0, 0.0, 0.6), (0.05, 25.0, 0.01, 0.2, None)]
    for d, v, beta, r, mu in inputs:
        a = assess(region, d, v, beta, r, mu)
        before = a.to_dict()
        for level in Level:
            fast = _relabelled(a, level, a.reason + " (held)")
            plain = replace(a, level=level, reason=a.reason + " (held)")
            assert fast == plain, (d, v, level)  # NaN fields: the same objects in both
            assert repr(fast.to_dict()) == repr(plain.to_dict())
            assert fast.level is level and fast.reason == plain.reason
        assert repr(a.to_dict()) == repr(before)


def test_node_candidates_match_the_table(region):
    """The per-node candidates precomputed at load are the table's shapes and equilibria, and
    the matching picks the nearest equilibrium as the plain search over them does."""
    table = region.basins
    nodes = len(table.node_ptr) - 1
    for node in range(0, nodes, max(1, nodes // 97)):
        assert [c[0] for c in table.candidates[node]] == list(table.shapes_at(node))
        assert [c[1:] for c in table.candidates[node]] == [table.eq[i] for i in
                                                            table.shapes_at(node)]
        for i in table.shapes_at(node):
            b, k = table.eq[i]
            found = _node_shape(region, node, b + 1e-4, k - 1e-4)
            near = min(table.shapes_at(node), key=lambda s: math.hypot(
                table.eq[s][0] - b - 1e-4, table.eq[s][1] - k + 1e-4))
            assert (found is None) == (not table.ok[near])
            if found is not None:
                assert found == (near, table.eq[near])

