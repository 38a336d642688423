"""The compiled (numba) and numpy backends of the basin kernels give the same assessments."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from batch_inputs import batch_inputs
from region_fixtures import region_for
from vehstab_core.region import kernels
from vehstab_core.region.assess import assess
from vehstab_core.region.batch import assess_batch

FIELDS = ("critical_steering_angle_left", "critical_steering_angle_right", "steering_margin",
          "critical_speed_lower", "critical_speed_upper", "speed_margin", "basin_distance",
          "basin_depth", "equilibrium_sideslip_angle", "equilibrium_yaw_rate",
          "front_utilisation", "rear_utilisation", "mu_used", "eigenvalues_real",
          "eigenvalues_imag")
EXACT = ("level", "reason", "boundary_type_left", "boundary_type_right", "boundary_type_lower",
         "boundary_type_upper", "in_basin", "in_subcritical_region")


@pytest.fixture(scope="module")
def region(tmp_path_factory):
    pytest.importorskip("numba")
    region = region_for("vehicle", tmp_path_factory.mktemp("regions"), basins=True)
    kernels.use_backend("numba")
    kernels.basin_arrays(region)  # what the batch and, once built, the scalar assess use
    yield region
    kernels.use_backend(None)


def _close(a, b) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    return bool(np.all(np.abs(a[~same] - b[~same]) <= 1e-12))


def _batch(region, x, backend):
    kernels.use_backend(backend)
    return assess_batch(region, x["steering_angle"], x["speed"], x["beta"], x["r"], x["mu"],
                        x["sigma"])


def test_batch_backends_agree(region):
    x = batch_inputs(10_000, seed=31)
    fast, plain = _batch(region, x, "numba"), _batch(region, x, "numpy")
    for k in EXACT:
        assert np.array_equal(getattr(fast, k), getattr(plain, k)), k
    for k in FIELDS:
        assert _close(getattr(fast, k), getattr(plain, k)), k
    # the inputs reach the basin kernels: states inside and outside basins
    assert 0 < fast.in_basin.sum() < len(fast)


def test_scalar_backends_agree(region):
    """The scalar assess with the compiled kernels equals it with the shapes' own methods."""
    x = batch_inputs(1000, seed=32)
    args = [(x["steering_angle"][i], x["speed"][i], x["beta"][i], x["r"][i], x["mu"][i],
             x["sigma"][i]) for i in range(1000)]
    kernels.use_backend("numba")
    assert kernels.compiled_basins(region) is not None
    fast = [assess(region, *a) for a in args]
    kernels.use_backend("numpy")
    assert kernels.compiled_basins(region) is None
    plain = [assess(region, *a) for a in args]
    inside = 0
    for f, p in zip(fast, plain):
        for k in EXACT:
            assert getattr(f, k) == getattr(p, k), k
        for k in FIELDS:
            assert _close(getattr(f, k), getattr(p, k)), k
        inside += f.in_basin
    assert inside > 100  # states inside a basin: the kernels' distances and memberships decide


def test_preload_with_the_kernels_builds_the_arrays_not_the_shapes(region):
    """What the monitor does at start-up: with numba, the arrays the scalar rule uses and no
    shape (they cost seconds and the rule never reads them); with numpy, every shape."""
    from vehstab_core.region.table import Region

    kernels.use_backend("numba")
    fresh = Region(region.header, dict(region.arrays), region.path)
    fresh.preload_basins()
    assert kernels.compiled_basins(fresh) is not None and not fresh.basins._cache
    x = batch_inputs(200, seed=33)
    for i in range(200):
        a = (x["steering_angle"][i], x["speed"][i], x["beta"][i], x["r"][i], x["mu"][i],
             x["sigma"][i])
        assert repr(assess(fresh, *a).to_dict()) == repr(assess(region, *a).to_dict())
    assert not fresh.basins._cache  # the assessments did not build any either
    kernels.use_backend("numpy")
    plain = Region(region.header, dict(region.arrays), region.path)
    plain.preload_basins()
    assert len(plain.basins._cache) == len(plain.basins)
    kernels.use_backend("numba")  # the module's setting


def test_environment_forces_the_numpy_backend_and_region_stays_light():
    code = ("import sys, vehstab_core.region as r; from vehstab_core.region import kernels; "
            "light = 'numba' not in sys.modules; print(light, kernels.kernel_backend())")
    env = dict(os.environ, **{kernels.KERNELS_ENV: "numpy"})
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)
    assert out.stdout.split() == ["True", "numpy"]


def test_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="numpy or numba"):
        kernels.use_backend("fortran")
