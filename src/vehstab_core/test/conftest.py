"""Shared fixtures of the core tests: the shipped presets, and what costs seconds to compute and
more than one test module reads (the default preset's stability boundary)."""

from __future__ import annotations

from pathlib import Path

import pytest

from vehstab_core.analysis.boundary import stability_boundary
from vehstab_core.model.params import load_preset

CONFIG = Path(__file__).resolve().parents[3] / "config"


@pytest.fixture(scope="session")
def config_dir() -> Path:
    return CONFIG


@pytest.fixture(scope="session")
def default_params():
    return load_preset(CONFIG / "vehicle.yaml").model


@pytest.fixture(scope="session")
def printed_params():
    return load_preset(CONFIG / "paper_as_printed.yaml").model


@pytest.fixture(scope="session")
def bmw_params():
    """The understeering preset (a fit to CommonRoad's BMW 320i)."""
    return load_preset(CONFIG / "bmw_320i.yaml").model


@pytest.fixture(scope="session")
def default_boundary(default_params):
    """The default preset's stability boundary with the default settings (test_boundary.py, and
    the small-system side of test_continuation_paths.py's comparison): traced once."""
    return stability_boundary(default_params)
