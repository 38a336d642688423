"""The monitor on a stack's standard topics (issue 11) over real DDS.

nav_msgs/Odometry, sensor_msgs/Imu and a steering angle in sensor_msgs/JointState (a type no
line of vehstab names: it is resolved by name and its field path checked at start), and the
Autoware and Ackermann profiles with the test-only interface packages of test/interfaces/,
built once per session by colcon outside install/ (cached by the hash of their sources).
"""
from __future__ import annotations

import ctypes
import hashlib
import math
import os
import secrets
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros]

from geometry_msgs.msg import Vector3  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from vehstab_core.inputs import config_from_settings, profile_settings  # noqa: E402
from vehstab_core.model.params import load_preset  # noqa: E402
from vehstab_core.region.assess import Level, assess  # noqa: E402
from vehstab_core.region.table import load_region  # noqa: E402
from vehstab_msgs.msg import StabilityStatus  # noqa: E402
from vehstab_ros.inputs import check_types  # noqa: E402
from vehstab_ros.messages import seconds_to_stamp  # noqa: E402
from vehstab_ros.qos import control_loop_qos  # noqa: E402
from vehstab_ros.settings import SettingsError  # noqa: E402

from log_nodes import p  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
INTERFACES = REPO / "test" / "interfaces"
WHEEL_INCLUDE_DIRS = REPO / "src" / "vehstab_msgs" / "cmake" / "wheel_include_dirs.cmake"
PRESET = load_preset(REPO / "config" / "vehicle.yaml")


# ---- fixtures --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def region_path(tmp_path_factory) -> Path:
    from region_fixtures import region_for

    return region_for("vehicle", tmp_path_factory.mktemp("region")).path


def _sources_hash() -> str:
    h = hashlib.sha256(sys.executable.encode())
    for path in sorted(INTERFACES.rglob("*")):
        if path.is_file():
            h.update(str(path.relative_to(INTERFACES)).encode() + path.read_bytes())
    h.update(WHEEL_INCLUDE_DIRS.read_bytes())  # included by their CMakeLists.txt
    return h.hexdigest()[:16]


def _colcon_build(prefix: Path) -> None:
    """colcon build of test/interfaces into ``prefix`` (as scripts/setup.sh builds vehstab_msgs:
    a clean environment with only .venv as the underlay)."""
    venv = Path(sys.prefix)
    clean = {k: v for k, v in os.environ.items() if k not in {
        "AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH",
        "LD_LIBRARY_PATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE", "ROS_DISTRO"}}
    work = prefix.parent / f"{prefix.name}.work"
    shutil.rmtree(work, ignore_errors=True)
    cmd = ["bash", "-c", '. "$1/local_setup.sh" && shift && exec "$@"', "_", str(venv),
           "colcon", "--log-base", str(work / "log"), "build", "--base-paths", str(INTERFACES),
           "--build-base", str(work / "build"), "--install-base", str(work / "install"),
           "--merge-install", "--cmake-args", f"-DPython3_EXECUTABLE={venv}/bin/python",
           "-DBUILD_TESTING=OFF"]
    done = subprocess.run(cmd, env=clean, capture_output=True, text=True, timeout=900)
    if done.returncode != 0:
        pytest.fail(f"colcon build of test/interfaces failed:\n{done.stdout}\n{done.stderr}")
    (work / "install").rename(prefix)  # atomic: a half-built prefix is never used
    shutil.rmtree(work, ignore_errors=True)


@pytest.fixture(scope="session")
def interfaces(tmp_path_factory) -> dict[str, str]:
    """The test-only packages, importable here and in subprocesses; returns the env to add.

    Built once into ``$VEHSTAB_TEST_INTERFACES_CACHE`` (default ~/.cache/vehstab/
    test-interfaces) under the hash of their sources, never into install/.
    """
    root = Path(os.environ.get("VEHSTAB_TEST_INTERFACES_CACHE")
                or Path.home() / ".cache" / "vehstab" / "test-interfaces")
    root.mkdir(parents=True, exist_ok=True)
    prefix = root / _sources_hash()
    if not prefix.exists():
        _colcon_build(prefix)
    lib = prefix / "lib"
    site = prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" \
        / "site-packages"
    env = {"LD_LIBRARY_PATH": f"{lib}:{os.environ.get('LD_LIBRARY_PATH', '')}",
           "PYTHONPATH": f"{site}:{os.environ.get('PYTHONPATH', '')}",
           "AMENT_PREFIX_PATH": f"{prefix}:{os.environ.get('AMENT_PREFIX_PATH', '')}"}
    # In this process: the loader read LD_LIBRARY_PATH at start, so load the libraries by path
    # (the C generator first, the Python one last); rosidl finds type supports via the variable.
    os.environ.update(env)
    sys.path.insert(0, str(site))
    for so in sorted(lib.glob("lib*.so"), key=lambda s: ("generator_c" not in s.name,
                                                         "generator_py" in s.name, s.name)):
        ctypes.CDLL(str(so), mode=ctypes.RTLD_GLOBAL)
    return {**os.environ, **env}


# ---- helpers -----------------------------------------------------------------------------------

def _remapped(profile: str, ns: str, **extra) -> list[str]:
    """Parameters: the profile, each of its topics moved under ``ns``, and ``extra``."""
    args = p("inputs.profile", profile)
    for key, value in profile_settings(profile).items():
        if key.endswith(".topic") and value:
            args += p(f"inputs.{key}", ns + value)
    for key, value in extra.items():
        args += p(f"inputs.{key}", value)
    return args


def _monitor_args(ns: str, region: Path) -> list[str]:
    """The monitor in namespace ``ns`` (status on <ns>/vehstab/stability; /diagnostics remapped
    into it); its inputs are the absolute topics of :func:`_remapped`."""
    return ["-r", f"__ns:={ns}", "-r", f"/diagnostics:={ns}/diagnostics",
            *p("region_file", region), *p("hold_time", 0.0)]


def _odom(t: float, vx: float, vy: float, r: float) -> Odometry:
    msg = Odometry()
    msg.header.stamp = seconds_to_stamp(t)
    msg.child_frame_id = "base_link"
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z = vx, vy, r
    return msg


def _imu(t: float, r: float, a_y: float) -> Imu:
    msg = Imu()
    msg.header.stamp = seconds_to_stamp(t)
    msg.angular_velocity = Vector3(z=r)
    msg.linear_acceleration = Vector3(y=a_y)
    return msg


def _until_status(probe, statuses, publish, accept, timeout=30.0):
    """Publish (``publish()``) until a status that ``accept`` takes arrives after this call;
    return it."""
    found, seen, last = [], [len(statuses)], [0.0]

    def check() -> bool:
        found.extend(s for s in statuses[seen[0]:] if accept(s))
        seen[0] = len(statuses)
        if found:
            return True
        if time.monotonic() - last[0] > 0.02:  # about 50 Hz: a stream, not a flood
            last[0] = time.monotonic()
            publish()
        return False

    assert probe.until(check, timeout), [s.reason for s in statuses[-5:]]
    return found[0]


def _expected(region, delta, vx, beta, r):
    return assess(region, delta, vx, beta, r, math.nan)


# ---- tests -------------------------------------------------------------------------------------

def test_odometry_imu_and_a_joint_state_steering(probe, processes, region_path):
    ns = f"/t{secrets.token_hex(4)}"
    # the steering angle as the hand-wheel angle in position[1] of a JointState, ratio 15
    monitor = processes("monitor", *_monitor_args(ns, region_path), *_remapped(
        "odometry+imu", ns, **{"steering_angle.topic": f"{ns}/joints",
                               "steering_angle.type": "sensor_msgs/msg/JointState",
                               "steering_angle.field": "position[1]",
                               "steering_angle.stamp": "header.stamp",
                               "steering_angle.ratio": 15.0,
                               "longitudinal_speed.timeout": 0.3,
                               "lateral_velocity.timeout": 0.3}),
                        # and QoS through rclpy's QoSOverridingOptions (issue 11, section 2)
                        *p(f"qos_overrides.{ns}/vehstab/stability.publisher.reliability",
                           "best_effort"))
    probe.subscribe(StabilityStatus, f"{ns}/vehstab/stability", reliability="best_effort")
    statuses = probe.received[f"{ns}/vehstab/stability"]
    qos = control_loop_qos("reliable", 10)
    odom = probe.node.create_publisher(Odometry, f"{ns}/odom", qos)
    imu = probe.node.create_publisher(Imu, f"{ns}/imu", control_loop_qos("best_effort", 10))
    joints = probe.node.create_publisher(JointState, f"{ns}/joints", qos)
    delta, vx, vy, r = 0.02, 20.0, -0.3, 0.1

    def publish_all(r_imu=r, with_odom=True):
        js = JointState(name=["wheel", "steering"], position=[0.0, 15.0 * delta])
        js.header.stamp = seconds_to_stamp(1.0)
        joints.publish(js)
        if with_odom:
            odom.publish(_odom(1.0, vx, vy, 0.0))
        imu.publish(_imu(1.0, r_imu, 3.0))

    first = _until_status(probe, statuses, publish_all, lambda s: s.level != Level.STALE)
    status_qos = probe.node.get_publishers_info_by_topic(
        f"{ns}/vehstab/stability")[0].qos_profile
    assert status_qos.reliability == ReliabilityPolicy.BEST_EFFORT  # default: reliable
    region = load_region(region_path, PRESET.hash)
    want = _expected(region, delta, vx, math.atan2(vy, vx), r)  # yaw rate from the IMU
    assert first.level == int(want.level), (first.reason, want.reason)
    assert first.critical_steering_angle_left == pytest.approx(want.critical_steering_angle_left)
    assert f"beta from v_y ({ns}/odom twist.twist.linear.y) moved to the CG by x_cg 0 m " \
           "(no estimator available)" in first.reason
    # NaN in a used field: INVALID naming the input
    bad = _until_status(probe, statuses, lambda: publish_all(r_imu=math.nan),
                        lambda s: s.level == Level.INVALID)
    assert bad.reason == f"input yaw_rate ({ns}/imu angular_velocity.z): value nan"
    # the odometry stops: STALE naming it, while the IMU (the trigger) goes on
    late = _until_status(probe, statuses, lambda: publish_all(with_odom=False),
                         lambda s: s.level == Level.STALE and "is late" in s.reason)
    assert f"input longitudinal_speed ({ns}/odom twist.twist.linear.x) is late" in late.reason
    assert "yaw_rate" not in late.reason and "steering_angle" not in late.reason
    assert monitor.stop() == 0, monitor.output


@pytest.mark.parametrize("changes, message", [
    ({"steering_angle.type": "sensor_msgs/msg/JointState", "steering_angle.field": "position.x"}, r"steering_angle\.field: 'position\.x' at "
     r"'position\.x': position is a sequence<double>: give an index"),
    ({"steering_angle.type": "std_msgs/msg/Float46"}, r"steering_angle\.type: message type "
     r"std_msgs/msg/Float46 is not installed"),
    ({"lateral_velocity.field": "child_frame_id"}, r"lateral_velocity\.field: 'child_frame_id' "
     r"of nav_msgs/msg/Odometry is a string, not a number"),
    ({"yaw_rate.stamp": "header.frame_id"}, r"yaw_rate\.stamp: 'header\.frame_id' of "
     r"sensor_msgs/msg/Imu is a string, not a builtin_interfaces/Time"),
    ({"yaw_rate.field": "angular_velocity.w"}, r"yaw_rate\.field: .* geometry_msgs/Vector3 has "
     r"no field 'w' \(fields: x, y, z\)"),
])
def test_wrong_types_and_paths_are_refused_naming_the_parameter(changes, message):
    settings = {**profile_settings("odometry+imu"), **changes}
    with pytest.raises(SettingsError, match=r"^parameter inputs\." + message):
        check_types(config_from_settings("odometry+imu", settings))


def test_the_monitor_refuses_a_wrong_field_path_at_start(processes, region_path):
    monitor = processes("monitor", *_monitor_args("/x", region_path),
                        *_remapped("odometry", "/x", **{"yaw_rate.field": "twist.angular.z"}))
    assert monitor.wait(30.0) == 2, monitor.output
    assert "invalid parameter: parameter inputs.yaw_rate.field: 'twist.angular.z' " \
           "at 'twist.angular'" in monitor.output
    assert "Traceback" not in monitor.output


def test_autoware_profile(probe, processes, region_path, interfaces):
    from autoware_vehicle_msgs.msg import SteeringReport, VelocityReport

    ns = f"/t{secrets.token_hex(4)}"
    monitor = processes("monitor", *_monitor_args(ns, region_path), *_remapped("autoware", ns),
                        env=interfaces)
    probe.subscribe(StabilityStatus, f"{ns}/vehstab/stability")
    statuses = probe.received[f"{ns}/vehstab/stability"]
    qos = control_loop_qos("reliable", 10)
    kin = probe.node.create_publisher(Odometry, f"{ns}/localization/kinematic_state", qos)
    vel = probe.node.create_publisher(VelocityReport, f"{ns}/vehicle/status/velocity_status", qos)
    steer = probe.node.create_publisher(SteeringReport, f"{ns}/vehicle/status/steering_status",
                                        qos)
    imu = probe.node.create_publisher(Imu, f"{ns}/sensing/imu/imu_data", qos)
    delta, vx, vy_rear, r = 0.01, 20.0, -0.25, 0.08

    def publish_all():
        report = VelocityReport(longitudinal_velocity=vx, lateral_velocity=vy_rear,
                                heading_rate=r)
        report.header.stamp = seconds_to_stamp(2.0)
        vel.publish(report)
        steer.publish(SteeringReport(stamp=seconds_to_stamp(2.0), steering_tire_angle=delta))
        imu.publish(_imu(2.0, r, 1.0))
        kin.publish(_odom(2.0, vx, 0.0, r))

    first = _until_status(probe, statuses, publish_all, lambda s: s.level != Level.STALE)
    l_r = PRESET.model.vehicle.rear_axle_distance  # base_link at the rear axle
    f32 = lambda x: float(ctypes.c_float(x).value)  # noqa: E731  the reports are float32
    want = _expected(load_region(region_path, PRESET.hash), f32(delta), vx,
                     math.atan2(f32(vy_rear) + l_r * r, vx), r)
    assert first.level == int(want.level), (first.reason, want.reason)
    assert first.critical_steering_angle_left == pytest.approx(want.critical_steering_angle_left)
    assert f"lateral_velocity) moved to the CG by x_cg {l_r:g} m" in first.reason
    assert first.source_stamp == seconds_to_stamp(2.0)  # the kinematic state's header stamp
    assert monitor.stop() == 0, monitor.output


def test_ackermann_profile_says_the_steering_is_a_command(probe, processes, region_path,
                                                          interfaces):
    from ackermann_msgs.msg import AckermannDriveStamped

    ns = f"/t{secrets.token_hex(4)}"
    monitor = processes("monitor", *_monitor_args(ns, region_path),
                        *_remapped("ackermann+odometry", ns),
                        env=interfaces)
    probe.subscribe(StabilityStatus, f"{ns}/vehstab/stability")
    statuses = probe.received[f"{ns}/vehstab/stability"]
    qos = control_loop_qos("reliable", 10)
    drive = probe.node.create_publisher(AckermannDriveStamped, f"{ns}/drive", qos)
    odom = probe.node.create_publisher(Odometry, f"{ns}/odom", qos)

    def publish_all():
        cmd = AckermannDriveStamped()
        cmd.header.stamp = seconds_to_stamp(3.0)
        cmd.drive.steering_angle, cmd.drive.speed = 0.015, 20.0
        drive.publish(cmd)
        odom.publish(_odom(3.0, 20.0, 0.0, 0.05))

    first = _until_status(probe, statuses, publish_all, lambda s: s.level != Level.STALE)
    assert f"steering_angle is a command ({ns}/drive drive.steering_angle), not a " \
           "measurement" in first.reason
    assert first.level in (Level.STABLE, Level.LOW_MARGIN), first.reason
    assert monitor.stop() == 0, monitor.output


# ---- docs/integration: the parameter files and the listener ------------------------------------

DOCS = REPO / "docs" / "integration"


@pytest.mark.parametrize("name", ["autoware", "odometry_imu", "ackermann"])
def test_the_integration_parameter_files_configure_their_profile(name, interfaces):
    import yaml

    from vehstab_ros.settings import flatten

    doc = yaml.safe_load((DOCS / f"{name}.yaml").read_text())
    flat = flatten(doc["/**/monitor"]["ros__parameters"])
    given = {k[len("inputs."):]: v for k, v in flat.items() if k.startswith("inputs.")}
    profile = given.pop("profile")
    settings = profile_settings(profile, PRESET.model.vehicle.rear_axle_distance)
    assert set(given) <= set(settings), set(given) - set(settings)  # no misspelt key
    config = config_from_settings(profile, {**settings, **given})
    assert set(check_types(config)) == set(config.topics())


def test_every_input_parameter_is_documented():
    from vehstab_core.inputs import GLOBAL_KEYS, INPUT_KEYS, Quantity

    doc = (REPO / "docs" / "config.md").read_text()
    names = ["inputs.profile"] + [f"inputs.<q>.{k}" for k in INPUT_KEYS] \
        + [f"inputs.{k}" for k in GLOBAL_KEYS]
    assert [n for n in names if f"`{n}`" not in doc] == []
    assert all(f"`{q.value}`" in doc for q in Quantity)


def test_the_stability_listener_example_reads_the_status(probe):
    ns = f"/t{secrets.token_hex(4)}"
    listener = subprocess.Popen(
        [sys.executable, str(DOCS / "stability_listener.py"), "--ros-args", "-r",
         f"/vehstab/stability:={ns}/vehstab/stability"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(listener.stdout), daemon=True)
    reader.start()
    wanted = ("UNSTABLE: test reason", "STABLE, steering margin 0.125 rad")
    try:
        pub = probe.node.create_publisher(StabilityStatus, f"{ns}/vehstab/stability",
                                          control_loop_qos("reliable", 10))
        assert probe.until(lambda: pub.get_subscription_count() >= 1, 30.0)
        pub.publish(StabilityStatus(level=StabilityStatus.UNSTABLE, reason="test reason"))
        pub.publish(StabilityStatus(level=StabilityStatus.STABLE, steering_margin=0.125))
        # acknowledged by DDS is not yet logged by the callback: wait for the log lines
        # themselves before the SIGINT, which would otherwise land inside the callback
        probe.until(lambda: all(any(w in line for line in lines) for w in wanted), 20.0)
    finally:
        listener.send_signal(subprocess.signal.SIGINT)
        listener.wait(timeout=15)
        reader.join(timeout=5)
        listener.stdout.close()
    out = "".join(lines)
    assert all(w in out for w in wanted), out
    assert listener.returncode == 0, out
    assert "Traceback" not in out, out


# ---- the simulator's car topics into the monitor -------------------------------------------------

def test_simulated_car_topics_through_the_odometry_imu_profile(probe, processes, region_path):
    """simulator (outputs both) -> Odometry at the rear axle + Imu + steering -> monitor: each
    status judges the same beta as the simulator's VehicleState of that stamp."""
    from vehstab_msgs.msg import VehicleState

    ns = f"/t{secrets.token_hex(4)}"
    l_r = PRESET.model.vehicle.rear_axle_distance
    probe.subscribe(StabilityStatus, f"{ns}/vehstab/stability")
    probe.subscribe(VehicleState, f"{ns}/vehstab/state")
    statuses = probe.received[f"{ns}/vehstab/stability"]
    states = probe.received[f"{ns}/vehstab/state"]
    monitor = processes("monitor", *_monitor_args(ns, region_path),
                        *_remapped("odometry+imu", ns, cg_offset_x=l_r))
    assert probe.until(lambda: probe.node.count_publishers(f"{ns}/vehstab/stability") >= 1,
                       30.0), monitor.output
    # the simulator in the same namespace: <ns>/vehstab/state, <ns>/odom, <ns>/imu, ...
    sim = processes("simulator", *p("outputs", "both"), "-r", f"__ns:={ns}",
                    *p("publish_clock", False),
                    *p("manoeuvre.type", "ramp_steer"),
                    *p("manoeuvre.start_time", 0.0),
                    *p("manoeuvre.rate", 0.02), *p("duration", 2.0),
                    *p("wait_for_subscribers", 1), *p("real_time_factor", 2.0))
    assert probe.until(lambda: len(states) >= 201, 60.0), sim.output
    assert sim.wait(30.0) == 0, sim.output
    assessed = lambda: [s for s in statuses if s.level != Level.STALE]  # noqa: E731
    assert probe.until(lambda: len(assessed()) >= 190, 20.0), (len(statuses), monitor.output)
    region = load_region(region_path, PRESET.hash)
    by_stamp = {(s.header.stamp.sec, s.header.stamp.nanosec): s for s in states}
    checked = 0
    for status in assessed()[::20]:
        state = by_stamp[(status.source_stamp.sec, status.source_stamp.nanosec)]
        want = assess(region, state.steering_angle, state.longitudinal_speed,
                      state.sideslip_angle, state.yaw_rate, math.nan)
        assert status.level == int(want.level), (status.reason, want.reason)
        for name in ("critical_steering_angle_left", "steering_margin", "basin_distance"):
            assert getattr(status, name) == pytest.approx(getattr(want, name), rel=1e-6,
                                                          abs=1e-9, nan_ok=True), name
        checked += 1
    assert checked >= 9
    assert "receipt time stamps " + f"{ns}/steering_angle" in assessed()[0].reason
    assert monitor.stop() == 0, monitor.output

