#!/usr/bin/env python3
"""Predicted time to loss of control against brute-force simulation: bench/results/time_to_loss.json.

    python3 bench/time_to_loss.py --region REGION.vsr [--cases 60] [--figure docs/img/time_to_loss.png]
                                  [--cost 1000]

For seeded random states and inputs that are not table nodes, in five families -- just past a
fold (state near the vanished equilibrium), past the Hopf point (no stable equilibrium, unstable
focus), inside the subcritical band with the state outside the cycle, outside the basin of a
stable equilibrium, and states along steering ramps that keep going past the fold -- it
compares ``assess(...).time_to_loss_s`` with the time the model itself takes to reach
|beta| = the loss bound under the held inputs (RK4, step 1 ms, up to 12 s). Figures: relative
error |pred - sim| / sim where the simulated time is in [0.2, 5] s (median, 90th percentile, per
family and overall), the share of cases that took the normal form (the rest integrated), and
the counts of disagreements about whether loss happens at all. Nothing asserts on them.

``--cost N``: the cost of the prediction, side by side in one run: N inputs of
bench/region.py's mix (10 % invalid, 10 % outside the table, the rest anywhere in |delta| <= 0.3
rad, 5-50 m/s), each assessed with ``AssessOptions(predict=True)`` and without, interleaved
over 5 rounds, timed in process CPU time; per input the fastest of its rounds (what the code
costs, not the machine's load at that instant), then the ratio of the sums (``cost.mean_ratio``) and of the medians.
The plain means of all rounds are kept too (``cost.mean_ratio_all_rounds``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

import importlib  # noqa: E402
import time  # noqa: E402
from vehstab_core.model.escape import time_to_sideslip_bound  # noqa: E402
from vehstab_core.model.planar import PlanarField  # noqa: E402
from vehstab_core.region.assess import AssessOptions, assess  # noqa: E402
from vehstab_core.region.table import load_region  # noqa: E402

T_MAX = 12.0
assess_module = importlib.import_module("vehstab_core.region.assess")
_calls = {"integrated": 0}
_original = assess_module.integrated_time_to_loss


PREDICT = AssessOptions(predict=True)  # the prediction is off by default under STATIC

def _counting(*args, **kwargs):
    _calls["integrated"] += 1
    return _original(*args, **kwargs)


assess_module.integrated_time_to_loss = _counting
prediction_module = importlib.import_module("vehstab_core.region.prediction")
_table_at = prediction_module.EscapeTable.at


def _counting_table(self, *args):
    t = _table_at(self, *args)
    _calls["table"] = _calls.get("table", 0) + (t is not None)
    return t


prediction_module.EscapeTable.at = _counting_table


def _truth(region, d, v, mu, b, r) -> float:
    return time_to_sideslip_bound(PlanarField(region.params, d, v, mu), b, r, region.loss_bound,
                                  T_MAX, 0.001)


def _critical(region, v, mu) -> float:
    return assess(region, 0.005, v, 0.0, 0.0, mu).critical_steering_angle_left


def _fold_cases(region, rng, n):
    out = []
    while len(out) < n:
        v, mu = rng.uniform(12, 35), rng.uniform(0.3, 1.0)
        dc = _critical(region, v, mu)
        if not math.isfinite(dc):
            continue
        eq = assess(region, dc - rng.uniform(0.0005, 0.004), v, 0.0, 0.0, mu)
        b = eq.equilibrium_sideslip_angle + rng.normal(0, 0.002)
        out.append((dc + rng.uniform(0.0003, 0.008), v, mu, b, eq.equilibrium_yaw_rate))
    return out


def _hopf_cases(region, rng, n):
    out = []
    while len(out) < n:
        v, mu = rng.uniform(18, 30), 0.3
        dc = _critical(region, v, mu)
        d = rng.uniform(dc + 0.01, 0.11)
        out.append((d, v, mu, rng.normal(0, 0.04), rng.normal(0, 0.1)))
    return out


def _band_cases(region, rng, n):
    speeds, dh, de = region.band
    out, tries = [], 0
    while len(out) < n and tries < 50 * n and len(speeds) >= 2:
        tries += 1
        ve = rng.uniform(speeds[0], speeds[-1])
        lo, hi = sorted((np.interp(ve, speeds, dh), np.interp(ve, speeds, de)))
        d = rng.uniform(lo, hi)
        eq = assess(region, d, ve, 0.0, 0.0, 0.3)
        if not math.isfinite(eq.equilibrium_sideslip_angle):
            continue
        ang, rad = rng.uniform(0, 2 * math.pi), rng.uniform(0.01, 0.08)
        out.append((d, ve, 0.3, eq.equilibrium_sideslip_angle + rad * math.cos(ang),
                    eq.equilibrium_yaw_rate + 5 * rad * math.sin(ang)))
    return out


def _basin_cases(region, rng, n):
    out, tries = [], 0
    while len(out) < n and tries < 100 * n:
        tries += 1
        d, v, mu = rng.uniform(0, 0.03), rng.uniform(15, 35), rng.uniform(0.3, 1.0)
        b, r = rng.uniform(-0.25, 0.25), rng.uniform(-0.8, 0.8)
        a = assess(region, d, v, b, r, mu)
        if math.isfinite(a.equilibrium_sideslip_angle) and not a.in_basin:
            out.append((d, v, mu, b, r))
    return out


def _ramp_cases(region, rng, n):
    out = []
    while len(out) < n:
        v, mu, rate = rng.uniform(15, 30), rng.uniform(0.3, 1.0), rng.uniform(0.01, 0.04)
        dc = _critical(region, v, mu)
        if not math.isfinite(dc):
            continue
        b = r = t = 0.0
        h, d = 0.002, 0.0
        samples = sorted(rng.uniform(dc, dc + 0.01, 3))
        while samples and abs(b) < region.loss_bound:
            f = PlanarField(region.params, d, v, mu)
            k1 = f(b, r)
            k2 = f(b + 0.5 * h * k1[0], r + 0.5 * h * k1[1])
            k3 = f(b + 0.5 * h * k2[0], r + 0.5 * h * k2[1])
            k4 = f(b + h * k3[0], r + h * k3[1])
            b += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            r += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            t += h
            d = rate * t
            if d >= samples[0]:
                samples.pop(0)
                out.append((d, v, mu, b, r))
    return out[:n]


def _score(preds, sims) -> dict:
    p, s = np.asarray(preds), np.asarray(sims)
    window = np.isfinite(s) & (s >= 0.2) & (s <= 5.0)
    both = window & np.isfinite(p)
    rel = np.abs(p[both] - s[both]) / s[both]
    return {"cases": int(p.size), "in_window": int(window.sum()),
            "predicted_no_loss_but_lost_in_window": int((window & ~np.isfinite(p)).sum()),
            "predicted_loss_but_no_loss": int((np.isfinite(p) & ~np.isfinite(s)).sum()),
            "median_relative_error": float(np.median(rel)) if rel.size else math.nan,
            "p90_relative_error": float(np.percentile(rel, 90)) if rel.size else math.nan}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--region", required=True, help="a region file with prediction data")
    ap.add_argument("--cases", type=int, default=60, help="cases per family")
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "time_to_loss.json"))
    ap.add_argument("--figure", default=str(ROOT / "docs" / "img" / "time_to_loss.png"))
    ap.add_argument("--cost", type=int, default=0, help="also time N assessments with and "
                    "without the prediction")
    args = ap.parse_args(argv)
    region = load_region(args.region)
    if region.folds is None:
        print(f"{args.region}: no prediction data (computed before it existed)")
        return 2
    rng = np.random.default_rng(args.seed)
    families = {"past_fold": _fold_cases, "past_hopf": _hopf_cases,
                "subcritical_band": _band_cases, "outside_basin": _basin_cases,
                "steering_ramp": _ramp_cases}
    result, all_p, all_s, plot = {"region": Path(args.region).name, "families": {}}, [], [], {}
    for name, make in families.items():
        cases = make(region, rng, args.cases)
        preds, normal_form, table = [], [], []
        for d, v, mu, b, r in cases:
            before, before_table = _calls["integrated"], _calls.get("table", 0)
            preds.append(assess(region, d, v, b, r, mu, options=PREDICT).time_to_loss_s)
            table.append(_calls.get("table", 0) > before_table)
            normal_form.append(_calls["integrated"] == before and not table[-1]
                               and math.isfinite(preds[-1]))
        sims = [_truth(region, *c) for c in cases]
        fam = _score(preds, sims)
        fam["share_normal_form"] = float(np.mean(normal_form)) if cases else math.nan
        fam["share_table"] = float(np.mean(table)) if cases else math.nan
        tb = np.asarray(table, dtype=bool)
        fam["table_only"] = _score(np.asarray(preds)[tb], np.asarray(sims)[tb])
        nf = np.asarray(normal_form, dtype=bool)
        fam["normal_form_only"] = _score(np.asarray(preds)[nf], np.asarray(sims)[nf])
        result["families"][name] = fam
        all_p += preds
        all_s += sims
        plot[name] = (sims, preds)
        print(f"{name:17s} n {fam['cases']:3d} in [0.2,5] s {fam['in_window']:3d}  median "
              f"{fam['median_relative_error']:.3f}  p90 {fam['p90_relative_error']:.3f}  "
              f"normal form {fam['share_normal_form']:.0%}  table {fam['share_table']:.0%}  missed {fam['predicted_no_loss_but_lost_in_window']}"
              f"  false {fam['predicted_loss_but_no_loss']}  (normal-form cases: median "
              f"{fam['normal_form_only']['median_relative_error']:.3f}, p90 "
              f"{fam['normal_form_only']['p90_relative_error']:.3f})")
    result["overall"] = _score(all_p, all_s)
    if args.cost:
        result["cost"] = _cost(region, args.cost, args.seed)
    o = result["overall"]
    print(f"overall: median {o['median_relative_error']:.3f}, p90 {o['p90_relative_error']:.3f} "
          f"over {o['in_window']} cases in [0.2, 5] s")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    _figure(plot, args.figure)
    print(f"wrote {args.out} and {args.figure}")
    return 0


def _cost(region, n: int, seed: int, rounds: int = 5) -> dict:
    """assess with / without the prediction on the same inputs, interleaved (see the docstring)."""
    sys.path.insert(0, str(ROOT / "bench"))
    from region import _inputs  # noqa: E402  (bench/region.py's input mix)
    inputs = _inputs(region, n, np.random.default_rng(seed))
    clock = time.process_time_ns  # CPU time of this process: the load of other processes drops out
    times = {True: np.empty((rounds, n)), False: np.empty((rounds, n))}
    options = {True: PREDICT, False: AssessOptions()}
    for x in inputs[:300]:  # warm-up: lazily rebuilt basin shapes
        assess(region, *x, options=PREDICT)
    for k in range(rounds):
        for on in ((False, True) if k % 2 == 0 else (True, False)):
            opt, row = options[on], times[on][k]
            for i, x in enumerate(inputs):
                t0 = clock()
                assess(region, *x, options=opt)
                row[i] = clock() - t0
    best_on, best_off = times[True].min(axis=0), times[False].min(axis=0)
    out = {"inputs": n, "rounds": rounds,
           "mean_ratio": float(best_on.sum() / best_off.sum()),
           "median_ratio": float(np.median(best_on) / np.median(best_off)),
           "mean_ratio_all_rounds": float(times[True].mean() / times[False].mean()),
           "mean_us_with": float(best_on.mean() / 1e3),
           "mean_us_without": float(best_off.mean() / 1e3),
           "load_average": list(os.getloadavg())}
    print(f"cost: with prediction {out['mean_us_with']:.1f} us, without "
          f"{out['mean_us_without']:.1f} us per assessment: x{out['mean_ratio']:.2f} (median "
          f"x{out['median_ratio']:.2f}; all rounds x{out['mean_ratio_all_rounds']:.2f}; load "
          f"{out['load_average'][0]:.1f})")
    return out


def _figure(plot: dict, path: str) -> None:
    import matplotlib  # reason: optional extra, only for the figure
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # reason: optional extra, only for the figure
    fig, ax = plt.subplots(figsize=(6, 5))
    for name, (s, p) in plot.items():
        s, p = np.asarray(s), np.asarray(p)
        ok = np.isfinite(s) & np.isfinite(p)
        ax.loglog(s[ok], p[ok], ".", label=name)
    ax.plot([0.05, 12], [0.05, 12], "k-", lw=0.8)
    for f in (0.7, 1.3):
        ax.plot([0.05, 12], [0.05 * f, 12 * f], "k:", lw=0.6)
    ax.axvspan(0.2, 5.0, color="0.9", zorder=0)
    ax.set_xlabel("simulated time to |beta| = 0.3 rad under held inputs [s]")
    ax.set_ylabel("predicted time_to_loss_s [s]")
    ax.set_title("time to loss of control: prediction vs simulation")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
