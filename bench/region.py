#!/usr/bin/env python3
"""Bench of the precomputed region and the assessment API: writes bench/results/region.json.

    python3 bench/region.py [--region regions/vehicle.vsr] [--precompute] [--inputs 10000]
                            [--margin-inputs 1000] [--precompute-presets] [--precompute-only]
                            [--prediction]

Figures (issue 4, "Numbers"; nothing asserts on them):

* ``assess_p50_us`` / ``assess_p99_us``: in-process wall time of one :func:`assess` call over
  ``--inputs`` distinct inputs (80 % valid states near their equilibrium or anywhere, 10 %
  invalid: NaN, inf, V_x <= 0; 10 % outside the table), after a warm-up;
  ``assess_p99_us_no_basin``: the same on the region without its basin shapes;
  ``assess_p50_us_cpu`` / ``assess_p99_us_cpu``: the same calls timed by this process's CPU time
  (on a machine shared with other jobs the wall-time tail is their preemptions).
  ``kernel_backend``: the basin kernels the scalar path used (numba when installed, else the
  shapes' own numpy/Python methods; region/kernels.py).
* ``margin_max_error_rad`` / ``speed_max_error_mps``: largest error of the critical steering
  angles / speeds against the scan-and-bisect reference of the tests (no continuation code), on
  ``--margin-inputs`` off-grid inputs with one stable equilibrium, half near a boundary.
* ``prediction_mean_ratio`` / ``_p50_ratio`` / ``_p99_ratio`` (with ``--prediction``): assess
  with ``time_to_loss_s`` over assess without it (``AssessOptions(predict=False)``), the same
  inputs timed in three interleaved rounds each (docs/prediction.md); needs a region with
  prediction data.
* ``precompute_s`` (with ``--precompute``: a fresh ``precompute_region`` of the default preset
  on all cores), ``region_bytes``, and the grid.
* ``precompute`` (with ``--precompute-presets``): per preset of ``config/`` its ``precompute_s``
  (wall, all cores), ``cpu_s`` (user + system of this process and its workers: what the
  computation costs, less sensitive to other load on the machine than the wall time), the
  load average before it, its grid (the preset's ``model.region``) and the file's size.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import platform
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "vehstab_core" / "test"))

from vehstab_core.region.assess import AssessOptions, assess  # noqa: E402
from vehstab_core.region.kernels import kernel_backend  # noqa: E402
from vehstab_core.analysis.equilibria import find_equilibria  # noqa: E402
from vehstab_core.model.params import load_preset  # noqa: E402
from vehstab_core.precompute.region import precompute_region  # noqa: E402
from vehstab_core.region.table import Region, RegionGrid, load_region, region_from_computation  # noqa: E402


def _inputs(region: Region, n: int, rng: np.random.Generator) -> list[tuple]:
    out = []
    for k in range(n):
        u = rng.random()
        if u < 0.1:  # invalid
            bad = [math.nan, math.inf, -math.inf, 0.0, -5.0][k % 5]
            out.append((0.01, bad, 0.0, 0.0, None) if k % 2 else (bad, 20.0, 0.0, 0.0, None))
        elif u < 0.2:  # outside the table
            out.append((float(rng.uniform(0.31, 0.5)), 20.0, 0.0, 0.0, None) if k % 2 else
                       (0.01, float(rng.uniform(0.5, 2.5)), 0.0, 0.0, None))
        else:
            d = float(rng.uniform(-0.3, 0.3))
            v = float(rng.uniform(5.0, 50.0))
            mu = None if rng.random() < 0.5 else float(rng.uniform(0.15, 1.0))
            b = float(rng.normal(0.0, 0.03))
            r = float(v and rng.normal(0.0, 0.1))
            out.append((d, v, b, r, mu))
    return out


def _time(region: Region, inputs: list[tuple], options: AssessOptions = AssessOptions()
          ) -> np.ndarray:
    for x in inputs[:500]:  # warm-up (caches of lazily rebuilt basin shapes included)
        assess(region, *x, options=options)
    ts = np.empty(len(inputs))
    clock = time.perf_counter_ns
    for i, x in enumerate(inputs):
        t0 = clock()
        assess(region, *x, options=options)
        ts[i] = clock() - t0
    return ts / 1e3


def _cpu_time(region: Region, inputs: list[tuple]) -> np.ndarray:
    """Per-call CPU time of this process [us] (what a loaded machine's preemptions leave out)."""
    ts = np.empty(len(inputs))
    clock = time.process_time_ns
    for i, x in enumerate(inputs):
        t0 = clock()
        assess(region, *x)
        ts[i] = clock() - t0
    return ts / 1e3


def _without_basins(region: Region) -> Region:
    arrays = dict(region.arrays)
    arrays["basin_node_ptr"] = np.zeros(1, np.int32)
    for k in ("shape_eq", "star_centre", "star_frame"):
        arrays[f"basin_{k}"] = np.empty((0, arrays[f"basin_{k}"].shape[1]))
    arrays["basin_shape_ok"] = np.empty(0, np.uint8)
    arrays["basin_shape_cycle"] = np.empty(0, np.uint8)
    arrays["basin_star_ptr"] = np.zeros(1, np.int32)
    arrays["basin_star_radii"] = np.empty((0, region.grid.basin_angles))
    return Region(region.header, arrays)


def _margins(region: Region, n: int) -> dict:
    from brute_force import critical_speeds, critical_steering_angles
    from test_region import _sample_inputs

    params = region.params
    ref = params.with_mu(params.road.mu_ref)
    rng = np.random.default_rng(4)
    worst_d = worst_v = 0.0
    checked = 0
    for d, v, mu in _sample_inputs(region, int(1.8 * n), rng):
        if checked >= n:
            break
        stable = find_equilibria(params, d, v, mu).stable
        if len(stable) != 1:
            continue
        a = assess(region, d, v, 0.0, 0.0, mu)
        root = math.sqrt(mu / params.road.mu_ref)
        right, left = critical_steering_angles(ref, d, v / root)
        lower, upper = critical_speeds(ref, abs(d), v / root)
        for ours, truth in ((a.critical_steering_angle_right, right),
                            (a.critical_steering_angle_left, left)):
            worst_d = max(worst_d, 0.0 if ours == truth else abs(ours - truth))
        for ours, truth in ((a.critical_speed_lower, lower * root),
                            (a.critical_speed_upper, upper * root)):
            worst_v = max(worst_v, 0.0 if ours == truth else abs(ours - truth))
        checked += 1
    return {"margin_inputs": checked, "margin_max_error_rad": worst_d,
            "speed_max_error_mps": worst_v}


def _cpu_s() -> float:
    """User + system time of this process and its finished children (the pool's workers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _precompute_presets() -> dict:
    """A fresh precompute of every preset in config/ on all cores: wall and CPU time, grid."""
    import tempfile

    out = {}
    for cfg in sorted((ROOT / "config").glob("*.yaml")):
        p = load_preset(cfg)
        grid = RegionGrid.for_model(p.model)
        load = list(os.getloadavg())
        c0, t0 = _cpu_s(), time.perf_counter()
        res = precompute_region(p.model, grid)
        wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
        with tempfile.TemporaryDirectory() as tmp:
            size = region_from_computation(res, p.name).save(Path(tmp) / f"{p.name}.vsr")
        bd, bv = grid.basin_grid()
        out[p.name] = {"precompute_s": wall, "cpu_s": cpu, "load_average_before": load,
                       "grid": asdict(grid), "basin_nodes": int(bd.size * bv.size),
                       "region_bytes": size}
        print(f"precompute {p.name}: {wall:.1f} s wall, {cpu:.1f} s CPU ({grid.rows} rows, "
              f"{grid.columns} columns, {bd.size * bv.size} basin nodes; load {load[0]:.1f})",
              flush=True)
    return out


def _precompute_only(out: Path) -> int:
    """Write the per-preset precompute figures into ``out``'s ``precompute`` key, with when and
    under which load they were measured; the file's other figures stay as they were."""
    result = json.loads(out.read_text()) if out.exists() else {}
    figures = _precompute_presets()
    figures["measured"] = {"date": dt.date.today().isoformat(), "cpus": os.cpu_count(),
                           "load_average_after": list(os.getloadavg())}
    result["precompute"] = figures
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    print(f"wrote {out} (precompute only)")
    return 0




def _prediction_cost(region: Region, inputs: list[tuple]) -> dict:
    """assess with and without the time-to-loss prediction, interleaved in rounds (same load)."""
    on, off = AssessOptions(predict=True), AssessOptions(predict=False)
    t_on, t_off = [], []
    for _ in range(3):
        t_off.append(_time(region, inputs, off))
        t_on.append(_time(region, inputs, on))
    a, b = np.concatenate(t_on), np.concatenate(t_off)
    out = {"prediction_mean_ratio": float(a.mean() / b.mean()),
           "prediction_p50_ratio": float(np.median(a) / np.median(b)),
           "prediction_p99_ratio": float(np.percentile(a, 99) / np.percentile(b, 99)),
           "prediction_mean_us": float(a.mean()), "no_prediction_mean_us": float(b.mean())}
    print(f"prediction cost: mean {out['prediction_mean_us']:.1f} us vs "
          f"{out['no_prediction_mean_us']:.1f} us (x{out['prediction_mean_ratio']:.2f}), "
          f"p50 x{out['prediction_p50_ratio']:.2f}, p99 x{out['prediction_p99_ratio']:.2f}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--region", default=str(ROOT / "regions" / "vehicle.vsr"))
    ap.add_argument("--config", default=str(ROOT / "config" / "vehicle.yaml"))
    ap.add_argument("--precompute", action="store_true", help="time a fresh precompute")
    ap.add_argument("--inputs", type=int, default=10000)
    ap.add_argument("--margin-inputs", type=int, default=1000)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "region.json"))
    ap.add_argument("--precompute-presets", action="store_true",
                    help="time a fresh precompute of every preset in config/")
    ap.add_argument("--precompute-only", action="store_true",
                    help="only --precompute-presets, merged into the existing results file as "
                         "its `precompute` key (the other figures are kept as they were)")
    ap.add_argument("--prediction", action="store_true",
                    help="time assess with and without time_to_loss_s, side by side")
    args = ap.parse_args(argv)
    if args.precompute_only:
        return _precompute_only(Path(args.out))
    preset = load_preset(args.config)
    result: dict = {"preset": preset.name, "date": dt.date.today().isoformat(),
                    "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                                "numpy": np.__version__,
                                "load_average": list(os.getloadavg())},
                    "kernel_backend": kernel_backend()}
    if args.precompute:
        t0 = time.perf_counter()
        res = precompute_region(preset.model, RegionGrid.for_model(preset.model))
        result["precompute_s"] = time.perf_counter() - t0
        region_from_computation(res, preset.name).save(args.region)
        print(f"precompute: {result['precompute_s']:.1f} s")
    if args.precompute_presets:
        result["precompute"] = _precompute_presets()
    region = load_region(args.region, preset.hash)
    t0 = time.perf_counter()
    region.preload_basins()  # what the monitor does at start-up
    result["preload_basins_s"] = time.perf_counter() - t0
    grid = region.grid
    bd, bv = grid.basin_grid()
    result.update(region_bytes=Path(args.region).stat().st_size, grid=asdict(grid),
                  grid_spacings={
                      "row_speed_ratio": (grid.speed_max / grid.speed_min) ** (1 / (grid.rows - 1)),
                      "column_steering_max_step_rad": float(np.max(np.diff(grid.column_angles()))),
                      "basin_steering_step_rad": float(bd[1] - bd[0]),
                      "basin_speed_ratio": float(bv[1] / bv[0])})
    rng = np.random.default_rng(12)
    inputs = _inputs(region, args.inputs, rng)
    ts = _time(region, inputs)
    ts_nb = _time(_without_basins(region), inputs)
    ts_cpu = _cpu_time(region, inputs)
    result.update(assess_inputs=len(inputs), assess_p50_us=float(np.percentile(ts, 50)),
                  assess_p99_us=float(np.percentile(ts, 99)),
                  assess_p50_us_no_basin=float(np.percentile(ts_nb, 50)),
                  assess_p99_us_no_basin=float(np.percentile(ts_nb, 99)),
                  assess_p50_us_cpu=float(np.percentile(ts_cpu, 50)),
                  assess_p99_us_cpu=float(np.percentile(ts_cpu, 99)))
    print(f"assess: p50 {result['assess_p50_us']:.1f} us, p99 {result['assess_p99_us']:.1f} us; "
          f"without basins p50 {result['assess_p50_us_no_basin']:.1f}, "
          f"p99 {result['assess_p99_us_no_basin']:.1f} us  (n = {len(inputs)})")
    if args.prediction:
        result.update(_prediction_cost(region, inputs))
    if args.margin_inputs:
        result.update(_margins(region, args.margin_inputs))
        print(f"margins: max error {result['margin_max_error_rad']:.2e} rad, "
              f"{result['speed_max_error_mps']:.2e} m/s over {result['margin_inputs']} inputs")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
