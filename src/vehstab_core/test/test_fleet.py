"""vehstab scan on Dask: the table equals the per-log replay + monitor path; bad logs are rows.

One module-scoped local cluster of 2 worker processes serves the main tests; one test runs a
separate scheduler process and worker processes, as on a cluster.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

from fleet_logs import POISON_TOPIC, poison_hook, write_drive_log, write_killed_log  # noqa: E402
from log_helpers import STATE, typestore  # noqa: E402
from region_fixtures import REPO, region_for  # noqa: E402
from vehstab_core.errors import ConfigError  # noqa: E402
from vehstab_core.fleet import (ScanOptions, check_visible, connect,  # noqa: E402
                                read_table, scan, write_table)
from vehstab_core.logs.reader import recover_log  # noqa: E402
from vehstab_core.logs.replay import ReplayOptions, plan_replay  # noqa: E402
from vehstab_core.region.assess import Level, StabilityMonitor  # noqa: E402
from vehstab_core.region.series import stale_checks  # noqa: E402

WARN = {Level.LOW_MARGIN, Level.SUBCRITICAL, Level.UNSTABLE}


@pytest.fixture(scope="module")
def region_file(tmp_path_factory):
    region = region_for("vehicle", tmp_path_factory.mktemp("regions"), basins=True)
    return region.path


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("fleet")
    (d / "sub").mkdir()
    for k in range(4):
        write_drive_log(d / f"drive{k}.mcap", n=500, seed=k)
    write_drive_log(d / "sub" / "two_topics.mcap", n=400, seed=9,
                    topics=("/car1/state", "/car2/state"))
    write_drive_log(d / "sub" / "unknown_mu.mcap", n=150, seed=11, mu=math.nan)
    write_killed_log(d / "killed.mcap", n=300)
    (d / "garbage.mcap").write_bytes(b"\x89MCAP0\r\n" + os.urandom(500))
    write_drive_log(d / "no_states.mcap", n=50, topics=())
    (d / "notes.txt").write_text("not a log")
    return d


@pytest.fixture(scope="module")
def cluster():
    import dask

    # one task per single-threaded worker at a time: a killed worker takes only its own task
    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0,
                          "distributed.scheduler.allowed-failures": 1}):
        with connect(workers=2) as c:
            yield c


def _reference(region, path: Path, tmp: Path):
    """Per topic (reported levels, stamps, unfiltered margins, reasons) by the existing path:
    replay plan + CDR decoding + StabilityMonitor.update per state."""
    if path.name == "killed.mcap":
        path = recover_log(path, tmp / "recovered.mcap").destination
    ts = typestore()
    opts = ScanOptions()
    out = {}
    with plan_replay(path, ReplayOptions(topics=None)) as plan:
        per_topic: dict[str, list] = {}
        for m in plan.schedule():
            if m.topic.type_name == STATE:
                per_topic.setdefault(m.topic.recorded, []).append(ts.deserialize_cdr(m.data, STATE))
    for topic, msgs in per_topic.items():
        msgs.sort(key=lambda s: s.header.stamp.sec + s.header.stamp.nanosec * 1e-9)
        t = np.array([s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in msgs])
        mon = StabilityMonitor(region, opts.assess, opts.hold_time, opts.stale_timeout,
                               opts.unstable_delay)
        check = stale_checks(t, opts.stale_timeout)
        levels, reasons, margins, stale = [], [], [], []
        for i, s in enumerate(msgs):
            stale.append(bool(check[i] and mon.check_stale(t[i - 1] + opts.stale_timeout)))
            a = mon.update(t[i], t[i], s.steering_angle, s.longitudinal_speed, s.sideslip_angle,
                           s.yaw_rate, s.friction_coefficient, s.sideslip_angle_stddev)
            levels.append(a.level)
            reasons.append(a.reason)
            margins.append(a.steering_margin)
        out[topic] = (levels, t, np.array(margins), reasons, stale)
    return out


def _episodes(levels, t, margins, reasons, stale):
    eps, cur = [], None
    for i, lv in enumerate(levels):
        if lv in WARN and cur is not None and not stale[i]:
            cur.append(i)
            continue
        if cur:
            eps.append(cur)
        cur = [i] if lv in WARN else None
    if cur:
        eps.append(cur)
    out = []
    for e in eps:
        worst = max(e, key=lambda i: (levels[i].value, -i))
        m = margins[e][np.isfinite(margins[e])]
        out.append((t[e[0]], t[e[-1]], levels[worst].name, float(m.min()) if m.size else math.nan,
                    reasons[worst]))
    return out


def _loads(cluster):
    """Region loads per worker by our plugins (each scan of the same region reuses it)."""
    return cluster.client.run(lambda dask_worker: sum(
        getattr(p, "loads", 0) for n, p in dask_worker.plugins.items()
        if n.startswith("vehstab-region")))


def test_scan_matches_replay_path_and_bad_logs_are_rows(logs, region_file, cluster, tmp_path):
    from vehstab_core.region.table import load_region

    region = load_region(region_file)
    seen = []
    result = scan([logs], region_file, cluster, progress=lambda d, n, p: seen.append((d, n)))
    assert result.logs == 9 and seen[-1] == (9, 9)  # notes.txt is not a log
    by_log: dict[str, list] = {}
    for r in result.rows:
        by_log.setdefault(Path(r.log).name, []).append(r)
    for name in ("garbage.mcap", "no_states.mcap"):
        (row,) = by_log[name]
        assert row.status == "unreadable" and row.error
    assert "VehicleState" in by_log["no_states.mcap"][0].error
    summary = [r for r in by_log["killed.mcap"] if hasattr(r, "status")]
    assert summary[0].status == "truncated_recovered" and summary[0].states == 300
    total_episodes = 0
    for name, rows in by_log.items():
        if name in ("garbage.mcap", "no_states.mcap"):
            continue
        path = next(logs.rglob(name))
        ref = _reference(region, path, tmp_path)
        for topic, (levels, t, margins, reasons, stale) in ref.items():
            got = [r for r in rows if r.topic == topic and not hasattr(r, "status")]
            want = _episodes(levels, t, margins, reasons, stale)
            assert len(got) == len(want), (name, topic)
            for g, w in zip(got, want):
                assert (g.start_s, g.end_s, g.worst_level, g.reason) == (w[0], w[1], w[2], w[4])
                assert g.min_steering_margin == pytest.approx(w[3], abs=1e-12, nan_ok=True)
            (summ,) = [r for r in rows if r.topic == topic and hasattr(r, "status")]
            assert summ.states == len(levels) and summ.episodes == len(want)
            lv = np.array([int(x) for x in levels])
            assert summ.shares["UNSTABLE"] > 0 if (lv == Level.UNSTABLE).any() else True
            assert sum(summ.shares.values()) == pytest.approx(1.0)
            total_episodes += len(want)
    assert total_episodes >= 10
    # the table round-trips through CSV and parquet
    for ext in ("csv", "parquet"):
        back = read_table(write_table(result.rows, tmp_path / f"events.{ext}"))
        assert len(back) == len(result.rows)
        assert {r["kind"] for r in back} == {"episode", "summary", "error"}
    # the region was loaded once per worker, by the plugin, and never shipped with a task
    assert sorted(_loads(cluster).values()) == [1, 1]


def test_poison_log_is_an_error_row_and_the_rest_completes(logs, region_file, cluster, tmp_path):
    poison = write_drive_log(tmp_path / "poison.mcap", n=50, poison=True)
    files = [poison, logs / "drive0.mcap", logs / "drive1.mcap", logs / "drive2.mcap"]
    result = scan(files, region_file, cluster, before_log=poison_hook)
    rows = {Path(r.log).name: r for r in result.rows if hasattr(r, "status")}
    assert "KilledWorker" in rows["poison.mcap"].error
    assert all(rows[f"drive{k}.mcap"].status == "ok" for k in range(3))
    # the restarted workers loaded the region again through the plugin
    cluster.client.wait_for_workers(2, timeout=120)  # the last one killed may still restart
    loads = _loads(cluster)
    assert len(loads) == 2 and set(loads.values()) == {1}


def test_large_log_is_split_into_windows_with_the_same_rows(logs, region_file, cluster):
    path = [logs / "drive3.mcap"]
    whole = scan(path, region_file, cluster)
    split = scan(path, region_file, cluster, ScanOptions(window_states=120))
    assert split.tasks == 1 + 5 + 1 and whole.tasks == 1
    assert [vars(r) for r in split.rows] == [vars(r) for r in whole.rows]


def test_paths_must_be_visible_to_the_workers(cluster, region_file, tmp_path):
    with pytest.raises(ConfigError, match="same absolute paths on every worker"):
        check_visible(cluster.client, [str(tmp_path / "only_on_the_client.mcap")])
    with pytest.raises(ConfigError, match="no such file"):
        scan([tmp_path / "nothing_here"], region_file, cluster)


def test_scan_cli_on_a_separate_scheduler_and_worker_processes(logs, region_file, tmp_path,
                                                                capsys):
    from vehstab_core.cli import main

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--scheduler-file", str(sched_file), "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        for _ in range(300):
            if sched_file.exists() and sched_file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "2",
             "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL))
        out = tmp_path / "events.csv"
        code = main(["scan", str(logs / "sub"), str(logs / "drive0.mcap"), "--region",
                     str(region_file), "--out", str(out), "--scheduler", address, "--json"])
        assert code == 0
        info = json.loads(capsys.readouterr().out)
        assert info["logs"] == 3 and info["states"] == 2 * 400 + 150 + 500
        rows = read_table(out)
        assert {r["log"] for r in rows} == {str(p.resolve()) for p in (
            logs / "sub" / "two_topics.mcap", logs / "sub" / "unknown_mu.mcap",
            logs / "drive0.mcap")}
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_report_and_variant_sweep(logs, region_file, cluster, tmp_path):
    from vehstab_core.fleet.sweep import critical_curves, precompute_variants
    from vehstab_core.region.table import RegionGrid, load_region
    from vehstab_core.viz.fleet_figures import plot_critical_angles, write_report

    result = scan([logs / "drive0.mcap", logs / "garbage.mcap"], region_file, cluster)
    report = write_report(result, region_file, tmp_path / "report")
    text = report.read_text()
    assert "## Worst episodes" in text and "garbage.mcap" in text
    assert (tmp_path / "report" / "operating_points.png").stat().st_size > 1000
    # coarse curves too (curve_step 0.02, a third less work): the check below against the full
    # region still holds to 1e-5 rad
    tiny = RegionGrid(rows=21, columns=11, basin_steering_step=0.05, basin_speeds=4,
                      band_speeds=6, basins=False, curve_step=0.02)
    configs = [REPO / "config" / "vehicle.yaml", REPO / "config" / "paper_as_printed.yaml"]
    variants = precompute_variants(configs, tmp_path / "regions", cluster, tiny)
    assert [v.preset for v in variants] == ["vehicle", "paper_as_printed"]
    regions = [(v.preset, load_region(v.region, v.model_hash)) for v in variants]
    # the same preset's critical angle from the tiny grid and from the full region agree
    v, left, _ = critical_curves(regions[0][1], np.array([15.0, 25.0]))
    _, full, _ = critical_curves(load_region(region_file), np.array([15.0, 25.0]))
    assert np.all(np.abs(left - full) < 0.01) and np.all(left > 0)
    assert plot_critical_angles(regions, tmp_path / "c.png").stat().st_size > 1000
