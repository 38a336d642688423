"""``simulator``: the nonlinear single-track model in (simulated) real time, as a ROS 2 node.

``ros2 run vehstab_ros simulator [--ros-args --params-file <share>/config/vehicle.yaml ...]``

Topics are relative (:mod:`vehstab_ros.topics`): ``/vehstab/...`` in the default namespace,
moved by ``--ros-args -r __ns:=/car1`` or remapped (``-r vehstab/state:=/x``).

Publishes ``vehstab_msgs/VehicleState`` on ``vehstab/state`` (``/vehstab/state``) at
``simulator.rate`` (100 Hz; works at 1 kHz) with ``sequence`` 0, 1, 2, ... and
``header.stamp`` = simulated time (0 at the start), and ``rosgraph_msgs/Clock`` on ``/clock``.
The inputs come from a built-in manoeuvre (``simulator.manoeuvre.*``) until a
``vehstab_msgs/VehicleCommand`` arrives on ``vehstab/command`` (``/vehstab/command``):
from then on the commanded steering angle is held and the speed follows the commanded one at
most at ``simulator.max_acceleration``. The road friction can be changed at run time with the
parameter ``simulator.mu`` or a ``std_msgs/Float64`` on ``vehstab/road_friction`` (NaN on the
topic hands control back to the parameter and the manoeuvre).

Time: with ``simulator.real_time_factor`` f > 0 the simulated clock runs f times as fast as the
steady (wall) clock, steps being caught up when a timer tick is late (never skipped); with f = 0
it free-runs as fast as it can. ``simulator.duration`` > 0 ends the node after that much
simulated time.

The numerics are vehstab_core's (:mod:`vehstab_core.sim.simulation`, :mod:`vehstab_core.sim.manoeuvres`);
this node declares parameters, converts messages and keeps time.

``simulator.outputs`` = ``car`` (or ``both``) publishes what a car publishes instead of (or
besides) VehicleState: ``nav_msgs/Odometry`` on ``odom`` (twist in
``simulator.car.child_frame_id``, at the rear axle unless ``simulator.car.at_rear_axle`` is
false), ``sensor_msgs/Imu`` (yaw rate, lateral acceleration) and the road wheel angle as
``std_msgs/Float64`` (``imu``, ``steering_angle``), with the noise and bias of
``simulator.car.noise.*``
(:mod:`vehstab_core.sim.car_sensors`, :mod:`vehstab_ros.car_topics`). The defaults are the
topics of the monitor's ``odometry+imu`` input profile (docs/integration.md).
"""
from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64
from vehstab_core.errors import VehstabError
from vehstab_core.sim.car_sensors import CarSensorOptions, CarSensors
from vehstab_core.sim.manoeuvres import SETTINGS_KINDS, manoeuvre_from_settings
from vehstab_core.sim.simulation import (CommandInputs, SimulationOptions, SpinPolicy, TrueVehicle,
                                     VehicleSimulator, WithFriction,
                                     speed_tracking_acceleration, SPIN_OUT_SIDESLIP_ANGLE)
from vehstab_msgs.msg import VehicleCommand, VehicleState

from vehstab_ros import topics
from vehstab_ros.car_topics import CarFrames, CarPublishers
from vehstab_ros.messages import command_from_msg, seconds_to_stamp, state_to_msg
from vehstab_ros.qos import OVERRIDABLE_QOS, RELIABILITIES, control_loop_qos
from vehstab_ros.runner import run_node
from vehstab_ros.settings import (ParamSpec, SettingsError, declare, declare_model,
                                  declare_preset, ros_name)

__all__ = ["SIMULATOR_SPECS", "SimulatorNode", "main"]

_S = "simulator."
_M = "simulator.manoeuvre."
_C = "simulator.car."
OUTPUTS = ("vehicle_state", "car", "both")
"""Values of ``simulator.outputs``."""
_CAR_NOISE = (("speed_stddev", "V_x noise sigma", "m/s", 0.0, 10.0),
              ("lateral_velocity_stddev", "v_y noise sigma", "m/s", 0.0, 10.0),
              ("yaw_rate_stddev", "yaw rate noise sigma (odometry and IMU)", "rad/s", 0.0, 1.0),
              ("yaw_rate_bias", "IMU yaw rate bias", "rad/s", -1.0, 1.0),
              ("lateral_acceleration_stddev", "IMU a_y noise sigma", "m/s^2", 0.0, 20.0),
              ("lateral_acceleration_bias", "IMU a_y bias", "m/s^2", -20.0, 20.0),
              ("steering_stddev", "steering angle noise sigma", "rad", 0.0, 0.5),
              ("steering_bias", "steering angle bias", "rad", -0.5, 0.5))

SIMULATOR_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(_S + "rate", 100.0, "state publishing rate = 1 / integration step", (1.0, 10000.0),
              unit="Hz"),
    ParamSpec(_S + "real_time_factor", 1.0, "simulated seconds per wall second; 0 = free-run as "
              "fast as possible", (0.0, 1000.0), unit="-"),
    ParamSpec(_S + "duration", 0.0, "simulated time after which the node ends; 0 = run until "
              "shut down", (0.0, 1e7), unit="s"),
    ParamSpec(_S + "linger_time", 1.0, "after the last state of a run with a duration, stay this "
              "long before exiting, so that subscribers with a backlog still get every state",
              (0.0, 60.0), unit="s"),
    ParamSpec(_S + "wait_for_subscribers", 0, "state subscriptions to wait for before the clock "
              "starts (so that no early state is missed)", (0, 100)),
    ParamSpec(_S + "wait_timeout", 10.0, "longest wait for those subscribers (steady clock); "
              "then start anyway", (0.0, 3600.0), unit="s"),
    ParamSpec(_S + "publish_clock", True, "publish rosgraph_msgs/Clock on /clock"),
    ParamSpec(_S + "frame_id", "base_link", "header.frame_id of the states"),
    ParamSpec(_S + "qos.reliability", "reliable", "reliability of the state publisher",
              choices=RELIABILITIES),
    ParamSpec(_S + "qos.depth", 100, "KEEP_LAST depth of the state publisher", (1, 10000)),
    ParamSpec(_S + "mu", 0.0, "nominal road friction; 0 = the preset's model.road.mu; settable "
              "at run time", (0.0, 2.0), read_only=False, unit="-"),
    ParamSpec(_S + "publish_friction", True, "publish the nominal friction in "
              "friction_coefficient (false: NaN, unknown)"),
    ParamSpec(_S + "max_acceleration", 3.0, "largest |dV/dt| when following a commanded speed",
              (0.01, 50.0), unit="m/s^2"),
    ParamSpec(_S + "max_substep", 0.01, "longest RK4 substep (a step is split if longer)",
              (1e-5, 0.1), unit="s"),
    ParamSpec(_S + "initial_sideslip_angle", 0.0, "beta at the start (and after a reset)",
              (-0.5, 0.5), unit="rad"),
    ParamSpec(_S + "initial_yaw_rate", 0.0, "r at the start (and after a reset)", (-2.0, 2.0),
              unit="rad/s"),
    ParamSpec(_S + "spin_out_sideslip_angle", SPIN_OUT_SIDESLIP_ANGLE, "|beta| beyond which the "
              "car has spun out (the model's domain ends)", (0.05, 1.5), unit="rad"),
    ParamSpec(_S + "spin_policy", "hold", "after a spin-out: hold the state, or reset to the "
              "initial state and drive on", choices=tuple(p.value for p in SpinPolicy)),
    ParamSpec(_S + "noise.sideslip_angle_stddev", 0.0, "sigma of Gaussian noise on the "
              "published beta (also published as sideslip_angle_stddev)", (0.0, 0.5),
              unit="rad"),
    ParamSpec(_S + "noise.yaw_rate_stddev", 0.0, "sigma of Gaussian noise on the published r",
              (0.0, 1.0), unit="rad/s"),
    ParamSpec(_S + "noise.seed", 0, "seed of the noise generator", (0, 2**31 - 1)),
    ParamSpec(_S + "true_vehicle.mass_factor", 1.0, "simulated mass / preset mass", (0.1, 10.0)),
    ParamSpec(_S + "true_vehicle.yaw_inertia_factor", 1.0, "simulated I_z / preset I_z",
              (0.1, 10.0)),
    ParamSpec(_S + "true_vehicle.tyre_b_factor", 1.0, "simulated / preset tyre B (both axles)",
              (0.1, 10.0)),
    ParamSpec(_S + "true_vehicle.tyre_d_factor", 1.0, "simulated / preset tyre D (both axles)",
              (0.1, 10.0)),
    ParamSpec(_S + "true_vehicle.mu_factor", 1.0, "friction the tyres see / nominal friction "
              "(the published friction stays nominal)", (0.1, 10.0)),
    ParamSpec(_S + "outputs", "vehicle_state", "what to publish: vehicle_state (VehicleState), "
              "car (Odometry + Imu + steering, what a car publishes) or both", choices=OUTPUTS),
    ParamSpec(_C + "odom_frame_id", "odom", "header.frame_id of the odometry"),
    ParamSpec(_C + "child_frame_id", "base_link", "child_frame_id of the odometry (the twist's "
              "frame) and frame of the IMU"),
    ParamSpec(_C + "at_rear_axle", True, "the odometry's twist is at the rear axle (as "
              "Autoware's base_link), else at the centre of gravity"),
    *(ParamSpec(f"{_C}noise.{k}", 0.0, text, (lo, hi), unit=unit)
      for k, text, unit, lo, hi in _CAR_NOISE),
    ParamSpec(_M + "type", "ramp_steer", "built-in manoeuvre", choices=SETTINGS_KINDS),
    ParamSpec(_M + "speed", 20.0, "V_x (initial speed of a speed ramp)", (0.5, 100.0),
              unit="m/s"),
    ParamSpec(_M + "steering_angle", 0.0, "delta of constant, step_steer (after the step), "
              "speed_ramp and friction_step", (-1.5, 1.5), unit="rad"),
    ParamSpec(_M + "start_time", 1.0, "start of the step, ramp or sine", (0.0, 1e6), unit="s"),
    ParamSpec(_M + "rate", 0.01, "ramp_steer: d delta/dt (signed)", (-1.0, 1.0), unit="rad/s"),
    ParamSpec(_M + "max_steering_angle", 0.3, "ramp_steer: |delta| where the ramp stops",
              (0.001, 1.5), unit="rad"),
    ParamSpec(_M + "rise_time", 0.0, "step_steer: duration of the change (0 = jump)", (0.0, 10.0),
              unit="s"),
    ParamSpec(_M + "amplitude_factor", 2.0, "sine_with_dwell: amplitude as a multiple of the "
              "critical steering angle at this speed and friction (signed)", (-20.0, 20.0)),
    ParamSpec(_M + "frequency", 0.7, "sine_with_dwell: frequency", (0.01, 10.0), unit="Hz"),
    ParamSpec(_M + "dwell_time", 0.5, "sine_with_dwell: dwell at the second peak", (0.0, 10.0),
              unit="s"),
    ParamSpec(_M + "final_speed", 30.0, "speed_ramp: speed after the ramp", (0.5, 100.0),
              unit="m/s"),
    ParamSpec(_M + "acceleration", 2.0, "speed_ramp: |dV/dt|", (0.01, 50.0), unit="m/s^2"),
    ParamSpec(_M + "patch_mu", 0.15, "friction_step: friction on the patch", (0.01, 2.0),
              unit="-"),
    ParamSpec(_M + "patch_start_time", 3.0, "friction_step: entry into the patch", (0.0, 1e6),
              unit="s"),
    ParamSpec(_M + "patch_duration", 0.0, "friction_step: time on the patch (0 = to the end)",
              (0.0, 1e6), unit="s"),
)
"""Every parameter of the simulator besides ``preset`` and ``model.*``."""

_FREE_RUN_BUDGET_S = 0.005
"""Free-running: wall time of steps per timer tick, so other callbacks keep being served."""
_MAX_STEPS_PER_TICK = 20
"""Real time: most steps caught up in one tick (the rest in the next ones)."""


class SimulatorNode(Node):
    """The simulator; construct with ``rclpy`` initialised, spin with any executor.

    Raises :class:`SettingsError` for a refused parameter.
    """

    def __init__(self, *, context=None, parameter_overrides=None, node_name: str = "simulator",
                 **node_options) -> None:
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides,
                         **node_options)
        self.preset, defaults = declare_preset(self)
        self.model = declare_model(self, defaults)
        p = declare(self, SIMULATOR_SPECS, defaults)
        self.settings = p
        """Parameter name -> value, as declared."""
        try:
            options = SimulationOptions(
                step=1.0 / p[_S + "rate"], max_substep=p[_S + "max_substep"],
                spin_out_sideslip_angle=p[_S + "spin_out_sideslip_angle"],
                spin_policy=p[_S + "spin_policy"],
                sideslip_angle_noise=p[_S + "noise.sideslip_angle_stddev"],
                yaw_rate_noise=p[_S + "noise.yaw_rate_stddev"], seed=p[_S + "noise.seed"])
            true_vehicle = TrueVehicle(**{k: p[f"{_S}true_vehicle.{k}"] for k in (
                "mass_factor", "yaw_inertia_factor", "tyre_b_factor", "tyre_d_factor",
                "mu_factor")})
            self.sim = VehicleSimulator(
                self.model, options, true_vehicle,
                (p[_S + "initial_sideslip_angle"], p[_S + "initial_yaw_rate"]))
            self.mu = p[_S + "mu"] or self.model.road.mu
            self.manoeuvre = self._build_manoeuvre(self.mu)
            car_options = CarSensorOptions(
                p[_C + "at_rear_axle"], seed=p[_S + "noise.seed"] + 1,
                **{k: p[f"{_C}noise.{k}"] for k, *_ in _CAR_NOISE})
        except VehstabError as exc:
            raise SettingsError(str(exc)) from None
        self.step = options.step
        self._rtf = p[_S + "real_time_factor"]
        self._duration = p[_S + "duration"]
        self._frame = p[_S + "frame_id"]
        self._publish_friction = p[_S + "publish_friction"]
        self._max_accel = p[_S + "max_acceleration"]
        self._command = None
        self._command_speed = math.nan
        self._mu_override: float | None = None
        self.sequence = 0
        """Sequence number of the next state."""
        self.start_conditions: list = []
        """Callables that must all return True before the clock starts (bounded by
        ``simulator.wait_timeout``), besides ``simulator.wait_for_subscribers``."""
        self.sample_listeners: list = []
        """Callables ``f(sequence, sample)`` called with every published state, in process."""
        self.finished = False
        """True once ``duration`` has been simulated."""
        self._started_wall: float | None = None
        self._lag_warned = False
        self._wait_started = time.monotonic()

        group = MutuallyExclusiveCallbackGroup()  # the clock
        inputs = MutuallyExclusiveCallbackGroup()  # commands and friction (single assignments)
        self._create_outputs(p, group, CarSensors(true_vehicle.apply(self.model), car_options,
                                                  true_vehicle.mu_factor))
        self._clock_pub = self.create_publisher(ClockMsg, topics.CLOCK, 10) \
            if p[_S + "publish_clock"] else None
        # Commands and friction: best-effort subscriptions connect to publishers of either
        # reliability (only the latest value matters).
        self.create_subscription(VehicleCommand, topics.COMMAND, self._on_command,
                                 control_loop_qos("best_effort", 1), callback_group=inputs)
        self.create_subscription(Float64, topics.ROAD_FRICTION, self._on_friction,
                                 control_loop_qos("best_effort", 1), callback_group=inputs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        period = 0.0 if self._rtf == 0 else max(self.step / self._rtf, 0.001)
        self._timer = self.create_timer(period, self._on_tick, callback_group=group, clock=steady)
        self.get_logger().info(
            f"preset {self.preset}: {self.manoeuvre.kind} {self.manoeuvre.to_dict()}, "
            f"{p[_S + 'rate']:g} Hz, real-time factor "
            f"{'free-run' if self._rtf == 0 else format(self._rtf, 'g')}, "
            f"states on {self.resolve_topic_name(topics.STATE)} "
            f"({p[_S + 'qos.reliability']}, depth "
            f"{p[_S + 'qos.depth']})" + ("" if true_vehicle.is_nominal else
                                         f", true vehicle {true_vehicle}"))

    def _create_outputs(self, p: dict, group, car_sensors: CarSensors) -> None:
        """The VehicleState publisher and/or the car topics (``simulator.outputs``)."""
        qos = control_loop_qos(p[_S + "qos.reliability"], p[_S + "qos.depth"])
        self._state_pub = None if p[_S + "outputs"] == "car" else self.create_publisher(
            VehicleState, topics.STATE, qos, callback_group=group,
            qos_overriding_options=OVERRIDABLE_QOS)
        self._car_sensors = car_sensors
        self._car: CarPublishers | None = None
        if p[_S + "outputs"] != "vehicle_state":
            self._car = CarPublishers(
                self, (topics.ODOMETRY, topics.IMU, topics.STEERING),
                CarFrames(p[_C + "odom_frame_id"], p[_C + "child_frame_id"]), qos, group)

    # -- inputs ------------------------------------------------------------------------------

    def _build_manoeuvre(self, mu: float):
        settings = {k[len(_M):]: v for k, v in self.settings.items() if k.startswith(_M)}
        return manoeuvre_from_settings(settings, mu, critical_source=self.model)

    def _inputs(self):
        if self._command is None:
            source = self.manoeuvre
        else:
            t = self.sim.time
            accel = speed_tracking_acceleration(self._command_speed,
                                                self._command.longitudinal_speed,
                                                self._max_accel, self.step)
            source = CommandInputs(t, self._command.steering_angle, self._command_speed, accel,
                                   self.mu)
        if self._mu_override is not None:
            source = WithFriction(source, self._mu_override)
        return source

    def _on_command(self, msg: VehicleCommand) -> None:
        cmd = command_from_msg(msg)
        problem = cmd.problem()
        if problem:
            self.get_logger().warning(f"command ignored: {problem}", throttle_duration_sec=1.0)
            return
        if self._command is None:
            self._command_speed = float(self.sim.sample(self.manoeuvre).longitudinal_speed)
            self.get_logger().info("command received: it overrides the manoeuvre from now on")
        self._command = cmd

    def _on_friction(self, msg: Float64) -> None:
        mu = float(msg.data)
        if math.isnan(mu):
            self._mu_override = None
        elif math.isfinite(mu) and 0 < mu <= 2:
            self._mu_override = mu
        else:
            self.get_logger().warning(f"friction {mu} ignored (must be in (0, 2], or NaN)",
                                      throttle_duration_sec=1.0)

    def _on_set_parameters(self, params) -> SetParametersResult:
        for param in params:
            if param.name == ros_name(_S + "mu"):
                mu = float(param.value) or self.model.road.mu
                try:
                    manoeuvre = self._build_manoeuvre(mu)
                except VehstabError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
                self.mu, self.manoeuvre = mu, manoeuvre
        return SetParametersResult(successful=True)

    # -- time ----------------------------------------------------------------------------------

    def _publish(self, sample) -> None:
        if self._clock_pub is not None:
            clock = ClockMsg()
            clock.clock = seconds_to_stamp(sample.time)
            self._clock_pub.publish(clock)
        if self._state_pub is not None:
            self._state_pub.publish(state_to_msg(sample, self.sequence, self._frame,
                                                 self._publish_friction))
        if self._car is not None:
            self._car.publish(self._car_sensors.signals(sample))
        for listener in self.sample_listeners:
            listener(self.sequence, sample)
        self.sequence += 1
        if sample.spin_event:
            what = ("holding the state" if self.sim.options.spin_policy is SpinPolicy.HOLD
                    else "resetting to the initial state")
            self.get_logger().warning(
                f"spun out at t = {sample.time:.3f} s: |beta| = {abs(sample.true_sideslip_angle):.3f}"
                f" rad > {self.sim.options.spin_out_sideslip_angle:g} rad; {what}")

    def _ready(self) -> bool:
        wanted = self.settings[_S + "wait_for_subscribers"]
        if (wanted <= 0 or self._subscription_count() >= wanted) \
                and all(condition() for condition in self.start_conditions):
            return True
        if time.monotonic() - self._wait_started > self.settings[_S + "wait_timeout"]:
            self.get_logger().warning(
                f"not ready after {self.settings[_S + 'wait_timeout']:g} s "
                f"({self._subscription_count()} of {wanted} subscribers); "
                "starting anyway")
            return True
        return False

    def _subscription_count(self) -> int:
        """Subscriptions of the states, or of the IMU topic (the car topics' trigger), or with
        both outputs the fewer of the two: every kind of subscriber is waited for."""
        counts = [] if self._state_pub is None else [self._state_pub.get_subscription_count()]
        if self._car is not None:
            counts.append(self._car.subscription_count())
        return min(counts)

    def _on_tick(self) -> None:
        if self.finished:
            return
        if self._started_wall is None:
            if not self._ready():
                return
            self._started_wall = time.monotonic()
            self._publish(self.sim.sample(self._inputs()))
            return
        now = time.monotonic()
        if self._rtf == 0:
            deadline = now + _FREE_RUN_BUDGET_S
            while time.monotonic() < deadline and not self.finished:
                self._advance()
            return
        due = int((now - self._started_wall) * self._rtf / self.step + 1e-9)
        behind = due - self.sim.steps
        if behind > 10 * _MAX_STEPS_PER_TICK and not self._lag_warned:
            self._lag_warned = True
            self.get_logger().warning(f"simulation is {behind * self.step:.2f} s behind the "
                                      "requested real-time factor (catching up)")
        for _ in range(min(behind, _MAX_STEPS_PER_TICK)):
            self._advance()
            if self.finished:
                break

    def _advance(self) -> None:
        sample = self.sim.step(self._inputs())
        if self._command is not None:
            self._command_speed = sample.longitudinal_speed
        self._publish(sample)
        if self._duration > 0 and sample.time >= self._duration - 1e-9:
            self.finished = True
            self.get_logger().info(f"simulated {sample.time:.3f} s: done")

    def flush(self, timeout_s: float = 5.0) -> bool:
        """Before the process ends: wait until reliable subscribers acknowledged every state, then
        ``simulator.linger_time`` more, so that the end of the run is not the end of the writer
        for subscribers still catching up (best-effort ones have no acknowledgement to wait for).
        """
        acked = self._state_pub is None or \
            self._state_pub.wait_for_all_acked(Duration(seconds=timeout_s))
        linger_until = time.monotonic() + self.settings[_S + "linger_time"]
        while time.monotonic() < linger_until:
            time.sleep(0.05)  # nothing to do but stay matched
        return acked

    def stop(self) -> None:
        """Stop the clock: no further state is published."""
        self.finished = True

    def wall_elapsed(self) -> float:
        """Wall seconds since the first state (0 before it)."""
        return 0.0 if self._started_wall is None else time.monotonic() - self._started_wall


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run vehstab_ros simulator``."""
    return run_node(SimulatorNode, argv, "simulator", done=lambda node: node.finished)


if __name__ == "__main__":
    sys.exit(main())
