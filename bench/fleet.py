#!/usr/bin/env python3
"""Bench of the batch assessment and of `vehstab scan` on Dask: writes bench/results/fleet.json.

    python3 bench/fleet.py [--region regions/vehicle.vsr] [--inputs 100000] [--logs 8]
                           [--states 6000] [--tiny-logs 16]

Figures (issue 13; nothing asserts on them):

* ``batch_states_per_s``: states per second of :func:`assess_batch` on one core (this process,
  numpy single-threaded by the environment variables set below) over ``--inputs`` states of the
  mix of ``src/vehstab_core/test/batch_inputs.py`` (45 % near their equilibrium, 35 % anywhere,
  10 % outside the table, 10 % invalid; mu 60 % known, 15 % unknown, 25 % the preset's; sigma
  > 0 for 20 %), with basins; ``batch_states_per_s_known_mu``: the same states with every
  unknown mu set to 0.6 and sigma 0 (what the rest of a log costs); ``scalar_states_per_s``:
  :func:`assess` on 5,000 of the same states, side by side, and the ratio. ``kernel_backend``:
  the basin kernels used (numba when installed, region/kernels.py); ``..._numpy``: the same
  batches on the numpy fallback, side by side, ``batch_kernel_speedup`` the ratio; ``..._cpu``:
  rates from this process's CPU time (less sensitive to other load on a shared machine).
* ``read_us_per_state``: reading a log's states (mcap + CDR), per state.
* ``scan_states_per_s_1`` / ``_2``: a scan of ``--logs`` generated logs of ``--states`` states
  (100 Hz, known mu) on a local cluster of 1 and of 2 worker processes (after the cluster is up
  and the region loaded), and their ratio; ``scan_overhead_s``: wall time per log of a scan of
  ``--tiny-logs`` logs of 10 states on 1 worker (task round trip, open, summary, write-up).
* ``scalar_profile``: the functions that dominate the scalar :func:`assess` (cProfile, tottime
  share) on 3,000 states of the mix.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import datetime as dt  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import pstats  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "vehstab_core" / "test"))

from batch_inputs import batch_inputs  # noqa: E402
from fleet_logs import write_drive_log  # noqa: E402
from vehstab_core.fleet import connect, read_log_states, scan  # noqa: E402
from vehstab_core.region.assess import assess  # noqa: E402
from vehstab_core.region.batch import assess_batch, warm_up  # noqa: E402
from vehstab_core.region.kernels import kernel_backend, use_backend  # noqa: E402
from vehstab_core.region.table import load_region  # noqa: E402


def _batch(region, x, reps: int = 2) -> tuple[float, float, float, float]:
    """(best wall rate, best CPU-time rate [states/s], scalar share, N/A share)."""
    best = best_cpu = 0.0
    share = early = 0.0
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        a = assess_batch(region, x["steering_angle"], x["speed"], x["beta"], x["r"], x["mu"],
                         x["sigma"])
        best = max(best, x["speed"].size / (time.perf_counter() - t0))
        best_cpu = max(best_cpu, x["speed"].size / (time.process_time() - c0))
        share, early = a.scalar_share, a.early_share
    return best, best_cpu, share, early


def _scalar(region, x, n: int) -> float:
    t0 = time.perf_counter()
    for i in range(n):
        assess(region, x["steering_angle"][i], x["speed"][i], x["beta"][i], x["r"][i],
               x["mu"][i], x["sigma"][i])
    return n / (time.perf_counter() - t0)


def _profile(region, x, n: int) -> list[dict]:
    prof = cProfile.Profile()
    prof.enable()
    _scalar(region, x, n)
    prof.disable()
    st = pstats.Stats(prof)
    total = sum(v[2] for v in st.stats.values())
    rows = sorted(((v[2], k) for k, v in st.stats.items()), reverse=True)[:10]
    return [{"function": f"{Path(k[0]).name}:{k[1]}({k[2]})", "tottime_share": round(t / total, 3)}
            for t, k in rows]


def _scan_rate(files, region_path, workers: int) -> tuple[float, float, int]:
    with connect(workers=workers) as cluster:
        scan(files[:workers], region_path, cluster)  # start-up: plugin, imports, warm caches
        res = scan(files, region_path, cluster)
    return res.states / res.seconds, res.seconds, res.states


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--region", default=str(ROOT / "regions" / "vehicle.vsr"))
    ap.add_argument("--inputs", type=int, default=100_000)
    ap.add_argument("--logs", type=int, default=8)
    ap.add_argument("--states", type=int, default=6000)
    ap.add_argument("--tiny-logs", type=int, default=16)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "fleet.json"))
    args = ap.parse_args()
    region = load_region(args.region)
    t0 = time.perf_counter()
    warm_up(region)
    warm_s = time.perf_counter() - t0
    x = batch_inputs(args.inputs, seed=2026)
    known = dict(x, mu=np.where(np.isnan(x["mu"]), 0.6, x["mu"]), sigma=np.zeros_like(x["sigma"]))
    backend = kernel_backend()
    rate, rate_cpu, share, early = _batch(region, x)
    rate_known, rate_known_cpu, share_known, _ = _batch(region, known)
    use_backend("numpy")  # the fallback side by side (same inputs, same process)
    rate_np, rate_np_cpu, _, _ = _batch(region, x)
    rate_known_np, _, _, _ = _batch(region, known)
    use_backend(None)
    scalar = _scalar(region, x, 5000)
    profile = _profile(region, x, 3000)
    out: dict = {"date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                 "machine": platform.processor() or platform.machine(),
                 "cpus": os.cpu_count(), "load_average_at_start": os.getloadavg()[0],
                 "inputs": args.inputs, "region": Path(args.region).name,
                 "warm_up_s": warm_s, "kernel_backend": backend,
                 "batch_states_per_s": rate, "batch_states_per_s_cpu": rate_cpu,
                 "batch_scalar_share": share,
                 "batch_scalar_share_not_applicable": early,
                 "batch_states_per_s_known_mu": rate_known,
                 "batch_states_per_s_known_mu_cpu": rate_known_cpu,
                 "batch_states_per_s_numpy": rate_np, "batch_states_per_s_numpy_cpu": rate_np_cpu,
                 "batch_states_per_s_known_mu_numpy": rate_known_np,
                 "batch_kernel_speedup": rate / rate_np,
                 "batch_scalar_share_known_mu": share_known,
                 "scalar_states_per_s": scalar, "batch_over_scalar": rate / scalar,
                 "scalar_profile": profile}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        files = [write_drive_log(d / f"log{k}.mcap", n=args.states, seed=k, gaps=0)
                 for k in range(args.logs)]
        t0 = time.perf_counter()
        n = sum(len(s) for s in read_log_states(files[0]).series.values())
        out["read_us_per_state"] = (time.perf_counter() - t0) / n * 1e6
        r1, s1, states = _scan_rate(files, args.region, 1)
        r2, s2, _ = _scan_rate(files, args.region, 2)
        out.update({"scan_logs": args.logs, "scan_states": states,
                    "scan_states_per_s_1": r1, "scan_states_per_s_2": r2,
                    "scan_ratio_2_over_1": r2 / r1, "scan_seconds_1": s1, "scan_seconds_2": s2})
        tiny = [write_drive_log(d / f"tiny{k}.mcap", n=10, seed=k, gaps=0)
                for k in range(args.tiny_logs)]
        with connect(workers=1) as cluster:
            scan(tiny[:1], args.region, cluster)
            res = scan(tiny, args.region, cluster)
        out["scan_overhead_s"] = res.seconds / len(tiny)
    out["load_average_at_end"] = os.getloadavg()[0]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    for k, v in out.items():
        if k != "scalar_profile":
            print(f"{k}: {v:.4g}" if isinstance(v, float) else f"{k}: {v}")
    for row in profile:
        print(f"  {row['tottime_share']:.1%}  {row['function']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
