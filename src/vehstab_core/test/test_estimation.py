"""Identification and sideslip estimation (issue 15): known answers on logs simulated from the
model, causality by truncation, bad inputs, the real-run fixture and the CLI end to end."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vehstab_core.errors import ConfigError, InputError
from vehstab_core.estimation import (EstimatorSettings, EstimatorStatus, FitMode, GapPolicy,
                                     IdentifyOptions, SideslipEstimator, TyrePriors,
                                     estimator_settings, fit_tyre, identify, log_from_arrays,
                                     read_csv_log, run_estimator)
from vehstab_core.model.params import ModelParams, Road, Tyre, Vehicle, load_preset
from vehstab_core.model.single_track import axle_forces, rhs, tyre_force

FIXTURE = Path(__file__).parent / "data" / "sideslip_run_sample.csv"
CORE = Path(__file__).resolve().parents[1]

TRUE = ModelParams(vehicle=Vehicle(1000.0, 1600.0, 1.3, 1.1),
                   tyre_front=Tyre(b=12.0, c=1.3, d=-4200.0, e=-0.8),
                   tyre_rear=Tyre(b=16.0, c=1.3, d=-5300.0, e=-0.8),
                   road=Road(mu=1.0, mu_ref=1.0))


def simulated_log(seconds: float = 40.0, speed: float = 25.0, amplitude: float = 0.045,
                  dt: float = 0.01) -> dict[str, np.ndarray]:
    """A constant-speed run under a sum of steering sines, simulated from TRUE."""
    t = np.arange(0.0, seconds, dt)

    def steer(tt):
        return amplitude * (np.sin(2 * np.pi * 0.23 * tt) + 0.6 * np.sin(2 * np.pi * 0.61 * tt + 1))

    sol = solve_ivp(lambda tt, x: rhs(TRUE, x, steer(tt), speed), (0, t[-1]), [0.0, 0.0],
                    t_eval=t, rtol=1e-9, atol=1e-11, max_step=0.01)
    x = sol.y.T
    delta = steer(t)
    ff, fr = axle_forces(TRUE, x, delta, speed)
    ay = (ff * np.cos(delta) + fr) / TRUE.vehicle.mass
    return {"t": t, "steering_angle": delta, "longitudinal_speed": np.full_like(t, speed),
            "yaw_rate": x[:, 1], "lateral_acceleration": ay, "sideslip_angle": x[:, 0],
            "longitudinal_acceleration": np.zeros_like(t)}


@pytest.fixture(scope="module")
def sim_log():
    return simulated_log()


def test_fit_recovers_all_four_coefficients_when_the_peak_is_in_the_data():
    rng = np.random.default_rng(1)
    alpha = rng.uniform(-0.3, 0.3, 3000)
    force = tyre_force(TRUE.tyre_front, alpha) + rng.normal(0, 50, alpha.size)
    tyre, _ = fit_tyre(alpha, force, FitMode.FREE)
    for got, want in zip((tyre.b, tyre.c, tyre.d), (12.0, 1.3, -4200.0)):
        assert got == pytest.approx(want, rel=0.03)
    assert tyre.e == pytest.approx(-0.8, abs=0.15)  # E shapes the curve least: loosest


def test_identify_recovers_the_simulated_car(sim_log):
    log = log_from_arrays(sim_log)
    opts = IdentifyOptions(priors=TyrePriors(c=1.3, e=-0.8), bootstrap_replicates=10)
    idn = identify(log, TRUE.vehicle, opts)
    for fit, true in ((idn.front, TRUE.tyre_front), (idn.rear, TRUE.tyre_rear)):
        assert fit.slip_abs_p995 > 0.03
        grid = np.linspace(-fit.slip_abs_p995, fit.slip_abs_p995, 50)
        err = np.abs(tyre_force(fit.tyre, grid) - tyre_force(true, grid)).max()
        assert err < 0.02 * abs(true.d)
        if fit.mode is FitMode.PRIORS:
            assert fit.tyre.b == pytest.approx(true.b, rel=0.03)
            assert fit.tyre.d == pytest.approx(true.d, rel=0.03)
        lo, hi = fit.interval.peak_force_low, fit.interval.peak_force_high
        assert lo <= fit.peak_force <= hi
    assert idn.params.road.mu == idn.params.road.mu_ref > 0


def test_estimator_converges_on_a_noisy_simulated_run(sim_log):
    rng = np.random.default_rng(2)
    r = sim_log["yaw_rate"] + rng.normal(0, 0.005, sim_log["t"].size)
    ay = sim_log["lateral_acceleration"] + rng.normal(0, 0.3, sim_log["t"].size)
    settings = EstimatorSettings(lateral_acceleration_stddev=0.3, yaw_rate_stddev=0.005,
                                 sideslip_process_stddev=0.005, yaw_rate_process_stddev=0.05)
    est = SideslipEstimator(TRUE, settings)
    est.step(-0.01, 0.0, 25.0, 0.0, 0.0)
    est._x[0] = 0.05  # a wrong start: 0.05 rad off
    trace = run_estimator(TRUE, settings, sim_log["t"], sim_log["steering_angle"],
                          sim_log["longitudinal_speed"], r, ay)
    late = sim_log["t"] > 2.0
    err = trace.sideslip_angle[late] - sim_log["sideslip_angle"][late]
    assert np.sqrt(np.mean(err ** 2)) < 0.002
    assert np.mean(np.abs(err) < 2 * trace.sideslip_angle_stddev[late]) > 0.9
    assert all(s is EstimatorStatus.OK for s in trace.status[1:])


def test_estimator_is_causal_by_truncation():
    log = read_csv_log(FIXTURE, gaps=GapPolicy.KEEP)
    params = load_preset(CORE.parents[1] / "config" / "vehicle.yaml").model
    cols = (log.t, log.steering_angle, log.longitudinal_speed, log.yaw_rate,
            log.lateral_acceleration)
    full = run_estimator(params, EstimatorSettings(), *cols)
    k = 237
    part = run_estimator(params, EstimatorSettings(), *(c[:k] for c in cols))
    assert np.array_equal(part.sideslip_angle, full.sideslip_angle[:k])
    assert np.array_equal(part.sideslip_angle_stddev, full.sideslip_angle_stddev[:k])


def test_estimator_statuses_for_dropouts_low_speed_and_bad_time():
    est = SideslipEstimator(TRUE)
    assert est.step(math.nan, 0.0, 20.0, 0.0, 0.0).status is EstimatorStatus.INVALID
    assert est.step(0.0, 0.01, 20.0, 0.05, 1.0).status is EstimatorStatus.RESET
    ok = est.step(0.01, 0.01, 20.0, 0.05, 1.0)
    assert ok.status is EstimatorStatus.OK
    drop = est.step(0.02, 0.01, 20.0, 0.05, math.nan)
    assert drop.status is EstimatorStatus.PREDICT_ONLY and math.isfinite(drop.sideslip_angle)
    hold = est.step(0.03, math.nan, 20.0, 0.05, 1.0)
    assert hold.status is EstimatorStatus.HOLD
    assert hold.sideslip_angle_stddev > drop.sideslip_angle_stddev
    slow = est.step(0.04, 0.1, 0.2, 0.0, 0.0)
    assert slow.status is EstimatorStatus.LOW_SPEED and math.isfinite(slow.sideslip_angle)
    assert est.step(5.0, 0.0, 20.0, 0.0, 0.0).status is EstimatorStatus.RESET  # time gap
    for _ in range(200):  # saturated tyres: steering far past the peak, kept finite
        e = est.step(est._t + 0.01, 0.4, 30.0, 0.3, 9.0)
        assert math.isfinite(e.sideslip_angle) and math.isfinite(e.sideslip_angle_stddev)


def _columns(**change):
    base = simulated_log(seconds=6.0)
    base.update(change)
    return base


def test_missing_column_is_named():
    cols = _columns()
    del cols["yaw_rate"]
    with pytest.raises(InputError, match="missing column.*yaw_rate"):
        log_from_arrays(cols)


def test_short_nan_gap_is_interpolated_and_long_one_refused_with_rows():
    cols = _columns()
    ay = cols["lateral_acceleration"].copy()
    ay[100:105] = np.nan
    log = log_from_arrays(dict(cols, lateral_acceleration=ay))
    assert log.interpolated_rows == 5 and np.isfinite(log.lateral_acceleration).all()
    assert log.lateral_acceleration[102] == pytest.approx(cols["lateral_acceleration"][102],
                                                           abs=0.05)
    ay[200:260] = np.nan
    with pytest.raises(InputError, match=r"lateral_acceleration: NaN gap of 60 rows \(rows 200-259"):
        log_from_arrays(dict(cols, lateral_acceleration=ay))
    kept = log_from_arrays(dict(cols, lateral_acceleration=ay), gaps=GapPolicy.KEEP)
    assert np.isnan(kept.lateral_acceleration[230])


def test_non_monotonic_time_is_refused():
    cols = _columns()
    t = cols["t"].copy()
    t[50] = t[48]
    with pytest.raises(InputError, match="not increasing at rows 49-50"):
        log_from_arrays(dict(cols, t=t))


def test_low_speed_rows_are_excluded_and_counted():
    cols = simulated_log(seconds=20.0)
    v = cols["longitudinal_speed"].copy()
    v[:150] = 0.5
    idn = identify(log_from_arrays(dict(cols, longitudinal_speed=v)), TRUE.vehicle,
                   IdentifyOptions(bootstrap_replicates=0))
    assert idn.samples.rows_low_speed == 150
    v[:] = 0.2
    with pytest.raises(InputError, match="150|too little usable data: 0 rows"):
        identify(log_from_arrays(dict(cols, longitudinal_speed=v)), TRUE.vehicle)


def test_too_little_excitation_is_refused_with_the_reason():
    cols = simulated_log(seconds=10.0, amplitude=0.002)
    with pytest.raises(InputError, match="too little excitation to fit the front axle"):
        identify(log_from_arrays(cols), TRUE.vehicle, IdentifyOptions(bootstrap_replicates=0))


def test_fixture_reads_back():
    log = read_csv_log(FIXTURE)
    assert log.size == 500 and log.t[0] == pytest.approx(241.0)
    assert np.allclose(np.diff(log.t), 0.01)
    assert log.sideslip_angle is not None and log.longitudinal_acceleration is not None
    assert (FIXTURE.parent / "LICENSE").read_text().startswith("MIT License")


def test_estimator_section_is_validated():
    assert estimator_settings({}) == EstimatorSettings()
    with pytest.raises(ConfigError, match="unknown key"):
        estimator_settings({"estimator": {"noise": 1.0}})
    with pytest.raises(ConfigError, match="positive"):
        estimator_settings({"estimator": {"yaw_rate_stddev": -1.0}})
    # the shipped presets' section also holds the estimator node's own keys: skipped here
    shipped = load_preset(CORE.parents[1] / "config" / "vehicle.yaml").nodes
    assert "frame_id" in shipped["estimator"]
    assert estimator_settings(shipped) == EstimatorSettings()


def _cli(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(CORE)] + sys.path))
    return subprocess.run([sys.executable, "-m", "vehstab_core.cli", *args], env=env,
                          capture_output=True, text=True, timeout=120)


def test_cli_identify_then_estimate_on_the_fixture(tmp_path):
    preset = tmp_path / "car.yaml"
    res = _cli("identify", "--input", str(FIXTURE), "--mass", "982", "--yaw-inertia", "1605.4",
               "--front-axle-distance", "1.33", "--rear-axle-distance", "1.07", "--out",
               str(preset), "--bootstrap", "5", "--json", "--plots", str(tmp_path / "plots"))
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert report["rear"]["mode"] == "priors" and report["rows"]["total"] == 500
    assert {r["variant"] for r in report["sensitivities"]} >= {"nominal", "yaw_inertia*1.2"}
    assert (tmp_path / "plots" / "axle_fit.png").stat().st_size > 0
    loaded = load_preset(preset)
    assert loaded.model.vehicle.mass == 982.0 and loaded.nodes["preset"] == "car"
    assert "monitor" in loaded.nodes and "estimator" in loaded.nodes
    assert loaded.nodes["estimator"]["frame_id"] == "base_link"  # the node's keys stay
    out_full, out_part = tmp_path / "full.csv", tmp_path / "part.csv"
    assert _cli("estimate", "--config", str(preset), "--input", str(FIXTURE), "--out",
                str(out_full)).returncode == 0
    lines = FIXTURE.read_text().splitlines()
    short = tmp_path / "short.csv"
    short.write_text("\n".join(lines[:301]) + "\n")
    assert _cli("estimate", "--config", str(preset), "--input", str(short), "--out",
                str(out_part)).returncode == 0
    full = list(csv.reader(out_full.read_text().splitlines()))
    part = list(csv.reader(out_part.read_text().splitlines()))
    assert full[0][:4] == ["t", "sideslip_angle", "sideslip_angle_stddev", "friction_coefficient"]
    assert len(full) == 501 and part == full[:301]
    beta = np.array([float(r[1]) for r in full[1:]])
    ref = read_csv_log(FIXTURE).sideslip_angle
    assert np.sqrt(np.mean((beta[100:] - ref[100:]) ** 2)) < 0.02


def test_cli_bad_input_is_one_line_error(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,steering_angle,longitudinal_speed,yaw_rate\n0,0,20,0\n0.01,0,20,0\n")
    res = _cli("estimate", "--config", str(CORE.parents[1] / "config" / "vehicle.yaml"),
               "--input", str(bad), "--out", str(tmp_path / "o.csv"))
    assert res.returncode == 2
    assert "missing column(s) lateral_acceleration" in res.stderr
    assert "Traceback" not in res.stderr


def test_joint_identification_without_sideslip_approaches_the_true_curves():
    from vehstab_core.estimation.joint import identify_joint

    cols = simulated_log(seconds=20.0)
    rng = np.random.default_rng(3)
    cols["yaw_rate"] = cols["yaw_rate"] + rng.normal(0, 0.003, cols["t"].size)
    cols["lateral_acceleration"] = cols["lateral_acceleration"] + rng.normal(0, 0.2, cols["t"].size)
    del cols["sideslip_angle"]
    log = log_from_arrays(cols)
    settings = EstimatorSettings(yaw_rate_stddev=0.003, lateral_acceleration_stddev=0.3,
                                 sideslip_process_stddev=0.005, yaw_rate_process_stddev=0.05)
    res = identify_joint(log, TRUE.vehicle, TyrePriors(c=1.3, e=-0.8), settings,
                         max_evaluations=80)
    grid = np.linspace(-0.04, 0.04, 21)
    for got, true in ((res.params.tyre_front, TRUE.tyre_front), (res.params.tyre_rear, TRUE.tyre_rear)):
        err = np.abs(tyre_force(got, grid) - tyre_force(true, grid)).max()
        assert err < 0.1 * abs(true.d)


def test_cli_identify_without_sideslip_goes_joint_and_warns(tmp_path):
    rows = list(csv.reader(FIXTURE.read_text().splitlines()))
    drop = {rows[0].index(c) for c in ("sideslip_angle_reference", "lateral_velocity")}
    src = tmp_path / "no_beta.csv"
    src.write_text("\n".join(",".join(v for i, v in enumerate(r) if i not in drop)
                             for r in rows) + "\n")
    preset = tmp_path / "joint.yaml"
    res = _cli("identify", "--input", str(src), "--mass", "982", "--yaw-inertia", "1605.4",
               "--front-axle-distance", "1.33", "--rear-axle-distance", "1.07", "--out",
               str(preset), "--json")
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert report["mode"].startswith("joint") and "warning" in report
    assert load_preset(preset).model.tyre_rear.c == pytest.approx(1.3)


_IMU_DEFS = {
    "sensor_msgs/msg/Imu.msg": "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
    "float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n"
    "float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n"
    "float64[9] linear_acceleration_covariance\n",
    "geometry_msgs/msg/Quaternion.msg": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/msg/Vector3.msg": "float64 x\nfloat64 y\nfloat64 z\n",
}


def _fixture_as_mcap(tmp_path: Path) -> Path:
    """The CSV fixture as an MCAP log: VehicleState (delta, V_x, a_x, beta) + sensor_msgs/Imu."""
    from log_helpers import SRC_DIR, STATE, _header, typestore
    from vehstab_core.logs.ros2msg import MessageDefinitionSource, bundled_msgdefs_dir
    from vehstab_core.logs.writer import McapFileWriter, RecordingInfo

    defs = tmp_path / "defs"
    for rel, text in _IMU_DEFS.items():
        (defs / rel).parent.mkdir(parents=True, exist_ok=True)
        (defs / rel).write_text(text)
    ts = typestore()
    vec, quat = ts.types["geometry_msgs/msg/Vector3"], ts.types["geometry_msgs/msg/Quaternion"]
    imu_t, zeros = ts.types["sensor_msgs/msg/Imu"], np.zeros(9)
    log = read_csv_log(FIXTURE)
    path = tmp_path / "run.mcap"
    source = MessageDefinitionSource((defs, SRC_DIR, bundled_msgdefs_dir()))
    with open(path, "wb") as stream, McapFileWriter(stream, source, RecordingInfo(
            preset="vehicle", region_hash="none"), name=str(path)) as w:
        for i in range(log.size):
            t_ns = int(round(log.t[i] * 1e9))
            state = ts.types[STATE](
                header=_header(t_ns), sequence=i, sideslip_angle=log.sideslip_angle[i],
                yaw_rate=log.yaw_rate[i], steering_angle=log.steering_angle[i],
                longitudinal_speed=log.longitudinal_speed[i],
                longitudinal_acceleration=log.longitudinal_acceleration[i],
                friction_coefficient=math.nan, sideslip_angle_stddev=0.0)
            imu = imu_t(header=_header(t_ns), orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0),
                        orientation_covariance=zeros,
                        angular_velocity=vec(x=0.0, y=0.0, z=log.yaw_rate[i]),
                        angular_velocity_covariance=zeros,
                        linear_acceleration=vec(x=0.0, y=log.lateral_acceleration[i], z=9.81),
                        linear_acceleration_covariance=zeros)
            w.write("/imu", "sensor_msgs/msg/Imu", bytes(ts.serialize_cdr(imu, "sensor_msgs/msg/Imu")),
                    t_ns, t_ns)
            w.write("/vehstab/state", STATE, bytes(ts.serialize_cdr(state, STATE)), t_ns + 1, t_ns)
    return path


def test_mcap_log_reads_like_the_csv_and_estimates_the_same(tmp_path):
    from vehstab_core.estimation import read_mcap_log

    mcap_path = _fixture_as_mcap(tmp_path)
    a, b = read_mcap_log(mcap_path, "/imu"), read_csv_log(FIXTURE)
    assert np.allclose(a.t, b.t, atol=1e-9)
    for name in ("steering_angle", "longitudinal_speed", "yaw_rate", "lateral_acceleration",
                 "sideslip_angle", "longitudinal_acceleration"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    with pytest.raises(InputError, match="no topic '/gyro'"):
        read_mcap_log(mcap_path, "/gyro")
    config = str(CORE.parents[1] / "config" / "vehicle.yaml")
    res = _cli("estimate", "--config", config, "--input", str(mcap_path), "--out",
               str(tmp_path / "m.csv"))
    assert res.returncode == 2 and "needs --imu-topic" in res.stderr
    assert _cli("estimate", "--config", config, "--input", str(mcap_path), "--imu-topic", "/imu",
                "--out", str(tmp_path / "m.csv")).returncode == 0
    assert _cli("estimate", "--config", config, "--input", str(FIXTURE), "--out",
                str(tmp_path / "c.csv")).returncode == 0
    m = np.genfromtxt(tmp_path / "m.csv", delimiter=",", skip_header=1, usecols=(1, 2))
    c = np.genfromtxt(tmp_path / "c.csv", delimiter=",", skip_header=1, usecols=(1, 2))
    assert np.allclose(m, c, rtol=0, atol=1e-9)


SENSOR_FIXTURE = Path(__file__).parent / "data" / "sideslip_run_sample.mcap"


def test_sensor_mcap_fixture_through_the_input_layer_estimates_like_the_csv():
    """The committed MCAP sample (a car's Odometry/Imu/Float64 topics) read with the log reader
    and fed message by message to the input layer (profile odometry+imu, the estimator in its
    slot, called as the estimator node calls it), as the estimator node does: same inputs as the
    CSV sample, a_x from the Imu's linear_acceleration.x included, and the same estimates as the
    CSV path with its measured a_x; without the a_x they differ (the combined-slip factors then
    use dV_x/dt)."""
    from vehstab_core.inputs import InputLayer, Reading, config_from_settings, profile_settings
    from vehstab_core.logs.reader import open_log

    settings = profile_settings("odometry+imu")
    settings["lateral_velocity.topic"] = ""  # beta from the estimator only
    params = load_preset(CORE.parents[1] / "config" / "vehicle.yaml").model
    # the combined-slip coefficients identified on the run (bench/results/estimation.json)
    tuned = EstimatorSettings(front_combined_slip=0.0196, rear_combined_slip=0.0382)
    est = SideslipEstimator(params, tuned)

    def slot(delta, speed, r, a_y, stamp, *, longitudinal_acceleration=math.nan):
        e = est.step(stamp, delta, speed, r, a_y, longitudinal_acceleration)
        return e.sideslip_angle, e.sideslip_angle_stddev

    layer = InputLayer(config_from_settings("odometry+imu", settings), slot)
    readings = []
    with open_log(SENSOR_FIXTURE) as reader:
        for item in reader.decoded_messages(list(layer.topics())):
            now = item.log_time_ns * 1e-9
            out = layer.on_message(item.topic, item.message, now, now)
            if out is not None:
                readings.append(out)
    assert len(readings) == 500 and all(isinstance(r, Reading) for r in readings)
    csv_log = read_csv_log(FIXTURE)
    got = {name: np.array([getattr(r, name) for r in readings])
           for name in ("stamp", "steering_angle", "longitudinal_speed", "yaw_rate",
                        "lateral_acceleration", "longitudinal_acceleration", "sideslip_angle")}
    assert np.allclose(got["stamp"], csv_log.t, rtol=0, atol=1e-9)
    for name in ("steering_angle", "longitudinal_speed", "yaw_rate", "lateral_acceleration",
                 "longitudinal_acceleration"):
        assert np.array_equal(got[name], getattr(csv_log, name)), name
    inputs = (csv_log.t, csv_log.steering_angle, csv_log.longitudinal_speed, csv_log.yaw_rate,
              csv_log.lateral_acceleration)
    ref = run_estimator(params, tuned, *inputs, csv_log.longitudinal_acceleration)
    assert np.allclose(got["sideslip_angle"], ref.sideslip_angle, rtol=0, atol=1e-12)
    without = run_estimator(params, tuned, *inputs)  # what the node did before it had a_x
    assert np.max(np.abs(got["sideslip_angle"] - without.sideslip_angle)) > 1e-4
