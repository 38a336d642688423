"""The estimator node over real DDS: a simulated car's sensor topics in, VehicleState with an
estimated beta out (issue 15, section 2); NaN input and a wrong field path (issue 11's rules)."""
from __future__ import annotations

import math
import secrets

import pytest

pytestmark = [pytest.mark.ros]

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from vehstab_msgs.msg import VehicleState  # noqa: E402
from vehstab_ros.messages import seconds_to_stamp  # noqa: E402
from vehstab_ros.qos import control_loop_qos  # noqa: E402

from log_nodes import p  # noqa: E402


def _estimator_args(ns: str, **inputs) -> list[str]:
    args: list[str] = []
    for quantity, topic in (("longitudinal_speed", "odom"), ("lateral_velocity", "odom"),
                            ("yaw_rate", "imu"), ("lateral_acceleration", "imu"),
                            ("longitudinal_acceleration", "imu"),
                            ("steering_angle", "steering_angle")):
        args += p(f"inputs.{quantity}.topic", f"{ns}/{topic}")
    for key, value in inputs.items():
        args += p(f"inputs.{key}", value)
    # in namespace ns: its states on <ns>/vehstab/state; /diagnostics remapped into it
    return [*args, "-r", f"__ns:={ns}", "-r", f"/diagnostics:={ns}/diagnostics",
            *p("diagnostics_period", 0.1)]


def test_simulated_car_to_estimated_states(probe, processes):
    """simulator (outputs both) -> Odometry + Imu + steering -> estimator: one state per IMU
    message, on the IMU's stamp, with a finite beta close to the simulator's true one."""
    ns = f"/e{secrets.token_hex(4)}"
    probe.subscribe(VehicleState, f"{ns}/vehstab/state")
    probe.subscribe(VehicleState, f"{ns}/true_state")
    estimated, true = probe.received[f"{ns}/vehstab/state"], probe.received[f"{ns}/true_state"]
    est = processes("estimator", *_estimator_args(ns))
    assert probe.until(lambda: probe.node.count_publishers(f"{ns}/vehstab/state") >= 1, 30.0), est.output
    # the simulator in the same namespace (<ns>/odom, <ns>/imu, ...), its own VehicleState
    # remapped out of the estimator's way
    sim = processes("simulator", *p("outputs", "both"), "-r", f"__ns:={ns}",
                    "-r", f"vehstab/state:={ns}/true_state",
                    *p("publish_clock", False),
                    *p("manoeuvre.type", "step_steer"),
                    *p("manoeuvre.steering_angle", 0.02),
                    *p("manoeuvre.start_time", 0.2),
                    *p("manoeuvre.rise_time", 0.2), *p("duration", 2.0),
                    *p("wait_for_subscribers", 2), *p("real_time_factor", 2.0))
    assert probe.until(lambda: len(true) >= 201, 60.0), sim.output
    assert sim.wait(30.0) == 0, sim.output
    assert probe.until(lambda: len(estimated) >= 195, 20.0), (len(estimated), est.output)
    by_stamp = {(s.header.stamp.sec, s.header.stamp.nanosec): s for s in true}
    errors, sigmas = [], []
    for state in estimated:
        truth = by_stamp[(state.header.stamp.sec, state.header.stamp.nanosec)]
        assert math.isfinite(state.sideslip_angle) and state.sideslip_angle_stddev > 0
        assert state.longitudinal_speed == pytest.approx(truth.longitudinal_speed)
        if truth.header.stamp.sec >= 1:  # after the step: the filter has converged
            errors.append(abs(state.sideslip_angle - truth.sideslip_angle))
            sigmas.append(state.sideslip_angle_stddev)
    peak = max(abs(s.sideslip_angle) for s in true)
    assert peak > 0.01 and len(errors) >= 90  # a manoeuvre that moves beta
    assert max(errors) < 0.1 * peak, (max(errors), peak)
    assert max(errors) < 3 * max(sigmas)
    assert est.stop() == 0, est.output


def _diagnostic(probe, topic: str, accept, timeout: float = 20.0) -> DiagnosticStatus:
    found: list[DiagnosticStatus] = []

    def check() -> bool:
        found.extend(s for a in probe.received[topic] for s in a.status if accept(s))
        return bool(found)

    assert probe.until(check, timeout), [s.message for a in probe.received[topic][-3:]
                                         for s in a.status]
    return found[0]


def test_nan_input_publishes_an_invalid_state_and_names_the_input(probe, processes):
    ns = f"/e{secrets.token_hex(4)}"
    probe.subscribe(VehicleState, f"{ns}/vehstab/state")
    probe.subscribe(DiagnosticArray, f"{ns}/diagnostics")
    states = probe.received[f"{ns}/vehstab/state"]
    est = processes("estimator", *_estimator_args(ns))
    qos = control_loop_qos("reliable", 10)
    odom = probe.node.create_publisher(Odometry, f"{ns}/odom", qos)
    imu = probe.node.create_publisher(Imu, f"{ns}/imu", qos)
    steering = probe.node.create_publisher(Float64, f"{ns}/steering_angle", qos)
    assert probe.until(lambda: imu.get_subscription_count() >= 1, 30.0), est.output
    stamps: list[tuple[int, int]] = []

    def publish(r: float, a_x: float = -2.0) -> None:
        t = 1.0 + 0.01 * len(stamps)
        stamp = seconds_to_stamp(t)
        stamps.append((stamp.sec, stamp.nanosec))
        steering.publish(Float64(data=0.01))
        o = Odometry()
        o.header.stamp = seconds_to_stamp(t)
        o.twist.twist.linear.x = 20.0
        odom.publish(o)
        m = Imu()
        m.header.stamp = seconds_to_stamp(t)
        m.angular_velocity.z, m.linear_acceleration.y = r, 20.0 * r
        m.linear_acceleration.x = a_x
        imu.publish(m)

    def until_state(r: float, accept, a_x: float = -2.0) -> VehicleState:
        seen = len(states)

        def check() -> bool:
            publish(r, a_x)
            return any(accept(s) for s in states[seen:])
        assert probe.until(check, 20.0), est.output
        return next(s for s in states[seen:] if accept(s))

    good = until_state(0.1, lambda s: math.isfinite(s.longitudinal_acceleration))
    # stamped with its IMU message's stamp; the Imu's a_x passed to the filter and published
    assert (good.header.stamp.sec, good.header.stamp.nanosec) in stamps
    assert math.isfinite(good.sideslip_angle) and math.isfinite(good.sideslip_angle_stddev)
    assert good.longitudinal_acceleration == -2.0
    # NaN on the optional a_x is not INVALID: the filter falls back on dV_x/dt (0 here)
    fallback = until_state(0.1, lambda s: s.longitudinal_acceleration == 0.0, a_x=math.nan)
    assert math.isfinite(fallback.sideslip_angle)
    bad = until_state(math.nan, lambda s: math.isnan(s.sideslip_angle))
    assert math.isnan(bad.yaw_rate) and math.isnan(bad.sideslip_angle_stddev)
    status = _diagnostic(probe, f"{ns}/diagnostics",
                         lambda s: s.level == DiagnosticStatus.ERROR)
    assert status.message == f"INVALID: input yaw_rate ({ns}/imu angular_velocity.z): value nan"
    # through the one diagnostics helper: "<node name>: <task>", the preset as hardware_id
    assert (status.name, status.hardware_id) == ("estimator: sideslip estimator",
                                                 "vehstab preset vehicle")
    until_state(0.1, lambda s: math.isfinite(s.sideslip_angle))  # and back
    assert est.stop() == 0, est.output


@pytest.mark.parametrize("args, message", [
    (p("inputs.yaw_rate.field", "angular_velocity.w"),
     "parameter inputs.yaw_rate.field: 'angular_velocity.w' at"),
    (p("inputs.profile", "vehstab"),
     "parameter inputs.profile: vehstab carries beta already"),
])
def test_a_wrong_configuration_is_refused_at_start(processes, args, message):
    est = processes("estimator", *args)
    assert est.wait(30.0) == 2, est.output
    assert f"estimator: invalid parameter: {message}" in est.output
    assert "Traceback" not in est.output
