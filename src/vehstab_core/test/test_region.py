"""The region file and the assessment API: brute-force margins, refusal of bad files, levels."""

from __future__ import annotations

import math
import os
import struct
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from brute_force import critical_speeds, critical_steering_angles
from region_fixtures import REPO, region_for
from vehstab_core.region.assess import AssessOptions, Level, StabilityMonitor, assess
from vehstab_core.analysis.equilibria import find_equilibria
from vehstab_core.errors import RegionError
from vehstab_core.model.params import load_preset
from vehstab_core.precompute.region import precompute_region
from vehstab_core.region.table import RegionGrid, load_region, region_from_computation
from vehstab_core.region.file import MAGIC, read_region_file, write_region_file


@pytest.fixture(scope="module")
def region(tmp_path_factory):
    return region_for("vehicle", tmp_path_factory.mktemp("regions"), basins=False)


QUICK = RegionGrid(rows=21, columns=11, basin_steering_step=0.05, basin_speeds=4, band_speeds=6)


@pytest.fixture(scope="module")
def quick_file(tmp_path_factory, default_params):
    res = precompute_region(default_params, QUICK, workers=1)
    path = tmp_path_factory.mktemp("quick") / "q.vsr"
    region_from_computation(res, "vehicle").save(path)
    return path, res


# ------------------------------------------------------------------ file format


def test_precompute_is_deterministic(quick_file, default_params, tmp_path):
    path, _ = quick_file
    res = precompute_region(default_params, QUICK, workers=2)
    other = tmp_path / "again.vsr"
    region_from_computation(res, "vehicle").save(other)
    assert other.read_bytes() == path.read_bytes()


def test_mismatched_hash_is_refused(quick_file, config_dir):
    path, _ = quick_file
    printed = load_preset(config_dir / "paper_as_printed.yaml")
    with pytest.raises(RegionError, match="other model parameters"):
        load_region(path, printed.hash)
    assert load_region(path, load_preset(config_dir / "vehicle.yaml").hash).hash


@pytest.mark.parametrize("damage", ["truncate_payload", "truncate_header", "flip_payload",
                                    "bad_magic", "empty", "json_garbage"])
def test_damaged_files_are_refused(quick_file, tmp_path, damage):
    path, _ = quick_file
    blob = bytearray(path.read_bytes())
    if damage == "truncate_payload":
        blob = blob[:-100]
    elif damage == "truncate_header":
        blob = blob[:40]
    elif damage == "flip_payload":
        blob[-50] ^= 0xFF
    elif damage == "bad_magic":
        blob[0:4] = b"XXXX"
    elif damage == "empty":
        blob = bytearray()
    elif damage == "json_garbage":
        (n,) = struct.unpack_from("<I", blob, len(MAGIC))
        blob[len(MAGIC) + 4:len(MAGIC) + 4 + 5] = b"\xff\xfe{[x"
    bad = tmp_path / "bad.vsr"
    bad.write_bytes(bytes(blob))
    with pytest.raises(RegionError):
        load_region(bad)


def test_unknown_version_is_refused(tmp_path):
    path = tmp_path / "v.vsr"
    write_region_file(path, {"model_hash": "x"}, {"a": np.zeros(3)})
    blob = bytearray(path.read_bytes())
    text = blob.replace(b'"format_version":1', b'"format_version":9')
    path.write_bytes(bytes(text))
    with pytest.raises(RegionError, match="unsupported region format version 9"):
        read_region_file(path)


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(RegionError, match="cannot read"):
        load_region(tmp_path / "nope.vsr")


def test_cli_refuses_bad_files_without_traceback(quick_file, tmp_path):
    path, _ = quick_file
    bad = tmp_path / "cut.vsr"
    bad.write_bytes(path.read_bytes()[:-10])
    for args in (["--region", str(bad)], ["--region", str(path), "--config",
                                          str(REPO / "config" / "paper_as_printed.yaml")]):
        out = subprocess.run([sys.executable, "-m", "vehstab_core.cli", "assess", *args,
                              "--steering-angle", "0", "--speed", "20", "--sideslip-angle", "0",
                              "--yaw-rate", "0"], capture_output=True, text=True)
        assert out.returncode == 2
        assert "Traceback" not in out.stderr and "error:" in out.stderr


# ------------------------------------------------------------------ margins vs brute force


def _sample_inputs(region, n, rng):
    """Off-grid (delta, V_x, mu), half of them within 3 mrad of a bounding curve."""
    out = []
    pieces = region.vpieces
    while len(out) < n:
        mu = float(rng.uniform(0.1, 1.0))
        v = float(rng.uniform(5.0, 50.0))
        v_eff = v * math.sqrt(0.3 / mu)
        if not 2.6 <= v_eff <= 89.0:
            continue
        if len(out) % 2 == 0:
            d = float(rng.uniform(-0.3, 0.3))
        else:
            near = [pieces.at(i, v_eff) for i in range(len(pieces.param))]
            near = [x for x in near if x is not None]
            if not near:
                continue
            d = float(near[rng.integers(len(near))] + rng.uniform(-3e-3, 3e-3))
            if abs(d) > 0.299:
                continue
        out.append((d, v, mu))
    return out


BRUTE_FORCE_INPUTS = int(os.environ.get("VEHSTAB_BRUTE_FORCE_INPUTS", "150"))
"""Inputs of the brute-force comparison: 150 in ``make test`` (the reference scans densely,
about 0.1-0.25 s per input); ``VEHSTAB_BRUTE_FORCE_INPUTS=1000`` for the full check."""


@pytest.mark.slow
def test_margins_agree_with_brute_force(region, default_params):
    """Seeded random inputs with a stable equilibrium (BRUTE_FORCE_INPUTS of them): angles
    within 1e-4 rad, speeds 0.05 m/s."""
    rng = np.random.default_rng(20261212)
    ref = default_params.with_mu(default_params.road.mu_ref)
    checked, worst_d, worst_v = 0, 0.0, 0.0
    for d, v, mu in _sample_inputs(region, int(1.7 * BRUTE_FORCE_INPUTS) + 10, rng):
        if checked >= BRUTE_FORCE_INPUTS:
            break
        a = assess(region, d, v, 0.0, 0.0, mu)
        root = math.sqrt(mu / 0.3)
        v_eff = v / root
        stable = find_equilibria(default_params, d, v, mu).stable
        if not stable:
            assert a.level is Level.UNSTABLE and a.steering_margin < 0
            assert math.isnan(a.equilibrium_sideslip_angle)
            continue
        if len(stable) > 1:  # the reference tracks one equilibrium
            continue
        assert math.isfinite(a.equilibrium_sideslip_angle)
        # 1e-7: next to a fold the root is a near-double one (conditioning ~ sqrt(eps)).
        assert a.equilibrium_sideslip_angle == pytest.approx(stable[0].sideslip_angle, abs=1e-7)
        assert a.equilibrium_yaw_rate == pytest.approx(stable[0].yaw_rate, abs=1e-7)
        right, left = critical_steering_angles(ref, d, v_eff)
        lower, upper = critical_speeds(ref, abs(d), v_eff)
        for ours, truth in ((a.critical_steering_angle_right, right),
                            (a.critical_steering_angle_left, left)):
            if math.isinf(truth):
                assert ours == truth
            else:
                worst_d = max(worst_d, abs(ours - truth))
        for ours, truth in ((a.critical_speed_lower, lower * root),
                            (a.critical_speed_upper, upper * root)):
            if math.isinf(truth):
                assert ours == truth
            else:
                worst_v = max(worst_v, abs(ours - truth))
        assert a.steering_margin == pytest.approx(min(d - a.critical_steering_angle_right,
                                                      a.critical_steering_angle_left - d))
        checked += 1
    assert checked >= BRUTE_FORCE_INPUTS
    assert worst_d <= 1e-4, worst_d
    assert worst_v <= 0.05, worst_v


def test_boundary_types_at_20_mps(region):
    a = assess(region, 0.02, 20.0, 0.0, 0.0)
    assert a.boundary_type_left == 1 and a.boundary_type_right == 1  # saddle-node both sides
    assert a.critical_steering_angle_left == pytest.approx(0.03057, abs=1e-4)
    assert a.critical_steering_angle_right == pytest.approx(-0.03057, abs=1e-4)
    b = assess(region, 0.15, 20.0, 0.0, 0.0)
    assert b.boundary_type_right == 2 and b.critical_steering_angle_right == pytest.approx(
        0.12053, abs=1e-4)
    assert b.boundary_type_left == 0 and b.critical_steering_angle_left == math.inf
    c = assess(region, 0.07, 20.0, 0.0, 0.0)
    assert c.level is Level.UNSTABLE and c.steering_margin < 0
    assert c.critical_steering_angle_right == pytest.approx(0.03057, abs=1e-4)
    assert c.critical_steering_angle_left == pytest.approx(0.12053, abs=1e-4)
    assert c.steering_margin == pytest.approx(-(0.07 - 0.03057), abs=1e-4)


def test_friction_scaling_of_the_margins(region):
    a = assess(region, 0.02, 20.0, 0.0, 0.0, 0.3)
    b = assess(region, 0.02, 20.0 * math.sqrt(2.0), 0.0, 0.0, 0.6)
    assert a.critical_steering_angle_left == pytest.approx(b.critical_steering_angle_left, abs=1e-12)
    assert b.critical_speed_upper == pytest.approx(a.critical_speed_upper * math.sqrt(2.0), rel=1e-12)


# ------------------------------------------------------------------ bad input, levels


@pytest.mark.parametrize("args, fragment", [
    ((math.nan, 20.0, 0.0, 0.0), "steering_angle is not finite"),
    ((0.0, math.inf, 0.0, 0.0), "longitudinal_speed is not finite"),
    ((0.0, 20.0, math.nan, 0.0), "sideslip_angle"),
    ((0.0, 20.0, 0.0, -math.inf), "yaw_rate"),
    ((0.0, 0.0, 0.0, 0.0), "must be > 0"),
    ((0.0, -3.0, 0.0, 0.0), "must be > 0"),
    ((3.5, 20.0, 0.0, 0.0), "beyond"),
])
def test_invalid_inputs(region, args, fragment):
    a = assess(region, *args)
    assert a.level is Level.INVALID and fragment in a.reason


def test_invalid_friction_and_sigma(region):
    assert assess(region, 0.0, 20.0, 0.0, 0.0, mu=-0.1).level is Level.INVALID
    assert assess(region, 0.0, 20.0, 0.0, 0.0, mu=math.inf).level is Level.INVALID
    assert assess(region, 0.0, 20.0, 0.0, 0.0, sideslip_angle_stddev=-1).level is Level.INVALID
    assert assess(region, 0.0, 20.0, 0.0, 0.0, mu="wet").level is Level.INVALID


def test_not_applicable_outside_the_table(region):
    a = assess(region, 0.0, 1.0, 0.0, 0.0)
    assert a.level is Level.NOT_APPLICABLE and "below" in a.reason
    assert assess(region, 0.35, 20.0, 0.0, 0.0).level is Level.NOT_APPLICABLE
    assert assess(region, 0.0, 60.0, 0.0, 0.0, mu=0.1).level is Level.NOT_APPLICABLE


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True),
       st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True),
       st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)))
def test_assess_never_raises(region, d, v, b, r, mu):
    a = assess(region, d, v, b, r, mu)
    assert isinstance(a.level, Level)
    if not all(math.isfinite(x) for x in (d, v, b, r)) or v <= 0:
        assert a.level is Level.INVALID


def test_unknown_mu_is_the_worst_case(region):
    unknown = assess(region, 0.025, 20.0, 0.0, 0.07, mu=math.nan)
    levels = [assess(region, 0.025, 20.0, 0.0, 0.07, mu=m).level
              for m in np.geomspace(0.1, 1.0, 25)]
    worst = max(levels, key=lambda lv: (lv is Level.UNSTABLE, lv is Level.SUBCRITICAL,
                                        lv is Level.LOW_MARGIN))
    assert unknown.level == worst or unknown.level is Level.UNSTABLE
    margins = [assess(region, 0.025, 20.0, 0.0, 0.07, mu=m).steering_margin
               for m in np.geomspace(0.1, 1.0, 10)]
    assert unknown.steering_margin <= min(margins) + 1e-12
    assert "mu unknown" in unknown.reason


# ------------------------------------------------------------------ stateful wrapper


def test_hysteresis_invalid_bypass_and_stale(region):
    opts = AssessOptions()
    mon = StabilityMonitor(region, opts, hold_time=0.3, stale_timeout=0.5)
    good = (0.0, 20.0, 0.0, 0.0)
    low = (0.028, 20.0, 0.0, 0.0)
    lv = lambda a: a.level
    first = mon.update(0.0, 0.0, *low)
    assert first.level in (Level.LOW_MARGIN, Level.UNSTABLE)
    held = first.level
    # A better level is held back until it has persisted for hold_time of message time.
    assert mon.update(0.1, 0.1, *good).level is held
    assert mon.update(0.3, 0.3, *good).level is held
    assert mon.update(0.45, 0.45, *good).level is not held
    # INVALID at once, and the next good message is assessed afresh.
    mon.update(0.5, 0.5, *low)
    assert mon.update(0.51, 0.51, math.nan, 20.0, 0.0, 0.0).level is Level.INVALID
    assert lv(mon.update(0.52, 0.52, *good)) is assess(region, *good).level
    # STALE once after the timeout (steady clock), not a flood.
    assert mon.check_stale(0.9) is None
    stale = mon.check_stale(1.1)
    assert stale is not None and stale.level is Level.STALE
    assert mon.check_stale(1.5) is None and mon.check_stale(5.0) is None
    mon.update(5.1, 5.1, *good)
    assert mon.check_stale(5.2) is None
    assert mon.check_stale(6.0).level is Level.STALE


def test_resume_keeps_the_hysteresis_and_restarts_the_stale_watch(region):
    mon = StabilityMonitor(region, AssessOptions(), hold_time=0.3, stale_timeout=0.5)
    good = (0.0, 20.0, 0.0, 0.0)
    low = (0.028, 20.0, 0.0, 0.0)
    held = mon.update(0.0, 0.0, *low).level
    assert held is not assess(region, *good).level
    mon.resume(100.0)  # paused from 0.0 to 100.0 s of steady time: no STALE for the pause
    assert mon.check_stale(100.4) is None
    assert mon.update(0.1, 100.45, *good).level is held  # hysteresis state kept
    assert mon.check_stale(100.9) is None and mon.check_stale(101.0).level is Level.STALE


def test_unstable_delay_reports_unstable_only_once_it_held(region):
    beyond = (0.035, 20.0, 0.0, 0.0)  # past the fold at 20 m/s (0.0306 rad): no equilibrium
    good = (0.0, 20.0, 0.0, 0.0)
    assert assess(region, *beyond).level is Level.UNSTABLE
    mon = StabilityMonitor(region, AssessOptions(), hold_time=0.3, unstable_delay=0.1)
    # a brief excursion (0.05 s) is never reported UNSTABLE
    levels = [mon.update(t, t, *beyond).level for t in (0.0, 0.02, 0.04)]
    assert levels == [Level.LOW_MARGIN] * 3
    assert "reported after 0.1 s" in mon.update(0.05, 0.05, *beyond).reason
    mon.update(0.06, 0.06, *good)  # the excursion ends: the delay starts again
    # a sustained one is UNSTABLE from 0.1 s after it began
    out = {t: mon.update(t, t, *beyond).level for t in (1.0, 1.05, 1.09, 1.1, 1.2)}
    assert [out[t] for t in (1.0, 1.05, 1.09)] == [Level.LOW_MARGIN] * 3
    assert out[1.1] is Level.UNSTABLE and out[1.2] is Level.UNSTABLE
    # without a delay UNSTABLE is at once
    now = StabilityMonitor(region, AssessOptions())
    assert now.update(0.0, 0.0, *beyond).level is Level.UNSTABLE


def test_cli_precompute_and_batch_assess(tmp_path):
    import csv
    import json

    out = tmp_path / "r.vsr"
    run = subprocess.run([sys.executable, "-m", "vehstab_core.cli", "precompute", "--config",
                          str(REPO / "config" / "vehicle.yaml"), "--out", str(out), "--quick",
                          "--no-basins", "--json"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    info = json.loads(run.stdout)
    assert info["bytes"] == out.stat().st_size and info["preset"] == "vehicle"
    states = tmp_path / "states.csv"
    with open(states, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["steering_angle", "longitudinal_speed", "sideslip_angle", "yaw_rate", "mu"])
        w.writerow([0.0, 20.0, 0.0, 0.0, ""])
        w.writerow([0.07, 20.0, 0.0, 0.0, 0.3])
        w.writerow(["nan", 20.0, 0.0, 0.0, ""])
        w.writerow([0.0, 1.0, 0.0, 0.0, 0.3])
    run = subprocess.run([sys.executable, "-m", "vehstab_core.cli", "assess", "--region",
                          str(out), "--input", str(states), "--json"], capture_output=True,
                         text=True)
    assert run.returncode == 0, run.stderr
    rows = json.loads(run.stdout)
    assert [r["level_name"] for r in rows] == ["STABLE", "UNSTABLE", "INVALID", "NOT_APPLICABLE"]
    for key in ("critical_steering_angle_left", "speed_margin", "in_basin", "basin_distance",
                "eigenvalues_real", "front_utilisation", "boundary_type_upper"):
        assert key in rows[0]
    # The CLI's JSON convention: +inf "Infinity" (no boundary in the table), NaN null.
    upper = rows[0]["critical_speed_upper"]
    assert upper == "Infinity" and float(upper) == math.inf
    assert rows[2]["steering_margin"] is None
    # Without --json the same rows are a text table, one line per state (--json means the same
    # for every command).
    run = subprocess.run([sys.executable, "-m", "vehstab_core.cli", "assess", "--region",
                          str(out), "--input", str(states)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert len(lines) == 5 and "level" in lines[0]
    assert [ln.split()[5] for ln in lines[1:]] == ["STABLE", "UNSTABLE", "INVALID",
                                                   "NOT_APPLICABLE"]
    bad = tmp_path / "bad.csv"
    bad.write_text("steering_angle,speed\n0,1\n")
    run = subprocess.run([sys.executable, "-m", "vehstab_core.cli", "assess", "--region",
                          str(out), "--input", str(bad)], capture_output=True, text=True)
    assert run.returncode == 2 and "columns" in run.stderr and "Traceback" not in run.stderr


def test_region_basins_are_conservative(tmp_path_factory, default_params):
    """States the region calls inside the basin converge under forward simulation."""
    from vehstab_core.phaseplane.trajectories import Fate, IntegrationOptions, integrate_states

    region = region_for("vehicle", tmp_path_factory.mktemp("full"), basins=True)
    assert region.has_basins
    rng = np.random.default_rng(9)
    # (delta, V_x, mu, half-widths of the sampling box around the equilibrium in beta and r)
    cases = [(0.0, 20.0, 0.3, 0.3, 0.8), (0.02, 15.0, 0.3, 0.3, 0.8), (-0.01, 30.0, 0.3, 0.3, 0.8),
             (0.027, 20.0, 0.3, 0.05, 0.08), (0.124, 20.0, 0.3, 0.04, 0.03),
             (0.2, 20.0, 0.9, 0.3, 0.8), (-0.15, 33.0, 0.6, 0.2, 0.3)]
    for d, v, mu, hb, hr in cases:
        eq = find_equilibria(default_params, d, v, mu).stable[0]
        states = np.column_stack([eq.sideslip_angle + rng.uniform(-hb, hb, 600),
                                  eq.yaw_rate + rng.uniform(-hr, hr, 600)])
        inside = np.array([assess(region, d, v, b, r, mu).in_basin for b, r in states])
        assert inside.any() and (~inside).any(), (d, v, mu)
        # Near the Hopf point the focus attracts slowly (Re lambda ~ -0.07 1/s): integrate long.
        traj = integrate_states(default_params, states[inside], d, v, mu,
                                options=IntegrationOptions(t_max=400.0))
        assert np.all(traj.fate == Fate.CONVERGED)
        assert all(traj.equilibria[i].kind.stable for i in traj.equilibrium_index)


NEAR_FOLD = [(0.3, 20.0, 0.85), (0.3, 30.0, 0.95), (0.3, 40.0, 0.93), (0.3, 40.0, 0.98),
             (0.6, 40.0, 0.95), (0.6, 15.0, 0.97), (0.3, 10.0, 0.99)]


@pytest.fixture(scope="module")
def full_region(tmp_path_factory):
    region = region_for("vehicle", tmp_path_factory.mktemp("full"), basins=True)
    assert region.has_basins
    return region


@pytest.mark.parametrize("mu, v, fraction", NEAR_FOLD)
def test_a_car_at_its_equilibrium_is_in_its_basin_up_to_the_fold(full_region, default_params,
                                                                  mu, v, fraction):
    """Ground truth: a stable equilibrium attracts its own neighbourhood, however close the fold.

    (The earlier four-node rule called it UNSTABLE from 85-95 % of the critical angle on.)"""
    from vehstab_core.sim.manoeuvres import critical_steering_angle

    d = fraction * critical_steering_angle(full_region, v, mu)
    eq = find_equilibria(default_params, d, v, mu).stable[0]
    a = assess(full_region, d, v, eq.sideslip_angle, eq.yaw_rate, mu)
    assert a.in_basin and a.level in (Level.STABLE, Level.LOW_MARGIN), a
    assert a.basin_distance > 0 and math.isclose(a.basin_distance, a.basin_depth, rel_tol=1e-6)
    # the steering margin is relative: beyond 90 % of the critical angle it is LOW_MARGIN
    assert (a.level == Level.LOW_MARGIN) == (fraction >= 0.9 or a.basin_distance < 0.5 *
                                             a.basin_depth or a.speed_margin < 1.0), a


@pytest.mark.parametrize("mu, v, fraction", NEAR_FOLD)
def test_near_fold_basins_are_conservative(full_region, default_params, mu, v, fraction):
    """Near a fold, states the region calls inside its (small) basin converge in simulation."""
    from vehstab_core.sim.manoeuvres import critical_steering_angle
    from vehstab_core.phaseplane.trajectories import Fate, IntegrationOptions, integrate_states

    d = fraction * critical_steering_angle(full_region, v, mu)
    eq = find_equilibria(default_params, d, v, mu).stable[0]
    rng = np.random.default_rng(11)
    # a box a few basin depths wide in the scaled state (beta, L r / V_x)
    depth = assess(full_region, d, v, eq.sideslip_angle, eq.yaw_rate, mu).basin_depth
    h = 6.0 * max(depth, 0.002)
    L = default_params.vehicle.wheelbase
    states = np.column_stack([eq.sideslip_angle + rng.uniform(-h, h, 400),
                              eq.yaw_rate + rng.uniform(-h, h, 400) * v / L])
    inside = np.array([assess(full_region, d, v, b, r, mu).in_basin for b, r in states])
    assert inside.any() and (~inside).any(), (mu, v, fraction, depth)
    traj = integrate_states(default_params, states[inside], d, v, mu,
                            options=IntegrationOptions(t_max=400.0))
    assert np.all(traj.fate == Fate.CONVERGED)
    assert all(traj.equilibria[i].kind.stable for i in traj.equilibrium_index)


def test_the_preset_region_range_sets_the_table(default_params):
    """model.region: another steering and speed range gives a table that fits it (issue 12)."""
    from dataclasses import replace

    from vehstab_core.model.params import RegionRange, model_hash

    model = replace(default_params, region=RegionRange(steering_angle_max=0.2, speed_min=5.0,
                                                       speed_max=40.0, rows=9, columns=5))
    grid = RegionGrid.for_model(model, basins=False)
    assert (grid.max_steering_angle, grid.speed_min, grid.speed_max, grid.rows,
            grid.columns) == (0.2, 5.0, 40.0, 9, 5)
    assert RegionGrid.for_model(model, quick=True).max_steering_angle == 0.2
    fast = replace(grid, band_speeds=4)  # the band's cycle ends dominate a grid this small
    region = region_from_computation(precompute_region(model, fast, workers=1), "small")
    assert region.grid == fast and region.hash == model_hash(model) != model_hash(default_params)
    assert assess(region, 0.25, 20.0, 0.0, 0.0).level is Level.NOT_APPLICABLE
    a = assess(region, 0.0, 20.0, 0.0, 0.0)
    assert a.level is Level.STABLE
    assert a.critical_steering_angle_left == pytest.approx(0.0306, abs=2e-4)


def test_progress_is_lines_off_a_terminal_and_a_bar_on_one():
    import io

    from vehstab_core.cli.progress import terminal_progress

    log = io.StringIO()
    say = terminal_progress(stream=log)
    for k in range(101):
        say(k / 100, "region: basins")
    lines = log.getvalue().splitlines()
    assert len(lines) == 11 and "\r" not in log.getvalue()
    assert lines[0].startswith("vehstab: [  0 %] region: basins") and "[100 %]" in lines[-1]

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty = Tty()
    bar = terminal_progress(stream=tty, min_interval=0.0)
    bar(0.5, "x")
    bar(1.0, "x")
    assert tty.getvalue().count("\r") == 2 and tty.getvalue().endswith("\n")
    assert terminal_progress(enabled=False) is None
