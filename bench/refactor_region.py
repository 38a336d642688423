#!/usr/bin/env python3
"""Side-by-side assess timing of two checkouts of the core: writes bench/results/refactor_region.json.

    python3 bench/refactor_region.py [--base-commit 5a07c39 | --base /path/to/checkout]
                                     [--rounds 3] [--inputs 10000] [--clock cpu|wall]
                                     [--prediction] [--out FILE]

Issue 10 asks that the refactoring keep ``bench/region.py``'s figures within 10 %, measured side
by side in one run. The two checkouts may have different module layouts, so each measurement runs
in a child process with that checkout's ``src/vehstab_core`` first on the path; children of the
two checkouts alternate (base, this, base, this, ...) so that a change of machine load hits both.
Each child times :func:`assess` exactly as ``bench/region.py`` does (its ``_inputs``, ``_time``
and ``_without_basins`` are executed from that file, so there is one copy of the procedure) on the
same seeded inputs and the same region file; by default each call is timed by the thread's CPU
time instead of the wall clock (``--clock cpu``: on a shared machine the wall clock times the
other processes too). Reported: per checkout the median over rounds of
p50/p99 [us], with and without the basin shapes, the ratios this / base (of the medians, and the
median of each round's ratio), and the load average
before and after (p99 means little on a loaded machine). Each child preloads the basin shapes as
the monitor does at start-up (with numba installed, the scalar path then uses the compiled
kernels). ``--prediction`` adds each checkout's cost of ``time_to_loss_s``
(``prediction_mean_ratio``: assess with it over without it, in the same child; the issue 14
target is <= 1.1). Issue 13's scalar-path work wrote
bench/results/region_scalar_speed_side_by_side.json with ``--base`` its starting commit. The default base is the commit before the
subpackage layout (5a07c39), exported with ``git archive`` into a temporary directory. About
1.5 min at the defaults on an idle 2-core machine.
"""
from __future__ import annotations

import argparse
import ast
import datetime as dt
import importlib
import json
import math
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BASE_COMMIT = "5a07c39"  # the last commit of the flat layout (issue 10's starting point)
_HELPERS = ("_inputs", "_time", "_without_basins")


class _CpuClock:
    """Stands in for the ``time`` module of bench/region.py's ``_time``: its ``perf_counter_ns``
    is the thread's CPU time, which a busy machine's other processes do not add to."""

    perf_counter_ns = staticmethod(time.thread_time_ns)


def _child(region_path: str, n: int, clock: str, prediction: bool) -> None:
    try:  # the subpackage layout
        from vehstab_core.region.assess import AssessOptions, assess
        from vehstab_core.region.table import Region, load_region
    except ImportError:  # the flat layout before it
        from vehstab_core.assess import AssessOptions, assess
        from vehstab_core.region import Region, load_region
    tree = ast.parse((ROOT / "bench" / "region.py").read_text())
    defs = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name in _HELPERS]
    ns = {"np": np, "math": math, "time": _CpuClock if clock == "cpu" else time,
          "assess": assess, "Region": Region,
          "AssessOptions": AssessOptions}  # each checkout's own defaults
    exec(compile(ast.Module(defs, []), "bench/region.py", "exec"), ns)
    region = load_region(region_path)
    preload = getattr(region, "preload_basins", None)
    if preload is not None:  # what the monitor does at start-up (and bench/region.py)
        preload()
    inputs = ns["_inputs"](region, n, np.random.default_rng(0))
    out = {}
    for tag, reg in (("", region), ("_no_basin", ns["_without_basins"](region))):
        ts = ns["_time"](reg, inputs)
        out[f"assess_p50_us{tag}"] = float(np.percentile(ts, 50))
        out[f"assess_p99_us{tag}"] = float(np.percentile(ts, 99))
        out[f"assess_mean_us{tag}"] = float(np.mean(ts))
    if prediction:  # bench/region.py --prediction's figures, this checkout against itself
        on = ns["_time"](region, inputs, AssessOptions(predict=True))
        out.update(prediction_mean_us=float(np.mean(on)),
                   prediction_p50_us=float(np.percentile(on, 50)),
                   prediction_p99_us=float(np.percentile(on, 99)))
        out.update(prediction_mean_ratio=out["prediction_mean_us"] / out["assess_mean_us"],
                   prediction_p99_ratio=out["prediction_p99_us"] / out["assess_p99_us"])
    print(json.dumps(out))


def _tree(src: Path, name: str, links: Path, clock: str) -> dict:
    """A checkout's core imported as package ``name`` (a link to its ``vehstab_core``: the region
    and model layers import relatively, so two checkouts load side by side in one process),
    with bench/region.py's helpers bound to it."""
    link = links / name
    link.symlink_to(src / "src" / "vehstab_core" / "vehstab_core", target_is_directory=True)
    if str(links) not in sys.path:
        sys.path.insert(0, str(links))
    assess_mod = importlib.import_module(f"{name}.region.assess")
    table = importlib.import_module(f"{name}.region.table")
    tree = ast.parse((ROOT / "bench" / "region.py").read_text())
    defs = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name in _HELPERS]
    ns = {"np": np, "math": math, "time": _CpuClock if clock == "cpu" else time,
          "assess": assess_mod.assess, "Region": table.Region,
          "AssessOptions": assess_mod.AssessOptions}
    exec(compile(ast.Module(defs, []), "bench/region.py", "exec"), ns)
    ns["load_region"] = table.load_region
    return ns


def _interleaved(base: Path, region_path: str, n: int, clock: str, prediction: bool,
                 links: Path) -> dict:
    """Both checkouts in this process, every input timed with one right after the other (the
    order flipped each input): on a loaded machine the pair sees the same load, which
    alternating processes do not. Percentiles per checkout and their ratios, and the median of
    the per-input ratios."""
    trees = {"base": _tree(base, "vehstab_core_base", links, clock),
             "this": _tree(ROOT, "vehstab_core_this", links, clock)}
    regions = {}
    for name, ns in trees.items():
        reg = ns["load_region"](region_path)
        reg.preload_basins()
        regions[name] = {"": reg, "_no_basin": ns["_without_basins"](reg)}
    inputs = trees["this"]["_inputs"](regions["this"][""], n, np.random.default_rng(0))
    cases = [("", "", False), ("_no_basin", "_no_basin", False)]
    if prediction:
        cases.append(("_prediction", "", True))
    tick = time.thread_time_ns if clock == "cpu" else time.perf_counter_ns
    out: dict = {"base": {}, "this": {}, "ratio_this_over_base": {}, "median_paired_ratio": {}}
    for tag, which, predict in cases:
        calls = {name: (ns["assess"], regions[name][which], ns["AssessOptions"](predict=predict))
                 for name, ns in trees.items()}
        for f, reg, opt in calls.values():
            for x in inputs[:500]:  # warm-up
                f(reg, *x, options=opt)
        ts = {name: np.empty(len(inputs)) for name in calls}
        for i, x in enumerate(inputs):
            for name in (("base", "this") if i % 2 else ("this", "base")):
                f, reg, opt = calls[name]
                t0 = tick()
                f(reg, *x, options=opt)
                ts[name][i] = (tick() - t0) / 1e3
        done = []
        for stat, fn in (("p50", lambda t: np.percentile(t, 50)),
                         ("p99", lambda t: np.percentile(t, 99)), ("mean", np.mean)):
            key = f"assess_{stat}_us{tag}"
            for name in calls:
                out[name][key] = float(fn(ts[name]))
            out["ratio_this_over_base"][key] = out["this"][key] / out["base"][key]
            done.append(f"{stat} {out['ratio_this_over_base'][key]:.3f}")
        out["median_paired_ratio"][f"assess_us{tag}"] = float(np.median(ts["this"] / ts["base"]))
        print(f"this / base{tag or ''}: " + ", ".join(done), flush=True)
    if prediction:
        for name in trees:
            f = out[name]
            f["prediction_mean_ratio"] = f["assess_mean_us_prediction"] / f["assess_mean_us"]
            f["prediction_p50_ratio"] = f["assess_p50_us_prediction"] / f["assess_p50_us"]
            f["prediction_p99_ratio"] = f["assess_p99_us_prediction"] / f["assess_p99_us"]
    return out


def _measure(src: Path, region: str, n: int, clock: str, prediction: bool) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(src / "src" / "vehstab_core"), PYTHONDONTWRITEBYTECODE="1")
    res = subprocess.run([sys.executable, __file__, "--child", "--region", region,
                          "--inputs", str(n), "--clock", clock]
                         + (["--prediction"] if prediction else []), env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def _export(commit: str, into: Path) -> Path:
    """``git archive`` of ``commit``'s src/vehstab_core into ``into``; the checkout root."""
    archive = into / "base.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(archive), commit,
                    "src/vehstab_core"], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter="data")
    return into


def _compare(base: Path, region: str, rounds: int, n: int, clock: str,
             prediction: bool) -> dict[str, list[dict[str, float]]]:
    runs: dict[str, list[dict[str, float]]] = {"base": [], "this": []}
    for k in range(rounds):
        for name, src in (("base", base), ("this", ROOT)):
            runs[name].append(_measure(src, region, n, clock, prediction))
            print(f"round {k + 1} {name}: {runs[name][-1]}", flush=True)
    return runs


def _write_interleaved(args, load_before: float) -> int:
    with tempfile.TemporaryDirectory(prefix="vehstab-base-") as tmp:
        if args.base is None:
            (Path(tmp) / "base").mkdir()
        base = args.base or _export(args.base_commit, Path(tmp) / "base")
        links = Path(tmp) / "links"
        links.mkdir()
        figures = _interleaved(Path(base).resolve(), args.region, args.inputs, args.clock,
                               args.prediction, links)
    doc = {"bench": "bench/refactor_region.py --interleave", "argv": sys.argv[1:],
           "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
           "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                       "load_average_1min_at_start": load_before,
                       "load_average_1min_at_end": os.getloadavg()[0]},
           "base": str(args.base) if args.base else f"{args.base_commit} (git archive)",
           "this": str(ROOT), "region": args.region, "inputs": args.inputs,
           "clock": args.clock, **figures}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(doc, indent=2) + "\n")
    for key, r in figures["ratio_this_over_base"].items():
        print(f"{key:30s} base {figures['base'][key]:8.1f}  this {figures['this'][key]:8.1f}  "
              f"ratio {r:.3f}")
    print(f"load average (1 min) {load_before:.1f} at start, "
          f"{doc['machine']['load_average_1min_at_end']:.1f} at end; wrote {args.out}")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base", type=Path, help="another checkout (its repository root); "
                    "default: --base-commit exported into a temporary directory")
    ap.add_argument("--base-commit", default=BASE_COMMIT)
    ap.add_argument("--region", default=str(ROOT / "regions" / "vehicle.vsr"))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--inputs", type=int, default=10000)
    ap.add_argument("--clock", choices=["cpu", "wall"], default="cpu",
                    help="time each call by the thread's CPU time (default: a loaded machine's "
                         "other processes do not count) or by the wall clock (bench/region.py's)")
    ap.add_argument("--prediction", action="store_true",
                    help="also time assess with time_to_loss_s (AssessOptions(predict=True)) "
                         "and report its cost over the same checkout's assess without it")
    ap.add_argument("--interleave", action="store_true",
                    help="both checkouts in one process, each input timed by one and then the "
                         "other (for a loaded machine; the core's region and model layers must "
                         "import relatively, as they do since the subpackage layout)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "refactor_region.json"))
    args = ap.parse_args()
    if args.child:
        _child(args.region, args.inputs, args.clock, args.prediction)
        return 0
    load_before = os.getloadavg()[0]
    if args.interleave:
        return _write_interleaved(args, load_before)
    if args.base is not None:
        base = str(args.base)
        runs = _compare(args.base, args.region, args.rounds, args.inputs, args.clock,
                        args.prediction)
    else:
        base = f"{args.base_commit} (git archive)"
        with tempfile.TemporaryDirectory(prefix="vehstab-base-") as tmp:
            runs = _compare(_export(args.base_commit, Path(tmp)), args.region, args.rounds,
                            args.inputs, args.clock, args.prediction)
    keys = list(runs["base"][0])
    median = {name: {key: float(np.median([r[key] for r in rs])) for key in keys}
              for name, rs in runs.items()}
    ratio = {key: median["this"][key] / median["base"][key] for key in keys}
    # Each round's pair ran back to back: the median of their ratios cancels most of the
    # machine's drift between rounds, which the ratio of the medians does not.
    paired = {key: float(np.median([t[key] / b[key] for b, t in zip(runs["base"], runs["this"])]))
              for key in keys}
    doc = {"bench": "bench/refactor_region.py", "argv": sys.argv[1:],
           "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
           "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                       "load_average_1min_at_start": load_before,
                       "load_average_1min_at_end": os.getloadavg()[0]},
           "base": base, "this": str(ROOT), "region": args.region,
           "inputs": args.inputs, "rounds": args.rounds, "clock": args.clock, "median": median,
           "ratio_this_over_base": ratio, "ratio_median_over_rounds": paired, "runs": runs}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(doc, indent=2) + "\n")
    for key in keys:
        print(f"{key:24s} base {median['base'][key]:8.1f}  this {median['this'][key]:8.1f}  "
              f"ratio {ratio[key]:.3f} (median over rounds {paired[key]:.3f})")
    print(f"load average (1 min) {load_before:.1f} at start, "
          f"{doc['machine']['load_average_1min_at_end']:.1f} at end; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
