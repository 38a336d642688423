#!/usr/bin/env python3
"""Early warning at the false-alarm rates a car can live with: four monitors, two suites.

    python3 bench/early_warning.py [--workers 2] [--suite own_model|commonroad_mb|both]
                                   [--quick] [--no-docs] [--out PATH]

For each suite (``own_model``: the single-track model as the truth, >= 20 h of near-limit
benign driving on fresh seeds plus ramps, steps, sine with dwell and friction drops;
``commonroad_mb``: CommonRoad's multi-body BMW 320i as the truth, 3 h of rescaled benign
driving plus the same families, the monitor given a preset identified from a simulated log of
that plant) and each monitor (vehstab_predictive, its horizon swept; vehstab_static, its
on-delay swept; the production envelope and the Stanford envelope, their threshold scales
swept), the lead-time / false-alarm curve and the table at 1, 3 and 10 false alarms per hour
(interpolated only between measured points), every rate with its 95 % Poisson interval.

Writes ``bench/results/early_warning.json``, ``docs/img/early_warning_operating_points.png``
and the generated tables of ``docs/early_warning.md`` (between its ``<!-- early-warning:begin
-->`` / ``end`` markers). The per-state quantities of a suite are cached in
``out/early_warning/suite_<name>_<key>.npz`` keyed by the inputs and the code; plant runs in
``out/plant_cache/``. Definitions: :mod:`vehstab_core.sim.evaluation`; scenario matrices and
frozen grids: ``bench/_early_warning_lib.py`` and ``bench/_early_warning_plant.py``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import hashlib
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402

import _early_warning_lib as L  # noqa: E402
import _early_warning_plant as W  # noqa: E402
import _early_warning_score as S  # noqa: E402
from _tasks import git_revision, load_average, machine_info  # noqa: E402
from vehstab_core.errors import RegionError  # noqa: E402
from vehstab_core.model.params import load_preset  # noqa: E402
from vehstab_core.region.table import load_region  # noqa: E402
from vehstab_core.sim import evaluation as E  # noqa: E402
from vehstab_core.sim import plant_commonroad as P  # noqa: E402

ROOT = HERE.parent
RESULTS = HERE / "results" / "early_warning.json"
PLANT_LIMITS = HERE / "results" / "plant_limits.json"
DOC = ROOT / "docs" / "early_warning.md"
IMG = ROOT / "docs" / "img"
CACHE = ROOT / "out" / "early_warning"
PLANT_CACHE = ROOT / "out" / "plant_cache"
PRESET = ROOT / "config" / "vehicle.yaml"
IDENT_SEED, IDENT_DURATION, IDENT_MU = 7000, 300.0, 0.6
"""The identification log of the plant (bench/plant_log.py defaults)."""
SUITES = ("own_model", "commonroad_mb")
ORDER = ("commonroad_mb", "own_model")
"""Scored in this order (the smaller first); the JSON is written after each suite."""


def run(cmd: list[str]) -> None:
    """A step of the bench as a subprocess of this Python (its output shown)."""
    print("  $", " ".join(str(c) for c in cmd), flush=True)
    subprocess.run([sys.executable, *map(str, cmd)], check=True, cwd=ROOT)


def region_for(preset_path: Path, name: str, workers: int, quick: bool = False) -> Path:
    """A region of the preset with basins and prediction data: out/early_warning/<name>.vsr
    (computed once by ``vehstab precompute``; ``quick``: its coarse grid, <name>_quick.vsr)."""
    preset = load_preset(preset_path)
    path = CACHE / f"{name}{'_quick' if quick else ''}.vsr"
    try:
        region = load_region(path, preset.hash)
        if region.has_basins and region.folds is not None:
            return path
    except (RegionError, OSError):
        pass
    CACHE.mkdir(parents=True, exist_ok=True)
    run(["-m", "vehstab_core.cli", "precompute", "--config", preset_path, "--out", path,
         "--workers", workers, "--quiet", *(["--quick"] if quick else [])])
    return path


def identified_preset(workers: int) -> tuple[Path, dict]:
    """The plant's preset, identified from its simulated log (never from its equations)."""
    log = CACHE / f"plant_log_{IDENT_SEED}.csv"
    preset = CACHE / "plant_identified.yaml"
    car = P.plant_car(W.PARAMETER_SET)
    p = P._parameters(W.PARAMETER_SET)
    if not log.exists():
        run([HERE / "plant_log.py", "--seed", IDENT_SEED, "--duration", IDENT_DURATION,
             "--mu", IDENT_MU, "--out", log])
    if not preset.exists():
        # the car's mass, yaw inertia and axle positions are what a vehicle team knows;
        # the tyres are identified from the log
        run(["-m", "vehstab_core.cli", "identify", "--input", log, "--mass", car.mass,
             "--yaw-inertia", float(p.I_z), "--front-axle-distance", car.front_axle_distance,
             "--rear-axle-distance", car.rear_axle_distance, "--name", "plant_identified",
             "--out", preset, "--no-sensitivities", "--no-tune",
             "--bootstrap", 20])
    return preset, {"log": str(log.relative_to(ROOT)), "seed": IDENT_SEED,
                    "duration_s": IDENT_DURATION, "mu": IDENT_MU,
                    "known_car_data": {"mass_kg": car.mass, "yaw_inertia_kg_m2": float(p.I_z),
                                       "front_axle_distance_m": car.front_axle_distance,
                                       "rear_axle_distance_m": car.rear_axle_distance}}


def code_key(suite: str, *extra: object) -> str:
    """Hash of the code a suite's per-state quantities depend on, and of ``extra`` inputs."""
    h = hashlib.sha256()
    files = sorted((ROOT / "src" / "vehstab_core" / "vehstab_core").rglob("*.py"))
    files += [HERE / "_early_warning_lib.py"]
    if suite == "commonroad_mb":
        files += [HERE / "_early_warning_plant.py", HERE / "plant_log.py"]
    for f in files:
        h.update(f.read_bytes())
    h.update(json.dumps([str(e) for e in extra]).encode())
    return h.hexdigest()[:16]


def file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def build_suite(name: str, records, info: dict, params, region_path: Path, preset_hash: str,
                workers: int) -> L.Suite:
    t0 = time.perf_counter()
    print(f"  {name}: {len(records)} runs, {sum(r.steering_angle.size for r in records)} states "
          "to assess", flush=True)
    suite = L.concatenate(name, records, L.STEP, info)
    del records
    L.stanford_ratio(suite, params)
    suite.info["vehstab"] = L.vehstab_quantities(suite, region_path, preset_hash, workers)
    suite.info["build_wall_s"] = round(time.perf_counter() - t0, 1)
    return suite


def own_model_suite(workers: int, quick: bool) -> tuple[L.Suite, dict]:
    preset = load_preset(PRESET)
    region_path = region_for(PRESET, "vehicle", workers, quick)
    drives = 4 if quick else L.NEAR_LIMIT_DRIVES
    key = code_key("own_model", drives, file_hash(region_path), preset.hash)
    path = CACHE / f"suite_own_model_{key}.npz"
    context = {"preset": str(PRESET.relative_to(ROOT)), "region": str(region_path.relative_to(ROOT)),
               "params": preset.model, "cache": str(path.relative_to(ROOT))}
    if path.exists():
        print(f"  own_model: per-state quantities from {path.relative_to(ROOT)}")
        return L.load_suite(path), context
    t0 = time.perf_counter()
    region = load_region(region_path, preset.hash)
    crit = L.Critical(region, sorted({*L.MUS, *(m for pair in L.MU_DROPS for m in pair)}))
    records = L.own_model_records(preset.model, L.all_batches(crit, drives))
    info = {"simulation_wall_s": round(time.perf_counter() - t0, 1), "near_limit_drives_per_mu":
            drives, "near_limit_seeds": [L.EVAL_SEED + 1000 * i for i in range(len(L.MUS))]}
    suite = build_suite("own_model", records, info, preset.model, region_path, preset.hash,
                        workers)
    L.save_suite(suite, path)
    return suite, context


def plant_suite(workers: int, quick: bool) -> tuple[L.Suite, dict]:
    preset_path, ident = identified_preset(workers)
    preset = load_preset(preset_path)
    region_path = region_for(preset_path, "plant_identified", workers, quick)
    drives = 2 if quick else W.BENIGN_DRIVES
    jobs = (W.family_jobs()[::8] if quick else W.family_jobs()) + W.benign_jobs(drives)
    key = code_key("commonroad_mb", drives, quick, file_hash(region_path), preset.hash,
                   file_hash(PLANT_LIMITS))
    path = CACHE / f"suite_commonroad_mb_{key}.npz"
    context = {"preset": str(preset_path.relative_to(ROOT)), "identification": ident,
               "region": str(region_path.relative_to(ROOT)), "params": preset.model,
               "region_path": region_path, "preset_hash": preset.hash,
               "cache": str(path.relative_to(ROOT))}
    if path.exists():
        print(f"  commonroad_mb: per-state quantities from {path.relative_to(ROOT)}")
        return L.load_suite(path), context
    t0 = time.perf_counter()
    cmds = W.unique_commands(jobs)
    cached = sum((PLANT_CACHE / f"{P.run_key(c, W.PARAMETER_SET)}.npz").exists() for c in cmds)
    runs = P.run_many(cmds, W.PARAMETER_SET, PLANT_CACHE, workers)
    records, excluded = L.plant_records(jobs, runs)
    info = {"plant_wall_s": round(time.perf_counter() - t0, 1), "plant_runs": len(cmds),
            "plant_runs_from_cache": int(cached),
            "plant_cpu_s_when_computed": round(sum(r.cpu_time for r in runs), 1),
            "plant_simulated_s": round(sum(r.end_time for r in runs), 1),
            "excluded_invalid_runs": excluded, "benign_drives": drives,
            "steering_clipped_runs": sum(r.steering_clipped_fraction > 0 for r in runs),
            "max_steering_clipped_fraction": round(max(r.steering_clipped_fraction
                                                       for r in runs), 4),
            "max_steering_error_rad": round(max(r.max_steering_error for r in runs), 5)}
    suite = build_suite("commonroad_mb", records, info, preset.model, region_path, preset.hash,
                        workers)
    L.save_suite(suite, path)
    return suite, context


def score_suite(suite: L.Suite) -> dict:
    """Curves, the table at 1/3/10 per hour, the goals and the per-family view of a suite."""
    hours = suite.hours()
    curves, table = {}, {}
    for m in S.MONITORS:
        t0 = time.perf_counter()
        curves[m.name] = S.sweep(suite, m)
        table[m.name] = {f"at_{n:g}_per_hour": S.at_rate(curves[m.name], m.knob, n, hours)
                         for n in S.RATES_PER_HOUR}
        print(f"    {m.name}: {len(m.grid)} operating points in {time.perf_counter() - t0:.1f} s",
              flush=True)
    fam = {}
    for f in sorted(set(suite.family)):
        sel = np.array([x == f for x in suite.family])
        fam[f] = {"runs": int(sel.sum()), "losses_of_control": int((suite.loss_index[sel] >= 0)
                                                                   .sum()),
                  "ploughs": int((suite.plough_index[sel] >= 0).sum())}
    return {"hours_of_benign_driving": round(hours, 3), "runs": len(suite.family),
            "families": fam, "losses_of_control": int((suite.loss_index >= 0).sum()),
            "losses_in_benign_driving": int(((suite.loss_index >= 0) & suite.benign).sum()),
            "ploughs": int((suite.plough_index >= 0).sum()),
            "operating_points": table, "curves": curves}


GOAL_RATE = {"own_model": 1.0, "commonroad_mb": 3.0}


def goals(name: str, scored: dict) -> dict:
    """The issue's goal at the suite's rate: 0 missed losses, median lead >= 1.5 s and >= 1.5 x
    the better baseline's at the same rate."""
    key = f"at_{GOAL_RATE[name]:g}_per_hour"
    ops = scored["operating_points"]
    ours = ops["vehstab_predictive"][key]
    if not ours["reached"] and ours.get("best_measured_below"):
        # the curve stays below the rate: its best point there is what the car would get
        ours = {**ours, **{k: ours["best_measured_below"][k]
                           for k in ("median_lead_time_s", "missed_events")}}
    base = [ops[b][key]["median_lead_time_s"] for b in ("envelope", "stanford_envelope")]
    base = [b for b in base if b is not None]
    best = max(base) if base else None
    lead = ours["median_lead_time_s"]
    return {"rate_per_hour": GOAL_RATE[name], "vehstab_predictive_reached": ours["reached"],
            "note": "not reached: the curve never has that many false alarms; its best point "
                    "below the rate is taken" if not ours["reached"] else "",
            "missed_losses": ours["missed_events"], "median_lead_time_s": lead,
            "better_baseline_median_lead_time_s": best,
            "ratio_to_better_baseline": None if lead is None or not best else round(lead / best, 3),
            "zero_missed": ours["missed_events"] == 0,
            "lead_at_least_1_5_s": lead is not None and lead >= 1.5,
            "lead_at_least_1_5x_baseline": lead is not None and best is not None
                                           and lead >= 1.5 * best}


def plant_limit_comparison(params, region_path: Path, preset_hash: str) -> dict:
    """The identified region's critical steering angle (None where the region has no fold: an
    understeering car's limit is the a_y plateau) and the identified preset's limit a_y and the
    steering at it (vehstab limits' grip_limit) against the plant's empirical ones."""
    from vehstab_core.analysis.limits import grip_limit
    from vehstab_core.sim.manoeuvres import critical_steering_angle

    region = load_region(region_path, preset_hash)
    data = json.loads(PLANT_LIMITS.read_text())
    rows = []
    for r in data["limits"]:
        if r.get("side", "left") != "left" or r["limited_by"] != "grip":
            continue
        v, mu = r["speed_mps"], r["mu"]
        crit = float(critical_steering_angle(region, v, mu))
        g = grip_limit(params, v, mu)
        ay = float(g.max_lateral_acceleration)
        rows.append({"speed_mps": v, "mu": mu,
                     "plant_critical_steering_angle_rad": r["critical_steering_angle_rad"],
                     "region_critical_steering_angle_rad": L._num(crit),
                     "critical_angle_error_rad": L._num(crit - r["critical_steering_angle_rad"]),
                     "plant_limit_lateral_acceleration_mps2":
                         r["limit_lateral_acceleration_mps2"],
                     "identified_limit_lateral_acceleration_mps2": L._num(ay),
                     "limit_lateral_acceleration_error_mps2":
                         L._num(ay - r["limit_lateral_acceleration_mps2"]),
                     "plant_steering_at_max_lateral_acceleration_rad":
                         r["steering_at_max_lateral_acceleration_rad"],
                     "identified_limit_kind": g.kind.value,
                     "identified_steering_at_limit_rad": L._num(float(g.steering_angle))})
    return {"source": str(PLANT_LIMITS.relative_to(ROOT)), "rows": rows}


def monitor_definitions(own_params) -> dict:
    from vehstab_core.sim.stanford_envelope import StanfordEnvelopeOptions

    st = StanfordEnvelopeOptions.from_params(own_params)
    return {m.name: {"knob": m.knob, "grid": list(m.grid), "description": m.description}
            for m in S.MONITORS} | {"stanford_envelope_own_model_rear_peak_slip_rad":
                                    round(st.rear_peak_slip_angle, 5)}


def definitions() -> dict:
    return {
        "loss_of_control": f"|beta| > {E.LOSS_OF_CONTROL_SIDESLIP_ANGLE} rad of the true "
                           "trajectory (own model: simulated noise-free; plant: its own state)",
        "plough": "own model: sim/evaluation.terminal_understeer_time (front axle saturated and "
                  "|r| < 0.5 |V_x delta / L| for 0.5 s, >= 5 s before any loss); plant: "
                  "path_curvature_deficit_time (front slip past the plant tyre's peak and path "
                  "curvature a_y / V^2 below half tan(delta) / L for 0.5 s), both stated before "
                  "scoring in the code",
        "warning_hysteresis_s": E.WARNING_HOLD_TIME,
        "lead_time": "event time minus the onset of the warning episode in progress at it",
        "missed": "no warning episode in progress at the event (late warnings are misses)",
        "standing_warning": "the episode in progress began before the manoeuvre's critical input "
                            "(1 s; the drop at 8 s): detected, left out of the medians",
        "false_alarm": f"an episode starting in benign driving more than {E.FALSE_ALARM_GUARD} s "
                       f"before any loss of control, counted once per started "
                       f"{E.FALSE_ALARM_REARM} s of its length",
        "rate_interval": "exact Poisson (Garwood) 95 % interval, scipy.stats.chi2; at an "
                         "interpolated rate the count rate x hours (real degrees of freedom)",
        "at_N_per_hour": "median lead interpolated linearly in the rate between the measured "
                         "point with the longest lead at or below N and the lowest-rate point at "
                         "or above N; missed events of the point at or below N; not reached "
                         "(None) when no measured point lies on one side",
    }


def _public_context(ctx: dict) -> dict:
    return {k: v for k, v in ctx.items() if k not in ("params", "region_path", "preset_hash")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--suite", choices=(*SUITES, "both"), default="both")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: a few drives and manoeuvres (numbers not comparable; "
                         "writes to out/early_warning/ unless --out is given)")
    ap.add_argument("--no-docs", action="store_true", help="do not write docs/ (figure, tables)")
    ap.add_argument("--out", type=Path, default=None, help=f"JSON output (default {RESULTS})")
    ap.add_argument("--combine", type=Path, nargs="+", default=None, metavar="JSON",
                    help="no run: combine the JSON of single-suite runs of one revision (run "
                         "side by side, one process per suite) into --out and the docs")
    args = ap.parse_args(argv)
    if args.combine:
        return combine(args.combine, args.out or RESULTS, not args.no_docs)
    out_path = args.out or (CACHE / "early_warning_quick.json" if args.quick else RESULTS)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    load0 = load_average()
    names = ORDER if args.suite == "both" else (args.suite,)
    result = {"generated": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
              "revision": git_revision(), "uncommitted_files": uncommitted_files(),
              "quick": bool(args.quick), "definitions": definitions()}
    own_params = load_preset(PRESET).model
    result["monitors"] = monitor_definitions(own_params)
    stages = {}
    for name in names:
        t0 = time.perf_counter()
        print(f"{name}: building the per-state quantities", flush=True)
        suite, ctx = (own_model_suite if name == "own_model" else plant_suite)(args.workers,
                                                                               args.quick)
        stages[f"{name}_quantities"] = round(time.perf_counter() - t0, 1)
        t0 = time.perf_counter()
        print(f"{name}: {suite.samples} states, {suite.hours():.2f} h of benign driving; sweeps",
              flush=True)
        scored = score_suite(suite)
        scored["goal"] = goals(name, scored)
        scored["suite"] = {**_public_context(ctx), **suite.info}
        if name == "commonroad_mb":
            scored["limits_identified_vs_plant"] = plant_limit_comparison(
                ctx["params"], ctx["region_path"], ctx["preset_hash"])
        stages[f"{name}_scoring"] = round(time.perf_counter() - t0, 1)
        result[name] = scored
        print_table(name, scored)
        del suite
        write_result(result, out_path, wall0, cpu0, load0, stages, args.workers)
    if not args.no_docs:
        import _early_warning_doc as D

        img, doc = (CACHE / "img", CACHE / "early_warning.md") if args.quick else (IMG, DOC)
        D.write_outputs(result, img, doc)
    return 0


def combine(paths: list[Path], out_path: Path, docs: bool) -> int:
    """One result from single-suite results (committed, not quick) whose revisions agree in
    every file that decides a result (the core, the bench's suites, monitors and scoring)."""
    parts = [json.loads(p.read_text()) for p in paths]
    revs = sorted({p["revision"] for p in parts})
    if any(p["quick"] for p in parts) or any(p["uncommitted_files"] for p in parts):
        raise SystemExit("--combine needs committed, non-quick runs")
    decisive = ["src/vehstab_core/vehstab_core", "bench/_early_warning_lib.py",
                "bench/_early_warning_score.py", "bench/_early_warning_plant.py",
                "bench/plant_log.py"]
    for a in revs[1:]:
        if subprocess.run(["git", "-C", str(ROOT), "diff", "--quiet", revs[0], a, "--",
                           *decisive]).returncode != 0:
            raise SystemExit(f"--combine: {revs[0][:10]} and {a[:10]} differ in {decisive}")
    result = {k: v for k, v in parts[0].items() if k not in SUITES}
    result["generated"] = dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")
    result["combined_from"] = [{"file": str(p), "revision": q["revision"]}
                               for p, q in zip(paths, parts)]
    result["revision"] = git_revision()
    result["runtime"] = {"runs_side_by_side": [p["runtime"] for p in parts],
                         "wall_s": max(p["runtime"]["wall_s"] for p in parts)}
    for p in parts:
        for name in SUITES:
            if name in p:
                result[name] = p[name]
    out_path.write_text(json.dumps(result, indent=1, allow_nan=False) + "\n")
    print(f"wrote {out_path}")
    if docs:
        import _early_warning_doc as D

        D.write_outputs(result, IMG, DOC)
    return 0


def write_result(result: dict, out_path: Path, wall0: float, cpu0: float, load0, stages: dict,
                 workers: int) -> None:
    """The JSON with the runtime so far (written after each suite)."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    result["runtime"] = {"wall_s": round(time.perf_counter() - wall0, 1),
                         "cpu_s_including_workers": round(time.process_time() - cpu0
                                                          + children.ru_utime
                                                          + children.ru_stime, 1),
                         "workers": workers, "stages_wall_s": stages,
                         "machine": machine_info(),
                         "load_average_start_end": [load0, load_average()]}
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(result, indent=1, allow_nan=False) + "\n")
    print(f"wrote {out_path} ({result['runtime']['wall_s']:.0f} s wall)", flush=True)


def uncommitted_files() -> list[str]:
    """Core and bench files that differ from the revision (the results depend on them)."""
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--",
                              "src/vehstab_core/vehstab_core", "bench"], capture_output=True,
                             text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return ["(git status failed)"]
    return sorted(line[3:] for line in out.splitlines() if line.strip())


def print_table(name: str, scored: dict) -> None:
    print(f"  {name}: {scored['hours_of_benign_driving']:.2f} h benign, "
          f"{scored['losses_of_control']} losses of control, {scored['ploughs']} ploughs")
    for m, ops in scored["operating_points"].items():
        cells = []
        for key, op in ops.items():
            if not op["reached"]:
                cells.append(f"{key}: not reached")
            else:
                cells.append(f"{key}: lead {op['median_lead_time_s']} s, missed "
                             f"{op['missed_events']}/{op['events']}")
        print(f"    {m:20s} " + "; ".join(cells))
    print(f"    goal: {scored['goal']}")


if __name__ == "__main__":
    sys.exit(main())
