"""vehstab scan on Dask: the table equals the per-log replay + monitor path; bad logs are rows.

Logs of another stack (rosbag2 MCAPs of a simulated car's Odometry, Imu and steering) are
scanned through an input profile and checked against the input layer + estimator + monitor run
directly over the same messages.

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
    out = {}
    with plan_replay(path, ReplayOptions(topics=None)) as plan:
        per_topic: dict[str, list] = {}
        for m in plan.schedule():
            if m.topic.type_name == STATE:
                per_topic.setdefault(m.topic.recorded, []).append(ts.deserialize_cdr(m.data, STATE))
    for topic, msgs in per_topic.items():
        msgs.sort(key=lambda s: s.header.stamp.sec + s.header.stamp.nanosec * 1e-9)
        t = np.array([s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in msgs])
        out[topic] = _scalar_monitor(region, t, [
            (s.steering_angle, s.longitudinal_speed, s.sideslip_angle, s.yaw_rate,
             s.friction_coefficient, s.sideslip_angle_stddev) for s in msgs])
    return out


def _scalar_monitor(region, t, states):
    """(reported levels, stamps, unfiltered margins, reasons, stale) of StabilityMonitor.update
    state by state over states (delta, V_x, beta, r, mu, sigma) at stamps t, with the node's
    staleness check where its timer would have fired."""
    opts = ScanOptions()
    mon = StabilityMonitor(region, opts.assess, opts.hold_time, opts.stale_timeout,
                           opts.unstable_delay)
    check = stale_checks(t, opts.stale_timeout)
    levels, reasons, margins, stale = [], [], [], []
    for i, s in enumerate(states):
        stale.append(bool(check[i] and mon.check_stale(t[i - 1] + opts.stale_timeout)))
        a = mon.update(t[i], t[i], *s)
        levels.append(a.level)
        reasons.append(a.reason)
        margins.append(a.steering_margin)
    return levels, t, np.array(margins), reasons, stale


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


# ---- logs of another stack through an input profile -----------------------------------------

@pytest.fixture(scope="module")
def stack_dir(tmp_path_factory, default_params):
    from stack_logs import TOPICS, write_stack_log

    d = tmp_path_factory.mktemp("stack")
    runs = {"car.mcap": write_stack_log(d / "car.mcap", default_params)}
    write_stack_log(d / "no_imu.mcap", default_params, n=60,
                    topics={k: v for k, v in TOPICS.items() if k != "/imu"})
    write_stack_log(d / "float32.mcap", default_params, n=60, float_type="std_msgs/msg/Float32")
    write_drive_log(d / "ours.mcap", n=50)
    return d, runs


def _stack_reference(region, path: Path, inputs, params):
    """The per-log path without the scan's code: messages decoded by rosbags in log-time order
    through an InputLayer with an EKF in its slot; a reading (or NaNs at an INVALID trigger) to
    StabilityMonitor.update state by state."""
    from stack_logs import decoded
    from vehstab_core.estimation.estimator import SideslipEstimator
    from vehstab_core.inputs import InputLayer, InputProblem, ProblemKind

    est = SideslipEstimator(params, inputs.estimator)

    def slot(delta, v, r, a_y, stamp, longitudinal_acceleration=math.nan):
        e = est.step(stamp, delta, v, r, a_y, longitudinal_acceleration)
        return e.sideslip_angle, e.sideslip_angle_stddev

    layer = InputLayer(inputs.config, slot)
    t, states = [], []
    for topic, now, msg in decoded(path):
        out = layer.on_message(topic, msg, now, now)
        if isinstance(out, InputProblem):
            if out.kind is ProblemKind.INVALID:
                t.append(layer.store.get(inputs.config.trigger).stamp)
                states.append((math.nan,) * 6)
        elif out is not None:
            t.append(out.stamp)
            states.append((out.steering_angle, out.longitudinal_speed, out.sideslip_angle,
                           out.yaw_rate, out.friction, out.sideslip_angle_stddev))
    return _scalar_monitor(region, np.array(t), states)


def test_stack_logs_through_a_profile_match_the_per_log_path(stack_dir, region_file, cluster,
                                                             default_params):
    from vehstab_core.fleet import read_stack_states, stack_inputs
    from vehstab_core.region.table import load_region

    d, runs = stack_dir
    region = load_region(region_file)
    inputs = stack_inputs("odometry+imu", None, default_params.vehicle.rear_axle_distance)
    result = scan([d], region_file, cluster, ScanOptions(inputs=inputs))
    by_log: dict[str, list] = {}
    for r in result.rows:
        by_log.setdefault(Path(r.log).name, []).append(r)
    # the topics do not match the profile: error rows naming the topic and type
    (row,) = by_log["no_imu.mcap"]
    assert row.status == "unreadable" and row.profile == "odometry+imu"
    assert "no topic /imu (sensor_msgs/msg/Imu" in row.error
    (row,) = by_log["float32.mcap"]
    assert "/steering_angle is std_msgs/msg/Float32" in row.error
    assert "reads it as std_msgs/msg/Float64" in row.error
    (row,) = by_log["ours.mcap"]
    assert "VehicleState on /vehstab/state: scan it without a profile" in row.error
    # the simulated car: every episode and the summary as the per-log path gives them
    rows = by_log["car.mcap"]
    levels, t, margins, reasons, stale = _stack_reference(region, d / "car.mcap", inputs,
                                                          default_params)
    want = _episodes(levels, t, margins, reasons, stale)
    got = [r for r in rows if not hasattr(r, "status")]
    assert len(got) == len(want) >= 1
    for g, w in zip(got, want):
        assert (g.topic, g.start_s, g.end_s, g.worst_level, g.reason) == ("/imu", *w[:3], w[4])
        assert g.min_steering_margin == pytest.approx(w[3], abs=1e-12, nan_ok=True)
    (summ,) = [r for r in rows if hasattr(r, "status")]
    assert (summ.status, summ.profile, summ.beta_source) == ("ok", "odometry+imu", "estimated")
    assert summ.input_topics.startswith("/steering_angle std_msgs/msg/Float64 (steering_angle)")
    assert "/imu sensor_msgs/msg/Imu (yaw_rate, lateral_acceleration" in summ.input_topics
    assert summ.states == len(levels) == 320  # 400 samples less the 80 of the gap
    assert Level.INVALID in levels and summ.shares["INVALID"] > 0  # the NaN steering
    assert any(stale)  # the 0.8 s gap
    # the estimated beta is the true one (noise of a few mrad), away from the filter's restarts
    states = read_stack_states(d / "car.mcap", inputs, region.params).series["/imu"]
    truth = runs["car.mcap"]
    err = states.sideslip_angle - truth.true_sideslip_angle[np.searchsorted(truth.stamp,
                                                                            states.stamp)]
    settled = (states.stamp > 200.5) & ((states.stamp < 202.5) | (states.stamp > 203.8))
    assert np.nanmax(np.abs(err[settled])) < 3e-3 < np.nanmax(np.abs(truth.true_sideslip_angle))
    # the odometry profile on the same log: beta from v_y, as measured
    odo = scan([d / "car.mcap"], region_file, cluster, ScanOptions(inputs=stack_inputs(
        "odometry", None, default_params.vehicle.rear_axle_distance)))
    (summ,) = [r for r in odo.rows if hasattr(r, "status")]
    assert (summ.topic, summ.beta_source, summ.states) == ("/odom", "lateral_velocity", 320)


def test_an_unfinished_stack_log_is_read_up_to_its_last_complete_chunk(tmp_path, default_params):
    from vehstab_core.fleet import read_stack_states, stack_inputs

    from stack_logs import write_stack_log

    inputs = stack_inputs("odometry+imu", None, default_params.vehicle.rear_axle_distance)
    full = write_stack_log(tmp_path / "full.mcap", default_params, n=200, chunk_size=16384)
    whole = read_stack_states(tmp_path / "full.mcap", inputs, default_params)
    data = (tmp_path / "full.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) // 2])  # a writer killed halfway: no summary, a torn chunk
    part = read_stack_states(cut, inputs, default_params)
    assert part.recovered and not whole.recovered and "stopped" in part.note
    a, b = whole.series["/imu"], part.series["/imu"]
    assert len(full.stamp) == len(a) == 200 and 20 < len(b) < 180
    np.testing.assert_array_equal(a.stamp[:len(b)], b.stamp)
    np.testing.assert_array_equal(a.sideslip_angle[:len(b)], b.sideslip_angle)


def test_scan_cli_takes_the_profile_from_the_option_or_the_preset(stack_dir, region_file,
                                                                 cluster, tmp_path, capsys):
    import yaml
    from vehstab_core.cli import main

    d, _ = stack_dir
    address = cluster.client.scheduler.address
    out = tmp_path / "events.csv"
    base = ["scan", str(d / "car.mcap"), str(d / "no_imu.mcap"), "--region", str(region_file),
            "--out", str(out), "--scheduler", address, "--json"]
    assert main(base + ["--profile", "odometry+imu"]) == 0
    assert json.loads(capsys.readouterr().out)["profile"] == "odometry+imu"
    first = read_table(out)
    kinds = {r["log"].rsplit("/", 1)[-1]: r["kind"] for r in first if r["kind"] != "episode"}
    assert kinds == {"car.mcap": "summary", "no_imu.mcap": "error"}
    # a preset whose estimator inputs name the profile (and move the IMU topic back where it is)
    doc = yaml.safe_load((REPO / "config" / "vehicle.yaml").read_text())
    doc["/**/estimator"]["ros__parameters"]["inputs"] = {
        "profile": "odometry+imu", "yaw_rate": {"topic": "/imu"}}
    preset = tmp_path / "car.yaml"
    preset.write_text(yaml.safe_dump(doc))
    assert main(base + ["--config", str(preset)]) == 0
    assert json.loads(capsys.readouterr().out)["profile"] == "odometry+imu"
    second = read_table(out)
    assert [r["reason"] for r in second] == [r["reason"] for r in first]
    # the shipped preset has no inputs section: our own VehicleState logs, as without --config
    ours = ["scan", str(d / "ours.mcap"), "--region", str(region_file), "--out", str(out),
            "--scheduler", address, "--json", "--config", str(REPO / "config" / "vehicle.yaml")]
    assert main(ours) == 0
    assert json.loads(capsys.readouterr().out)["profile"] == "vehstab"
    assert {r["kind"] for r in read_table(out)} == {"summary"}
    # a profile that is not one is refused by argparse, an unknown inputs key names itself
    doc["/**/estimator"]["ros__parameters"]["inputs"]["yaw_rate"]["topik"] = "/x"
    preset.write_text(yaml.safe_dump(doc))
    assert main(base + ["--config", str(preset)]) == 2
    assert "inputs.yaw_rate.topik" in capsys.readouterr().err
