"""rosbag2-style MCAP logs of another stack for the fleet tests: a simulated car's sensors.

``write_stack_log`` simulates the core model (``VehicleSimulator``, a ramp steer at 20 m/s) and
writes what the car publishes (``CarSensors``, twist at the centre of gravity, small noise) as
the ``odometry+imu`` profile expects it: ``/odom`` nav_msgs/Odometry, ``/imu`` sensor_msgs/Imu,
``/steering_angle`` std_msgs/Float64, 100 Hz, with one 0.8 s gap of every topic. It is written as
rosbag2 writes: the mcap library directly (no vehstab metadata), profile ``ros2``, schemas
``ros2msg`` (the definitions rosbags generates), messages ``cdr`` serialised by rosbags'
typestore -- independent of the mcap-ros2-support decoder the scan reads with.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.writer import Writer
from rosbags.typesys import Stores, get_typestore

from vehstab_core.sim import CarSensorOptions, CarSensors, SimulationOptions, VehicleSimulator
from vehstab_core.sim.manoeuvres import RampSteer

ODOM, IMU, FLOAT64 = "nav_msgs/msg/Odometry", "sensor_msgs/msg/Imu", "std_msgs/msg/Float64"
TOPICS = {"/odom": ODOM, "/imu": IMU, "/steering_angle": FLOAT64}
T0 = 200.0
"""Time of the first sample [s] (header stamps; log times are 0.2-1 ms later)."""


@functools.lru_cache(maxsize=1)
def store():
    return get_typestore(Stores.ROS2_KILTED)


@dataclass(frozen=True)
class StackRun:
    """What was simulated: per IMU message its stamp [s] and the true beta [rad]."""

    stamp: np.ndarray
    true_sideslip_angle: np.ndarray


def _time(ts, t: float):
    ns = int(round(t * 1e9))
    return ts.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(ts, t: float, frame: str):
    return ts.types["std_msgs/msg/Header"](stamp=_time(ts, t), frame_id=frame)


def _vec(ts, x=0.0, y=0.0, z=0.0):
    return ts.types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def _odom(ts, t: float, vx: float, vy: float, r: float):
    g = ts.types
    pose = g["geometry_msgs/msg/PoseWithCovariance"](
        pose=g["geometry_msgs/msg/Pose"](position=g["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                                         orientation=g["geometry_msgs/msg/Quaternion"](
                                             x=0.0, y=0.0, z=0.0, w=1.0)),
        covariance=np.zeros(36))
    twist = g["geometry_msgs/msg/TwistWithCovariance"](
        twist=g["geometry_msgs/msg/Twist"](linear=_vec(ts, vx, vy), angular=_vec(ts, z=r)),
        covariance=np.zeros(36))
    return g[ODOM](header=_header(ts, t, "odom"), child_frame_id="base_link", pose=pose,
                   twist=twist)


def _imu(ts, t: float, r: float, ay: float):
    g = ts.types
    return g[IMU](header=_header(ts, t, "base_link"),
                  orientation=g["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                  orientation_covariance=np.zeros(9), angular_velocity=_vec(ts, z=r),
                  angular_velocity_covariance=np.zeros(9),
                  linear_acceleration=_vec(ts, y=ay), linear_acceleration_covariance=np.zeros(9))


def simulate(params, n: int = 400, seed: int = 0):
    """(time [s], CarSignals, true beta) of n samples at 100 Hz from T0, a gap of 0.8 s after
    the 250th."""
    sim = VehicleSimulator(params, SimulationOptions(step=0.01), start_time=T0)
    sensors = CarSensors(params, CarSensorOptions(
        at_rear_axle=False, speed_stddev=0.02, lateral_velocity_stddev=0.005,
        yaw_rate_stddev=0.002, lateral_acceleration_stddev=0.05, steering_stddev=0.0005,
        seed=seed))
    ramp = RampSteer(speed=20.0, mu=0.3, start_time=T0 + 0.5, rate=0.012,
                     max_steering_angle=0.035)
    out = []
    for k in range(n):
        s = sim.step(ramp)
        if 250 <= k < 330:
            continue  # every topic silent for 0.8 s (the layer goes STALE, the filter resets)
        out.append((s.time, sensors.signals(s), s.true_sideslip_angle))
    return out


def write_stack_log(path: Path, params, n: int = 400, seed: int = 0, topics=TOPICS,
                    float_type: str = FLOAT64, nan_steering_at: int | None = 120,
                    chunk_size: int = 1024 * 1024) -> StackRun:
    """The log at ``path`` with ``topics`` (a subset of :data:`TOPICS`; ``float_type``: the
    steering topic's type as written, std_msgs/msg/Float32 for a wrong one); the steering
    message of sample ``nan_steering_at`` is NaN (an INVALID input); chunks of about
    ``chunk_size`` bytes."""
    ts = store()
    types = {**topics}
    if "/steering_angle" in types:
        types["/steering_angle"] = float_type
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=chunk_size)
        w.start(profile="ros2", library="rosbag2 (test)")
        channels = {}
        for topic, ty in types.items():
            text = ts.generate_msgdef(ty, ros_version=2)[0]
            sid = w.register_schema(ty, "ros2msg", text.encode())
            channels[topic] = w.register_channel(topic, "cdr", sid,
                                                 {"offered_qos_profiles": ""})
        stamps, truth = [], []
        for k, (t, c, beta) in enumerate(simulate(params, n, seed)):
            delta = float("nan") if k == nan_steering_at else c.steering_angle
            msgs = {"/steering_angle": (ts.types[float_type](data=delta), 0.0002),
                    "/odom": (_odom(ts, t, c.longitudinal_speed, c.lateral_velocity,
                                    c.odometry_yaw_rate), 0.0005),
                    "/imu": (_imu(ts, t, c.imu_yaw_rate, c.lateral_acceleration), 0.001)}
            for topic, (msg, latency) in msgs.items():
                if topic in channels:
                    ns = int(round((t + latency) * 1e9))
                    w.add_message(channels[topic], ns, bytes(ts.serialize_cdr(msg, types[topic])),
                                  ns)
            stamps.append(t)
            truth.append(beta)
        w.finish()
    return StackRun(np.array(stamps), np.array(truth))


def decoded(path: Path):
    """(topic, log time [s], message) of every message in log-time order, decoded by rosbags
    (the reference path's decoder)."""
    from mcap.reader import make_reader

    ts = store()
    out = []
    with open(path, "rb") as fh:
        for schema, channel, m in make_reader(fh).iter_messages(log_time_order=True):
            out.append((channel.topic, m.log_time * 1e-9,
                        ts.deserialize_cdr(m.data, schema.name)))
    return out
