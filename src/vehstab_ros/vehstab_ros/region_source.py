"""Find the region file for a model, or compute it once and cache it (no ROS calls here).

Order, for model parameters with hash H of preset P:

1. ``region_file`` if given: loaded and checked against H; if it does not exist it is computed
   and written there. A file for other parameters is an error (never a silent wrong answer).
2. The installed ``share/vehstab_ros/regions/P.vsr`` (what ``make setup`` builds), if its hash
   is H. A mismatch is reported and skipped.
3. The cache, ``<cache>/P-<H[:16]>.vsr`` with ``<cache>`` = the ``cache_directory`` given, else
   ``$VEHSTAB_CACHE_DIR``, else ``$XDG_CACHE_HOME/vehstab/regions``, else
   ``~/.cache/vehstab/regions``.
4. Otherwise computed (``vehstab precompute``'s grid, about half a minute to two minutes on two
   cores; the coarse ``quick`` grid about 30 s) and written to the cache atomically, so the
   next start finds it in step 3.
"""
from __future__ import annotations

import multiprocessing
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from vehstab_core.errors import RegionError
from vehstab_core.model.params import ModelParams, model_hash
from vehstab_core.precompute.region import precompute_region
from vehstab_core.region.table import Region, RegionGrid, load_region, region_from_computation

from vehstab_ros import paths

__all__ = ["QUICK_GRID", "RegionChoice", "cache_directory", "resolve_region"]

QUICK_GRID = RegionGrid(rows=61, columns=41, basin_steering_step=0.01, basin_speeds=16)
"""The coarse grid (the same as ``vehstab precompute --quick``): tests and previews."""


@dataclass(frozen=True)
class RegionChoice:
    """The region in use and where it came from."""

    region: Region
    path: Path
    source: str
    """``given``, ``installed``, ``cache`` or ``computed``."""
    seconds: float
    """Time to load or compute it [s]."""


def cache_directory(given: str = "") -> Path:
    """The cache directory of computed region files (see the module docstring)."""
    if given:
        return Path(given).expanduser()
    env = os.environ.get("VEHSTAB_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "vehstab" / "regions"


def _compute(model: ModelParams, preset: str, out: Path, quick: bool,
             say: Callable[[str], None]) -> Region:
    # The preset's model.region (extent and spacing); quick: the same extent, coarse spacing.
    grid = RegionGrid.for_model(model, quick=quick)
    last = [-1]

    def progress(fraction: float, text: str) -> None:
        decile = int(fraction * 10)
        if decile != last[0]:
            last[0] = decile
            say(f"computing region: {100 * fraction:.0f} % ({text})")

    # The worker processes must not be forked from a process whose DDS threads are running:
    # forkserver starts them from a clean, single-threaded server process.
    if multiprocessing.get_start_method(allow_none=True) != "forkserver":
        multiprocessing.set_start_method("forkserver", force=True)
    result = precompute_region(model, grid, progress=progress)
    region = region_from_computation(result, preset)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    os.close(fd)
    try:
        region.save(tmp)
        os.replace(tmp, out)  # atomic: a concurrent reader sees the old file or the whole new one
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return load_region(out, model_hash(model))


def resolve_region(model: ModelParams, preset: str, region_file: str = "",
                   cache_dir: str = "", quick: bool = False,
                   say: Callable[[str], None] = print,
                   warn: Callable[[str], None] = print) -> RegionChoice:
    """The region for ``model`` (see the module docstring); raises :class:`RegionError`."""
    wanted = model_hash(model)
    started = time.perf_counter()
    if region_file:
        path = Path(region_file).expanduser()
        if path.exists():
            region = load_region(path, wanted)
            return RegionChoice(region, path, "given", time.perf_counter() - started)
        say(f"region file {path} does not exist: computing it once for preset {preset} "
            f"(hash {wanted[:12]}) {'on the quick grid ' if quick else ''}and writing it there")
        region = _compute(model, preset, path, quick, say)
        return RegionChoice(region, path, "computed", time.perf_counter() - started)
    try:
        installed = paths.regions_directory() / f"{preset}.vsr"
    except paths.InstallationError as exc:
        warn(f"no installed regions ({exc})")
        installed = None
    if installed is not None and installed.is_file():
        try:
            region = load_region(installed, wanted)
            return RegionChoice(region, installed, "installed", time.perf_counter() - started)
        except RegionError as exc:
            warn(f"installed region not usable: {exc}")
    cached = cache_directory(cache_dir) / f"{preset}-{wanted[:16]}{'-quick' if quick else ''}.vsr"
    if cached.is_file():
        try:
            region = load_region(cached, wanted)
            return RegionChoice(region, cached, "cache", time.perf_counter() - started)
        except RegionError as exc:
            warn(f"cached region not usable, computing it again: {exc}")
    where = installed if installed is not None else "share/vehstab_ros/regions"
    say(f"no region file for preset {preset} (hash {wanted[:12]}) at {where}: computing it once "
        f"({'quick grid, about 30 s on 2 cores' if quick else 'full grid, about 1-3 min on 2 cores'}) and "
        f"caching it in {cached}")
    region = _compute(model, preset, cached, quick, say)
    return RegionChoice(region, cached, "computed", time.perf_counter() - started)
