"""``estimator``: the sensors a car publishes in, ``VehicleState`` with an estimated beta out.

``ros2 run vehstab_ros estimator [--ros-args --params-file <share>/config/vehicle.yaml ...]``

* Inputs through the input layer (:mod:`vehstab_ros.inputs`, docs/integration.md):
  ``estimator.inputs.profile`` (default ``odometry+imu``: V_x from ``/odom``, yaw rate and
  lateral acceleration from ``/imu``, steering from ``/steering_angle``, the IMU the trigger);
  every ``estimator.inputs.*`` parameter as for the monitor; the profile's
  ``longitudinal_acceleration`` (the IMU's ``linear_acceleration.x``, not corrected for pitch or
  grade) is optional. Types and field paths are checked
  at start: a wrong one stops the node with exit status 2 naming the parameter. The profile's
  ``beta_source`` must be ``estimator`` and ``vehstab`` is refused (that message has beta).
* Per trigger message, one step of :class:`vehstab_core.estimation.estimator.SideslipEstimator`
  (the preset's model, settings ``estimator.<EstimatorSettings field>``) with delta, V_x, r,
  a_y and a_x as the layer delivers them (at the centre of gravity; a_y NaN when not
  configured: the filter then runs on the yaw rate alone, status ``predict_only``; a_x NaN when
  not configured or not finite: its combined-slip factors use the low-passed dV_x/dt), the
  same call as ``vehstab estimate`` makes per row.
* Publishes ``vehstab_msgs/VehicleState`` on ``vehstab/state`` (relative: ``/vehstab/state``
  in the default namespace; moved by ``-r __ns:=/car1``, remapped by ``-r vehstab/state:=/x``):
  stamp = the trigger input's stamp, ``sequence`` = the number of the trigger message (from 0),
  ``sideslip_angle`` and ``sideslip_angle_stddev`` the filter's beta and 1-sigma (the monitor
  turns the latter into a worst case), ``yaw_rate`` the filter's r, steering and V_x as read,
  ``friction_coefficient`` the friction input or NaN (unknown), ``longitudinal_acceleration``
  the a_x the filter's combined-slip factors used (the measured one, else the low-passed
  dV_x/dt; NaN at a reset, at low speed or on hold).
* A trigger with a non-finite used input (INVALID in the layer) publishes a VehicleState with
  NaN values (stamped with the node's clock), so a monitor downstream reports INVALID at once;
  a missing or late input (STALE) publishes nothing (the monitor's own timeout reports it).
  Both are counted and named in ``/diagnostics``.
* ``/diagnostics`` every ``estimator.diagnostics_period`` (:class:`vehstab_ros.diagnostics.Updater`,
  status ``<node name>: sideslip estimator``, hardware_id ``vehstab preset <preset>`` like the
  monitor's: the same vehicle): OK (filter ``ok``), WARN (the filter's ``predict_only``,
  ``hold``, ``low_speed``, ``reset``, ``clamped``), ERROR (an INVALID input), STALE (nothing
  yet, or a STALE input), with the counts per status.

Nothing numerical here: the layer and the filter are vehstab_core's.
"""
from __future__ import annotations

import math
import sys
from collections import Counter
from collections.abc import Sequence

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from vehstab_core.errors import ConfigError
from vehstab_core.estimation.presetfile import ZERO_ALLOWED
from vehstab_core.estimation.estimator import (EstimatorSettings, EstimatorSlot,
                                               EstimatorStatus, SideslipEstimator)
from vehstab_core.inputs import BetaSource, InputLayer, InputProblem, ProblemKind, Reading
from vehstab_msgs.msg import VehicleState

from vehstab_ros import topics
from vehstab_ros.diagnostics import ERROR, OK, STALE, WARN, DiagnosticStatusWrapper, Updater
from vehstab_ros.inputs import InputSubscriptions, check_types, declare_inputs
from vehstab_ros.messages import seconds_to_stamp
from vehstab_ros.qos import RELIABILITIES, control_loop_qos
from vehstab_ros.runner import run_node
from vehstab_ros.settings import ParamSpec, SettingsError, declare, declare_model, declare_preset

__all__ = ["ESTIMATOR_SPECS", "FILTER_SPECS", "DEFAULT_PROFILE", "DIAGNOSTIC_TASK",
           "EstimatorNode", "main"]

_P = "estimator."
DEFAULT_PROFILE = "odometry+imu"
"""The input profile when ``estimator.inputs.profile`` is not given."""
DIAGNOSTIC_TASK = "sideslip estimator"
"""The estimator's diagnostics task: the status ``<node name>: sideslip estimator``."""

_FILTER_TEXT = {  # EstimatorSettings field -> (description, unit)
    "sideslip_process_stddev": ("process noise density of beta", "rad/sqrt(s)"),
    "yaw_rate_process_stddev": ("process noise density of r", "rad/s/sqrt(s)"),
    "yaw_rate_stddev": ("yaw-rate measurement noise", "rad/s"),
    "lateral_acceleration_stddev": ("lateral-acceleration measurement noise (sensor, roll, "
                                    "bank, placement)", "m/s^2"),
    "initial_sideslip_stddev": ("1-sigma of beta at a (re)start", "rad"),
    "initial_yaw_rate_stddev": ("1-sigma of r at a (re)start", "rad/s"),
    "sideslip_stddev_scale": ("factor on the reported beta 1-sigma", "-"),
    "min_speed": ("below this V_x the kinematic sideslip is reported", "m/s"),
    "max_step": ("a longer time step restarts the filter", "s"),
    "max_substep": ("longest Euler prediction substep", "s"),
    "max_sideslip_angle": ("clamp of |beta|", "rad"),
    "front_combined_slip": ("front combined-slip coefficient c_f: the front curve shrinks by "
                            "1 - c_f |a_x| (identified; 0 = off)", "s^2/m"),
    "rear_combined_slip": ("rear combined-slip coefficient c_r (identified; 0 = off)", "s^2/m"),
    "longitudinal_acceleration_time_constant": ("low-pass time constant of dV_x/dt, the a_x of "
                                                "the combined-slip factors", "s"),
}
_DEFAULT_FILTER = EstimatorSettings()

FILTER_SPECS: tuple[ParamSpec, ...] = tuple(
    ParamSpec(_P + key, float(getattr(_DEFAULT_FILTER, key)), text,
              (0.0 if key in ZERO_ALLOWED else 1e-9, 1e6), unit=unit)
    for key, (text, unit) in _FILTER_TEXT.items())
"""The filter's settings (``EstimatorSettings``; the ``estimator`` section of a preset)."""

ESTIMATOR_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(_P + "frame_id", "base_link", "header.frame_id of the states"),
    ParamSpec(_P + "input_reliability", "auto", "reliability of the input subscriptions; auto = "
              "follow the publishers", choices=("auto",) + RELIABILITIES),
    ParamSpec(_P + "input_depth", 100, "KEEP_LAST depth of the input subscriptions", (1, 10000)),
    ParamSpec(_P + "qos.reliability", "reliable", "reliability of the state publisher",
              choices=RELIABILITIES),
    ParamSpec(_P + "qos.depth", 100, "KEEP_LAST depth of the state publisher", (1, 10000)),
    ParamSpec(_P + "diagnostics_period", 1.0, "period of /diagnostics (steady clock)",
              (0.05, 60.0), unit="s"),
) + FILTER_SPECS
"""Every parameter of the estimator besides ``preset``, ``model.*`` and ``estimator.inputs.*``."""

_WARN = (EstimatorStatus.PREDICT_ONLY, EstimatorStatus.HOLD, EstimatorStatus.LOW_SPEED,
         EstimatorStatus.RESET, EstimatorStatus.CLAMPED)


def _filter_settings(p: dict) -> EstimatorSettings:
    try:
        return EstimatorSettings(**{k: p[_P + k] for k in _FILTER_TEXT})
    except (TypeError, ValueError) as exc:
        raise SettingsError(f"estimator filter parameters: {exc}") from None


class EstimatorNode(Node):
    """The estimator; construct with rclpy initialised.

    Raises :class:`SettingsError` for a refused parameter (input types and field paths
    included).
    """

    def __init__(self, *, context=None, parameter_overrides=None, node_name: str = "estimator",
                 **node_options) -> None:
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides,
                         **node_options)
        self.preset, defaults = declare_preset(self)
        self.model = declare_model(self, defaults)
        p = declare(self, ESTIMATOR_SPECS, defaults)
        self.inputs = declare_inputs(self, _P, self.model.vehicle.rear_axle_distance,
                                     DEFAULT_PROFILE)
        if self.inputs is None:
            raise SettingsError(f"parameter inputs.profile: vehstab carries beta already; "
                                "choose a profile of sensor topics (e.g. odometry+imu)")
        if self.inputs.beta_source is not BetaSource.ESTIMATOR:
            raise SettingsError(f"parameter inputs.beta_source: must be estimator here, "
                                f"got {self.inputs.beta_source.value}")
        classes = check_types(self.inputs)
        self.slot = EstimatorSlot(SideslipEstimator(self.model, _filter_settings(p)))
        try:
            self.layer = InputLayer(self.inputs, self.slot, "the estimator node (EKF)")
        except ConfigError as exc:
            raise SettingsError(f"parameter {exc}") from None
        self._frame = p[_P + "frame_id"]
        self.sequence = 0
        self.counts: Counter[str] = Counter()
        self._problem: InputProblem | None = None
        self._last_reason = ""
        group, timers = MutuallyExclusiveCallbackGroup(), MutuallyExclusiveCallbackGroup()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._state_pub = self.create_publisher(
            VehicleState, topics.STATE,
            control_loop_qos(p[_P + "qos.reliability"], p[_P + "qos.depth"]),
            callback_group=group)
        self._diagnostics = Updater(self, p[_P + "diagnostics_period"], topics.DIAGNOSTICS,
                                    clock=steady, callback_group=timers)
        self._diagnostics.hardware_id = f"vehstab preset {self.preset}"
        self._diagnostics.add(DIAGNOSTIC_TASK, self._diagnose)
        self.input_subscriptions = InputSubscriptions(
            self, self.layer, classes, self._on_input, p[_P + "input_reliability"],
            p[_P + "input_depth"], callback_group=group, timer_group=timers, clock=steady)
        self.get_logger().info(
            f"inputs: profile {self.inputs.profile} ({self.layer.provenance}); trigger "
            f"{self.inputs.trigger.value}; topics {', '.join(self.layer.topics())}; states on "
            f"{self._state_pub.topic_name}")

    def _on_input(self, result: Reading | InputProblem) -> None:
        """A trigger: publish the estimate, or a NaN state for an INVALID input."""
        sequence = self.sequence
        self.sequence += 1
        if isinstance(result, InputProblem):
            self._problem = result
            self.counts[result.kind.value] += 1
            if result.kind is ProblemKind.INVALID:
                self._state_pub.publish(self._invalid_state(sequence))
            return
        self._problem = None
        est = self.slot.last
        self.counts[est.status.value] += 1
        self._last_reason = result.reason
        msg = VehicleState()
        msg.header.stamp = seconds_to_stamp(result.stamp)
        msg.header.frame_id = self._frame
        msg.sequence = sequence
        msg.sideslip_angle = result.sideslip_angle
        msg.sideslip_angle_stddev = result.sideslip_angle_stddev
        msg.yaw_rate = est.yaw_rate
        msg.steering_angle = result.steering_angle
        msg.longitudinal_speed = result.longitudinal_speed
        msg.longitudinal_acceleration = est.longitudinal_acceleration
        msg.friction_coefficient = result.friction
        self._state_pub.publish(msg)

    def _invalid_state(self, sequence: int) -> VehicleState:
        nan = math.nan
        msg = VehicleState(sequence=sequence, sideslip_angle=nan, yaw_rate=nan,
                           steering_angle=nan, longitudinal_speed=nan,
                           longitudinal_acceleration=nan, friction_coefficient=nan,
                           sideslip_angle_stddev=nan)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self._frame
        return msg

    def diagnostic_status(self) -> DiagnosticStatus:
        """The current DiagnosticStatus (what the diagnostics timer publishes)."""
        name = self._diagnostics.status_name(DIAGNOSTIC_TASK)
        return self._diagnose(DiagnosticStatusWrapper(name, self._diagnostics.hardware_id)
                              ).to_msg()

    def _diagnose(self, stat: DiagnosticStatusWrapper) -> DiagnosticStatusWrapper:
        """The diagnostics task ``sideslip estimator`` (every ``estimator.diagnostics_period``)."""
        est, problem = self.slot.last, self._problem
        if problem is not None:
            stat.summary(ERROR if problem.kind is ProblemKind.INVALID else STALE,
                         f"{problem.kind.name}: {problem.reason}")
        elif est is None:
            stat.summary(STALE, "no input received yet")
        else:
            stat.summary(WARN if est.status in _WARN else OK,
                         f"{est.status.value}: {self._last_reason}")
        stat.add("triggers", self.sequence)
        for s in EstimatorStatus:
            stat.add(s.value, self.counts[s.value])
        for k in ProblemKind:
            stat.add(k.value, self.counts[k.value])
        stat.add("sideslip_angle", "nan" if est is None else f"{est.sideslip_angle:.6g}")
        stat.add("sideslip_angle_stddev",
                 "nan" if est is None else f"{est.sideslip_angle_stddev:.6g}")
        stat.add("input_publishers", self.input_subscriptions.publisher_count())
        return stat


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run vehstab_ros estimator``."""
    return run_node(EstimatorNode, argv, "estimator")


if __name__ == "__main__":
    sys.exit(main())
