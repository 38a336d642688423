"""The input layer (vehstab_core.inputs) with plain Python objects: no ROS."""
from __future__ import annotations

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from vehstab_core.errors import ConfigError
from vehstab_core.inputs import (PROFILE_NAMES, BetaSource, Geometry, InputLayer, InputProblem,
                                 InputSpec, ProblemKind, Quantity, Reading, check_field_path,
                                 config_from_settings, extract, lateral_acceleration_at_cg,
                                 lateral_velocity_at_cg, longitudinal_acceleration_at_cg,
                                 parse_field_path, profile_settings)

# get_fields_and_field_types() of the real types (copied from the generated classes)
TYPES = {
    "nav_msgs/Odometry": {"header": "std_msgs/Header", "child_frame_id": "string",
                          "pose": "geometry_msgs/PoseWithCovariance",
                          "twist": "geometry_msgs/TwistWithCovariance"},
    "geometry_msgs/TwistWithCovariance": {"twist": "geometry_msgs/Twist",
                                          "covariance": "double[36]"},
    "geometry_msgs/Twist": {"linear": "geometry_msgs/Vector3", "angular": "geometry_msgs/Vector3"},
    "geometry_msgs/Vector3": {"x": "double", "y": "double", "z": "double"},
    "std_msgs/Header": {"stamp": "builtin_interfaces/Time", "frame_id": "string"},
    "builtin_interfaces/Time": {"sec": "int32", "nanosec": "uint32"},
    "diagnostic_msgs/DiagnosticArray": {"header": "std_msgs/Header",
                                        "status": "sequence<diagnostic_msgs/DiagnosticStatus>"},
    "diagnostic_msgs/DiagnosticStatus": {"level": "octet", "name": "string",
                                         "values": "sequence<diagnostic_msgs/KeyValue, 3>"},
    "diagnostic_msgs/KeyValue": {"key": "string", "value": "string"},
}


def resolve(name: str):
    return TYPES[name]


# ---- field paths ---------------------------------------------------------------------------

def test_paths_parse_nested_and_indexed():
    p = parse_field_path("status[0].values[2].value")
    assert [(s.name, s.indices) for s in p.segments] == [("status", (0,)), ("values", (2,)),
                                                         ("value", ())]
    assert parse_field_path("a[1][2]").segments[0].indices == (1, 2)
    for bad in ("", "a..b", "a[x]", "1a", "a.[0]", "a b"):
        with pytest.raises(ConfigError, match="inputs.yaw_rate.field"):
            parse_field_path(bad, "inputs.yaw_rate.field")


def test_paths_checked_against_the_type_description():
    check = lambda text, t="nav_msgs/msg/Odometry": check_field_path(  # noqa: E731
        parse_field_path(text), t, resolve, "inputs.x.field")
    assert check("twist.twist.angular.z") == "double"
    assert check("twist.covariance[35]") == "double"
    assert check("header.stamp") == "builtin_interfaces/Time"
    assert check("status[0].values[2].value", "diagnostic_msgs/msg/DiagnosticArray") == "string"
    with pytest.raises(ConfigError, match=r"inputs.x.field.*has no field 'angualr'.*angular"):
        check("twist.twist.angualr.z")
    with pytest.raises(ConfigError, match="out of range of double\\[36\\]"):
        check("twist.covariance[36]")
    with pytest.raises(ConfigError, match="beyond the bound 3"):
        check("status[0].values[3].value", "diagnostic_msgs/msg/DiagnosticArray")
    with pytest.raises(ConfigError, match="give an index"):
        check("twist.covariance")
    with pytest.raises(ConfigError, match="cannot index"):
        check("twist[0].twist.angular.z")
    with pytest.raises(ConfigError, match="is a double, not a message"):
        check("twist.twist.angular.z.w")
    with pytest.raises(ConfigError, match="cannot resolve message type nope/Type"):
        check("a", "nope/msg/Type")


def test_extract_follows_attributes_and_indices():
    msg = NS(status=[NS(values=[NS(value="a"), NS(value="b"), NS(value="c")])],
             twist=NS(twist=NS(angular=NS(z=0.25))))
    assert extract(msg, parse_field_path("twist.twist.angular.z")) == 0.25
    assert extract(msg, parse_field_path("status[0].values[2].value")) == "c"
    with pytest.raises(IndexError):
        extract(msg, parse_field_path("status[1].values[0].value"))


# ---- physical corrections: known answers from rigid-body motion ----------------------------

def test_lateral_velocity_moved_to_the_cg_matches_rigid_body_velocity():
    # a car turning at r: the rear axle (l_r behind the CG) moves sideways at v_y,cg - l_r r
    l_r, r, v_y_cg = 1.4, 0.5, 0.3
    rear = v_y_cg - l_r * r
    assert lateral_velocity_at_cg(rear, r, l_r) == pytest.approx(v_y_cg)


def test_accelerometer_lever_arm_and_gravity_match_a_brute_force_rigid_body():
    # CG on a circle with time-varying yaw: differentiate the sensor's world position twice
    # and compare its body-frame a_y with the correction applied to the CG's.
    x_s, y_s, roll = 0.8, -0.3, 0.05
    psi = lambda t: 0.4 * t + 0.3 * t * t  # noqa: E731  yaw angle, r' = 0.6
    cg = lambda t: np.array([10 * math.cos(0.2 * t), 10 * math.sin(0.2 * t)])  # noqa: E731

    def sensor(t):
        c, s = math.cos(psi(t)), math.sin(psi(t))
        return cg(t) + np.array([c * x_s - s * y_s, s * x_s + c * y_s])

    t, h = 1.3, 1e-4
    acc = lambda f: (f(t + h) - 2 * f(t) + f(t - h)) / (h * h)  # noqa: E731
    c, s = math.cos(psi(t)), math.sin(psi(t))
    to_body_y = lambda a: -s * a[0] + c * a[1]  # noqa: E731
    to_body_x = lambda a: c * a[0] + s * a[1]  # noqa: E731
    a_y_cg, a_y_sensor = to_body_y(acc(cg)), to_body_y(acc(sensor))
    r, r_dot = 0.4 + 0.6 * t, 0.6
    g = Geometry(imu_offset_x=x_s, imu_offset_y=y_s, imu_roll_angle=roll)
    measured = a_y_sensor + 9.80665 * math.sin(roll)  # what the accelerometer reads
    assert lateral_acceleration_at_cg(measured, r, r_dot, g) == pytest.approx(a_y_cg, abs=1e-5)
    a_x_cg = to_body_x(acc(cg))  # level road: no gravity on x
    assert longitudinal_acceleration_at_cg(to_body_x(acc(sensor)), r, r_dot, g) == \
        pytest.approx(a_x_cg, abs=1e-5)
    assert abs(to_body_x(acc(sensor)) - a_x_cg) > 0.1  # the lever arm does matter here


# ---- the layer -----------------------------------------------------------------------------

def _stamp(t: float) -> NS:
    return NS(sec=int(t), nanosec=int(round((t % 1) * 1e9)))


def odom(t, vx=20.0, vy=0.0, r=0.1):
    return NS(header=NS(stamp=_stamp(t)), twist=NS(twist=NS(linear=NS(x=vx, y=vy),
                                                            angular=NS(z=r))))


def _layer(name="odometry", estimator=None, **overrides) -> InputLayer:
    settings = profile_settings(name, 1.5)
    settings.update(overrides)
    return InputLayer(config_from_settings(name, settings), estimator)


def test_every_profile_builds_and_names_its_sources():
    for name in PROFILE_NAMES:
        layer = _layer(name)
        assert layer.provenance.startswith("beta ")
    assert _layer("autoware").config.spec(Quantity.STEERING_ANGLE).stamp == "stamp"
    ack = _layer("ackermann+odometry")
    assert ack.config.spec(Quantity.STEERING_ANGLE).is_command
    assert "steering_angle is a command (/drive drive.steering_angle)" in ack.provenance
    assert "x_cg 1.5 m" in ack.provenance and "no estimator available" in ack.provenance


def test_trigger_latest_values_and_beta_from_lateral_velocity():
    layer = _layer(**{"steering_angle.ratio": 16.0, "steering_angle.offset": 0.02})
    assert layer.on_message("/steering_angle", NS(data=0.82), now=0.0, receipt_stamp=5.0) is None
    out = layer.on_message("/odom", odom(5.01, vx=20.0, vy=-0.5, r=0.2), now=0.01,
                           receipt_stamp=5.01)
    assert isinstance(out, Reading)
    assert out.steering_angle == pytest.approx((0.82 - 0.02) / 16)
    assert out.stamp == pytest.approx(5.01) and out.yaw_rate == 0.2
    assert out.sideslip_angle == pytest.approx(math.atan2(-0.5, 20.0))  # x_cg = 0 (at the CG)
    assert "beta from v_y (/odom twist.twist.linear.y)" in out.reason
    assert "receipt time stamps /steering_angle" in out.reason
    # only the header-less topic needs the receipt time; the stamped one takes its header's
    assert layer.uses_receipt_time("/steering_angle") and not layer.uses_receipt_time("/odom")
    again = layer.on_message("/odom", odom(5.02, vx=20.0, vy=-0.5, r=0.2), now=0.02,
                             receipt_stamp=math.nan)
    assert again.stamp == pytest.approx(5.02)
    moved = _layer(**{"cg_offset_x": 1.5})
    moved.on_message("/steering_angle", NS(data=0.0), 0.0, 0.0)
    out = moved.on_message("/odom", odom(0.0, vx=20.0, vy=-0.5, r=0.2), 0.0, 0.0)
    assert out.sideslip_angle == pytest.approx(math.atan2(-0.5 + 1.5 * 0.2, 20.0))


def test_stale_names_the_late_input_and_nan_is_invalid_naming_it():
    layer = _layer()
    out = layer.on_message("/odom", odom(0.0), now=0.0, receipt_stamp=0.0)
    assert isinstance(out, InputProblem) and out.kind is ProblemKind.STALE
    assert "steering_angle (/steering_angle data) is late: none received yet" in out.reason
    layer.on_message("/steering_angle", NS(data=0.01), 0.1, 0.1)
    assert isinstance(layer.on_message("/odom", odom(0.2), 0.2, 0.2), Reading)
    out = layer.on_message("/odom", odom(0.9), 0.9, 0.9)  # steering last at 0.1, timeout 0.5
    assert out.kind is ProblemKind.STALE and "steering_angle" in out.reason \
        and "0.80 s ago" in out.reason and "yaw_rate" not in out.reason
    layer.on_message("/steering_angle", NS(data=0.01), 1.0, 1.0)
    out = layer.on_message("/odom", odom(1.0, r=math.nan), 1.0, 1.0)
    assert out.kind is ProblemKind.INVALID
    assert out.reason == "input yaw_rate (/odom twist.twist.angular.z): value nan"
    assert isinstance(layer.on_message("/odom", odom(1.1), 1.1, 1.1), Reading)  # recovers


def test_the_estimator_slot_is_called_and_named():
    calls = []

    def estimator(delta, vx, r, a_y, t, *, longitudinal_acceleration=math.nan):
        calls.append((delta, vx, r, a_y, t))
        return 0.03, 0.01

    layer = InputLayer(config_from_settings("odometry+imu", profile_settings("odometry+imu")),
                       estimator, "ekf")
    imu = NS(header=NS(stamp=_stamp(2.0)), angular_velocity=NS(z=0.3),
             linear_acceleration=NS(y=6.0))
    layer.on_message("/steering_angle", NS(data=0.05), 0.0, 2.0)
    layer.on_message("/odom", odom(2.0, vx=15.0), 0.0, 2.0)
    out = layer.on_message("/imu", imu, 0.0, 2.0)  # the IMU's yaw rate is the trigger
    assert (out.sideslip_angle, out.sideslip_angle_stddev) == (0.03, 0.01)
    assert calls == [(0.05, 15.0, 0.3, 6.0, 2.0)]
    assert out.reason.startswith("beta estimated by ekf")


def test_measured_sideslip_of_the_vehstab_profile():
    layer = _layer("vehstab")
    state = NS(header=NS(stamp=_stamp(3.0)), steering_angle=0.01, longitudinal_speed=20.0,
               sideslip_angle=-0.004, sideslip_angle_stddev=0.002, yaw_rate=0.05,
               friction_coefficient=0.3)
    out = layer.on_message("/vehstab/state", state, 0.0, 9.0)
    assert (out.sideslip_angle, out.sideslip_angle_stddev, out.friction, out.stamp) == \
        (-0.004, 0.002, 0.3, 3.0)
    assert out.reason == "beta measured (/vehstab/state sideslip_angle)"


@pytest.mark.parametrize("overrides, message", [
    ({"yaw_rate.type": "nav_msgs/Odometry"}, r"inputs\.yaw_rate\.type: .* pkg/msg/Type"),
    ({"yaw_rate.topic": ""}, r"inputs\.yaw_rate\.topic: required"),
    ({"steering_angle.topic": "/odom", "steering_angle.type": "std_msgs/msg/Float64"},
     r"longitudinal_speed\.type: nav_msgs/msg/Odometry on topic /odom, which "
     r"inputs\.steering_angle\.type reads as std_msgs/msg/Float64"),
    ({"trigger": "friction"}, r"inputs\.trigger: friction is not a configured input"),
    ({"trigger": "speed"}, r"inputs\.trigger: 'speed' is not one of"),
    ({"beta_source": "measured"}, r"inputs\.beta_source: measured needs the input sideslip"),
    ({"yaw_rate.timeout": 0.0}, r"inputs\.yaw_rate\.timeout: must be > 0"),
    ({"steering_angle.ratio": 0.0}, r"inputs\.steering_angle\.ratio: must not be 0"),
    ({"yaw_rate.field": "twist..z"}, r"inputs\.yaw_rate\.field: 'twist\.\.z' is not a field"),
    ({"imu_roll_angle": math.nan}, r"inputs\.imu_roll_angle: must be a finite number"),
])
def test_wrong_settings_are_refused_naming_the_parameter(overrides, message):
    with pytest.raises(ConfigError, match=message):
        _layer(**overrides)


def test_unknown_profile_and_estimator_without_fallback_are_refused():
    with pytest.raises(ConfigError, match=r"inputs\.profile: 'carla' is not one of vehstab"):
        profile_settings("carla")
    settings = profile_settings("odometry+imu")
    settings["lateral_velocity.topic"] = ""
    with pytest.raises(ConfigError, match=r"inputs\.beta_source: estimator, but no estimator"):
        InputLayer(config_from_settings("odometry+imu", settings))
    spec = InputSpec(Quantity.YAW_RATE, "/x", "a/msg/B", "c")
    assert spec.stamp_path is None and BetaSource("lateral_velocity") is BetaSource.LATERAL_VELOCITY


# ---- the simulator's car sensors through the layer: the truth comes back --------------------

def test_simulated_car_sensors_give_back_the_true_sideslip_through_the_layer():
    from vehstab_core.model.params import load_preset
    from vehstab_core.sim import CarSensors, SimulationOptions, TrueVehicle, VehicleSimulator
    from vehstab_core.sim.manoeuvres import RampSteer

    from pathlib import Path
    params = load_preset(Path(__file__).resolve().parents[3] / "config/vehicle.yaml").model
    sim = VehicleSimulator(params, SimulationOptions(step=0.01), TrueVehicle())
    sensors = CarSensors(params)
    manoeuvre = RampSteer(speed=20.0, mu=0.3, start_time=0.0, rate=0.02,
                          max_steering_angle=0.05)
    settings = profile_settings("ackermann+odometry", params.vehicle.rear_axle_distance)
    layer = InputLayer(config_from_settings("ackermann+odometry", settings))
    samples = [sim.step(manoeuvre) for _ in range(300)]
    for k, s in enumerate(samples):
        c = sensors.truth(s)
        drive = NS(header=NS(stamp=_stamp(s.time)), drive=NS(steering_angle=c.steering_angle))
        layer.on_message("/drive", drive, s.time, s.time)
        out = layer.on_message("/odom", odom(s.time, c.longitudinal_speed, c.lateral_velocity,
                                             c.odometry_yaw_rate), s.time, s.time)
        assert out.sideslip_angle == pytest.approx(s.true_sideslip_angle, abs=1e-12)
        if 0 < k < len(samples) - 1:  # a_y = V (dbeta/dt + r) against central differences
            d_beta = (samples[k + 1].true_sideslip_angle
                      - samples[k - 1].true_sideslip_angle) / 0.02
            assert c.lateral_acceleration == pytest.approx(20.0 * (d_beta + s.true_yaw_rate),
                                                           abs=2e-3)
    assert abs(samples[-1].true_sideslip_angle) > 1e-3  # the ramp did turn the car


def test_an_index_beyond_a_sequence_is_invalid_naming_the_input():
    layer = _layer(**{"steering_angle.field": "position[1]", "steering_angle.type":
                      "sensor_msgs/msg/JointState", "steering_angle.stamp": "header.stamp"})
    layer.on_message("/steering_angle", NS(header=NS(stamp=_stamp(0.0)), position=[0.1]), 0.0,
                     0.0)
    out = layer.on_message("/odom", odom(0.0), 0.0, 0.0)
    assert out.kind is ProblemKind.INVALID
    assert out.reason.startswith("input steering_angle (/steering_angle position[1]): cannot "
                                 "read it: list index out of range")
    layer.on_message("/steering_angle", NS(header=NS(stamp=_stamp(0.0)), position=[0.1, 0.2]),
                     0.0, 0.0)
    assert layer.on_message("/odom", odom(0.0), 0.0, 0.0).steering_angle == 0.2


def _imu(t, r=0.3, a_y=6.0, a_x=-1.5):
    return NS(header=NS(stamp=_stamp(t)), angular_velocity=NS(z=r),
              linear_acceleration=NS(x=a_x, y=a_y))


def test_longitudinal_acceleration_is_read_from_the_imu_of_the_profiles_that_have_one():
    for name in PROFILE_NAMES:
        config = _layer(name).config
        a_x, a_y = (config.spec(q) for q in (Quantity.LONGITUDINAL_ACCELERATION,
                                             Quantity.LATERAL_ACCELERATION))
        if a_y is None or a_y.type != "sensor_msgs/msg/Imu":
            assert a_x is None, name
            continue
        assert (a_x.topic, a_x.type, a_x.field, a_x.stamp) == \
            (a_y.topic, a_y.type, "linear_acceleration.x", "header.stamp"), name
        assert "not corrected for pitch and grade" in config.note, name
    assert sorted(_layer("odometry+imu").topics()) == ["/imu", "/odom", "/steering_angle"]


def test_longitudinal_acceleration_reaches_the_estimator_at_the_cg_and_nan_is_not_invalid():
    calls = []

    def estimator(delta, vx, r, a_y, t, *, longitudinal_acceleration=math.nan):
        calls.append(longitudinal_acceleration)
        return 0.03, 0.01

    settings = profile_settings("odometry+imu")
    settings.update({"imu_offset_x": 0.5, "imu_offset_y": 0.2})
    layer = InputLayer(config_from_settings("odometry+imu", settings), estimator, "ekf")
    layer.on_message("/steering_angle", NS(data=0.05), 0.0, 2.0)
    layer.on_message("/odom", odom(2.0, vx=15.0), 0.0, 2.0)
    layer.on_message("/imu", _imu(2.0, r=0.3), 0.0, 2.0)
    out = layer.on_message("/imu", _imu(2.1, r=0.4), 0.1, 2.1)  # r' = 1 rad/s^2
    expected = -1.5 + 1.0 * 0.2 + 0.4 ** 2 * 0.5  # a_x + r' y + r^2 x
    assert out.longitudinal_acceleration == pytest.approx(expected)
    assert calls[-1] == pytest.approx(expected) and "not used" not in out.reason
    for bad, why in ((math.nan, "value nan"), (math.inf, "value inf")):
        out = layer.on_message("/imu", _imu(2.2, a_x=bad), 0.2, 2.2)
        assert isinstance(out, Reading), bad  # optional: never INVALID
        assert math.isnan(out.longitudinal_acceleration) and math.isnan(calls[-1])
        assert out.reason.endswith("; input longitudinal_acceleration (/imu "
                                   f"linear_acceleration.x) not used: {why}")
    no_field = NS(header=NS(stamp=_stamp(2.3)), angular_velocity=NS(z=0.3),
                  linear_acceleration=NS(y=6.0))
    out = layer.on_message("/imu", no_field, 0.3, 2.3)
    assert isinstance(out, Reading) and math.isnan(calls[-1])
    assert "not used: cannot read it" in out.reason
    out = layer.on_message("/imu", _imu(2.4, a_y=math.nan), 0.4, 2.4)  # a_y is not optional
    assert out.kind is ProblemKind.INVALID and "lateral_acceleration" in out.reason
    settings["longitudinal_acceleration.topic"] = ""  # turned off: NaN, no reason
    off = InputLayer(config_from_settings("odometry+imu", settings), estimator)
    off.on_message("/steering_angle", NS(data=0.05), 0.0, 2.0)
    off.on_message("/odom", odom(2.0, vx=15.0), 0.0, 2.0)
    out = off.on_message("/imu", _imu(2.0), 0.0, 2.0)
    assert math.isnan(out.longitudinal_acceleration) and "not used" not in out.reason
    # the field is last and optional: older positional constructors keep working
    assert math.isnan(Reading(0.0, 0.0, 20.0, 0.0, 0.0, 0.0, math.nan, math.nan,
                              "").longitudinal_acceleration)


def test_a_late_or_missing_longitudinal_acceleration_is_not_measured_not_stale():
    """a_x is optional: an IMU topic that never carries it (or falls silent) leaves the reading
    without a_x, said in the reason, while a late required input is still STALE."""
    settings = profile_settings("odometry+imu")
    settings["longitudinal_acceleration.topic"] = "/imu_ax"  # nobody publishes it
    layer = InputLayer(config_from_settings("odometry+imu", settings), None)
    layer.on_message("/steering_angle", NS(data=0.05), 0.0, 2.0)
    layer.on_message("/odom", odom(2.0, vx=15.0), 0.0, 2.0)
    out = layer.on_message("/imu", _imu(2.0), 0.0, 2.0)
    assert isinstance(out, Reading) and math.isnan(out.longitudinal_acceleration)
    assert "input longitudinal_acceleration (/imu_ax linear_acceleration.x) not used: late: " \
           "none received yet" in out.reason
    layer.on_message("/imu_ax", _imu(2.1, a_x=-1.0), 0.1, 2.1)
    layer.on_message("/odom", odom(2.1, vx=15.0), 0.1, 2.1)
    out = layer.on_message("/imu", _imu(2.1), 0.1, 2.1)
    assert out.longitudinal_acceleration == pytest.approx(-1.0) and "not used" not in out.reason
    layer.on_message("/steering_angle", NS(data=0.05), 2.0, 4.0)
    layer.on_message("/odom", odom(4.0, vx=15.0), 2.0, 4.0)
    out = layer.on_message("/imu", _imu(4.0), 2.0, 4.0)  # a_x silent for 1.9 s > its timeout
    assert isinstance(out, Reading) and math.isnan(out.longitudinal_acceleration)
    assert "not used: late: last received 1.90 s ago" in out.reason
    out = layer.on_message("/imu", _imu(5.0), 3.0, 5.0)  # the speed is late now: STALE
    assert out.kind is ProblemKind.STALE and "longitudinal_speed" in out.reason
    assert "longitudinal_acceleration" not in out.reason
