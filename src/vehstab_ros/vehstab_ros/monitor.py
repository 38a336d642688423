"""``monitor``: assesses every VehicleState against the precomputed stability region.

``ros2 run vehstab_ros monitor [--wait-for-manager] [--ros-args --params-file <file>.yaml ...]``

* A managed (lifecycle) node (:class:`MonitorNode`): configure loads the region and builds the
  basins, activate starts assessing, deactivate stops without losing state, cleanup frees. The
  executable autostarts (configure + activate) unless ``--wait-for-manager`` is given.

* Loads the region file (``monitor.region_file``; default the installed one of the preset, else
  the cache, else it is computed once, saying so, and cached: :mod:`vehstab_ros.region_source`).
* Topic names are relative (:mod:`vehstab_ros.topics`: ``vehstab/state``,
  ``vehstab/stability``), set by namespaces and remapping, not by parameters: ``/vehstab/...``
  in the default namespace, ``/car1/vehstab/...`` with ``--ros-args -r __ns:=/car1``, and
  remappable (``-r vehstab/state:=/x``). :attr:`MonitorNode.state_topic` etc. are the resolved
  names.
* Subscribes ``vehstab_msgs/VehicleState`` on ``vehstab/state`` (``/vehstab/state``); its
  reliability follows the publishers (``monitor.state_reliability`` = ``auto``, see
  :mod:`vehstab_ros.qos`), so best-effort and reliable publishers both connect.
* For every state publishes one ``vehstab_msgs/StabilityStatus`` on ``vehstab/stability``
  (``/vehstab/stability``) with ``source_stamp`` / ``source_sequence`` of that state (and
  ``header.stamp`` = that stamp; STALE: the node's clock, simulated under ``use_sim_time``), from
  :class:`vehstab_core.region.assess.StabilityMonitor` (hysteresis keyed to the states' stamps; INVALID
  for NaN, inf or V_x <= 0 without hysteresis; NOT_APPLICABLE below the table's speed).
* Friction: the state's ``friction_coefficient``, or, with ``monitor.use_friction_topic``, the
  latest ``std_msgs/Float64`` estimate on ``vehstab/friction_estimate``; NaN (or none yet) means unknown, and the assessment
  is then the worst case over ``monitor.mu_interval``.
* STALE: one StabilityStatus with level STALE when no state arrived for ``monitor.stale_timeout``
  seconds, checked on the steady clock (a simulated clock stops when its publisher does).
* Other inputs (``monitor.inputs.profile`` other than ``vehstab``; docs/integration.md): the
  standard topics of a stack through :mod:`vehstab_ros.inputs` (types and field paths checked
  at start); one status per trigger message, STALE naming a late input, INVALID naming an input
  with NaN, the status reason saying where beta came from. ``source_sequence`` then counts the
  trigger messages.
* ``/diagnostics`` (:class:`vehstab_ros.diagnostics.Updater`, status ``<node name>: lateral
  stability``, hardware_id ``vehstab preset <preset>``): a DiagnosticArray every
  ``monitor.diagnostics_period``
  (1 s) on the steady clock: OK (STABLE), WARN (LOW_MARGIN, SUBCRITICAL, NOT_APPLICABLE), ERROR
  (UNSTABLE, INVALID), STALE (STALE, or nothing received yet), with counters.
"""
from __future__ import annotations

import math
import statistics
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import replace
from functools import partial

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.timer import Timer
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from std_msgs.msg import Float64
from vehstab_core.errors import VehstabError
from vehstab_core.inputs import InputLayer, InputProblem, ProblemKind, Reading
from vehstab_core.region.assess import (AssessOptions, Assessment, Level, StabilityMonitor,
                                        WarningRule)
from vehstab_msgs.msg import StabilityStatus, VehicleState

from vehstab_ros import topics
from vehstab_ros.diagnostics import STALE, DiagnosticStatusWrapper, Updater
from vehstab_ros.inputs import InputSubscriptions, check_types, declare_inputs
from vehstab_ros.messages import (StateSample, seconds_to_stamp, state_from_msg,
                                  status_to_msg)
from vehstab_ros.qos import OVERRIDABLE_QOS, RELIABILITIES, AdaptiveSubscription, control_loop_qos
from vehstab_ros.region_source import resolve_region
from vehstab_ros.runner import run_node
from vehstab_ros.settings import ParamSpec, SettingsError, declare, declare_model, declare_preset

__all__ = ["MONITOR_SPECS", "MonitorNode", "DIAGNOSTIC_LEVELS", "DIAGNOSTIC_TASK",
           "WAIT_FOR_MANAGER", "main"]

_P = "monitor."
_DEFAULT_OPTIONS = AssessOptions()

MONITOR_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(_P + "use_friction_topic", False, "take the friction from the latest "
              "std_msgs/Float64 on vehstab/friction_estimate (NaN = unknown) instead of the "
              "states' friction_coefficient"),
    ParamSpec(_P + "region_file", "", "region file; empty = the installed "
              "share/vehstab_ros/regions/<preset>.vsr, else the cache, else computed once"),
    ParamSpec(_P + "cache_directory", "", "where computed region files are cached; empty = "
              "$VEHSTAB_CACHE_DIR or ~/.cache/vehstab/regions"),
    ParamSpec(_P + "quick_region", False, "if the region must be computed, use the coarse "
              "quick grid (about 30 s on 2 cores instead of 1-3 min)"),
    ParamSpec(_P + "state_reliability", "auto", "reliability of the state subscription; auto = "
              "follow the publishers (reliable if all are, else best effort)",
              choices=("auto",) + RELIABILITIES),
    ParamSpec(_P + "state_depth", 100, "KEEP_LAST depth of the state subscription", (1, 10000)),
    ParamSpec(_P + "qos.reliability", "reliable", "reliability of the status publisher",
              choices=RELIABILITIES),
    ParamSpec(_P + "qos.depth", 100, "KEEP_LAST depth of the status publisher", (1, 10000)),
    ParamSpec(_P + "unstable_delay", 0.0, "UNSTABLE is reported only after it held this long in "
              "message time (reported as LOW_MARGIN before); 0.1 is the equal-false-alarm "
              "setting of docs/early_warning.md", (0.0, 10.0), unit="s"),
    ParamSpec(_P + "hold_time", 0.3, "a less severe level is reported only after it held this "
              "long in message time (hysteresis)", (0.0, 60.0), unit="s"),
    ParamSpec(_P + "stale_timeout", 0.5, "STALE after this long without a state (steady clock)",
              (0.01, 3600.0), unit="s"),
    ParamSpec(_P + "diagnostics_period", 1.0, "period of /diagnostics (steady clock)",
              (0.05, 60.0), unit="s"),
    ParamSpec(_P + "steering_margin_fraction", _DEFAULT_OPTIONS.steering_margin_fraction,
              "LOW_MARGIN when the steering margin is below this fraction of the nearer "
              "critical steering angle", (0.0, 1.0), unit="-"),
    ParamSpec(_P + "speed_margin_threshold", _DEFAULT_OPTIONS.speed_margin_threshold,
              "LOW_MARGIN below this speed margin", (0.0, 50.0), unit="m/s"),
    ParamSpec(_P + "basin_depth_fraction", _DEFAULT_OPTIONS.basin_depth_fraction,
              "LOW_MARGIN when the basin distance is below this fraction of the basin depth "
              "(the equilibrium's own distance to the basin edge)", (0.0, 1.0), unit="-"),
    ParamSpec(_P + "grip_margin_fraction", _DEFAULT_OPTIONS.grip_margin_fraction,
              "LOW_MARGIN (reason 'plough') when the lateral acceleration margin is below this "
              "fraction of the steady-state grip limit, or the steering is past a plough's a_y "
              "peak; 0 turns it off", (0.0, 1.0), unit="-"),
    ParamSpec(_P + "mu_interval", list(_DEFAULT_OPTIONS.mu_interval), "[low, high] friction "
              "scanned for the worst case when friction is unknown", unit="-"),
    ParamSpec(_P + "mu_samples", _DEFAULT_OPTIONS.mu_samples, "friction values scanned "
              "(geometric, ends included) when friction is unknown", (2, 1000)),
    ParamSpec(_P + "sideslip_sigma_factor", _DEFAULT_OPTIONS.sideslip_sigma_factor,
              "k: worst case over beta +- k sideslip_angle_stddev", (0.0, 10.0)),
    ParamSpec(_P + "warning_rule", _DEFAULT_OPTIONS.warning_rule.name.lower(), "what makes a "
              "state UNSTABLE: static = no stable equilibrium or outside its basin; predictive "
              "= that and loss of control predicted within prediction_horizon",
              choices=tuple(rule.name.lower() for rule in WarningRule)),
    ParamSpec(_P + "prediction_horizon", _DEFAULT_OPTIONS.prediction_horizon, "predictive "
              "rule: UNSTABLE when the predicted time to loss of control is at most this",
              (0.001, 60.0), unit="s"),
    ParamSpec(_P + "predict", _DEFAULT_OPTIONS.predict, "compute time_to_loss_of_control "
              "under the static rule too (the predictive rule always does; costs about twice "
              "an assessment)"),
)
"""Every parameter of the monitor besides ``preset`` and ``model.*``."""

def _assess_options(p: dict) -> AssessOptions:
    """The assessment options of the monitor's parameters (SettingsError for a bad mu_interval)."""
    mu_interval = p[_P + "mu_interval"]
    if (len(mu_interval) != 2 or not all(isinstance(v, float) and math.isfinite(v) and v > 0
                                         for v in mu_interval)
            or not mu_interval[0] < mu_interval[1]):
        raise SettingsError(f"parameter mu_interval: must be [low, high] with "
                            f"0 < low < high, got {mu_interval!r}")
    return AssessOptions(
        steering_margin_fraction=p[_P + "steering_margin_fraction"],
        speed_margin_threshold=p[_P + "speed_margin_threshold"],
        basin_depth_fraction=p[_P + "basin_depth_fraction"],
        grip_margin_fraction=p[_P + "grip_margin_fraction"],
        mu_interval=(mu_interval[0], mu_interval[1]), mu_samples=p[_P + "mu_samples"],
        sideslip_sigma_factor=p[_P + "sideslip_sigma_factor"], predict=p[_P + "predict"],
        warning_rule=WarningRule[p[_P + "warning_rule"].upper()],
        prediction_horizon=p[_P + "prediction_horizon"])


DIAGNOSTIC_LEVELS = {
    Level.STABLE: DiagnosticStatus.OK,
    Level.LOW_MARGIN: DiagnosticStatus.WARN,
    Level.SUBCRITICAL: DiagnosticStatus.WARN,
    Level.NOT_APPLICABLE: DiagnosticStatus.WARN,
    Level.UNSTABLE: DiagnosticStatus.ERROR,
    Level.INVALID: DiagnosticStatus.ERROR,
    Level.STALE: DiagnosticStatus.STALE,
}
"""StabilityStatus level -> DiagnosticStatus level."""

DIAGNOSTIC_TASK = "lateral stability"
"""The monitor's diagnostics task: the status ``<node name>: lateral stability``."""


class MonitorNode(LifecycleNode):
    """The monitor, a managed (lifecycle) node; construct with rclpy initialised.

    Construction declares and checks the parameters (:class:`SettingsError` for a refused one).
    The lifecycle transitions (``~/change_state``, lifecycle_msgs/srv/ChangeState):

    * configure: resolves and loads the region (may compute it: see above), builds every basin
      shape, creates the publishers, subscriptions and timers. A region that cannot be used
      fails the transition (FAILURE, back to unconfigured) with the reason logged and kept in
      :attr:`configure_error`.
    * activate: states are assessed and statuses published; the STALE watch restarts.
    * deactivate: states are ignored and nothing is published; the hysteresis state is kept.
    * cleanup / shutdown: the region, the subscriptions, timers and publishers are freed.

    ``autostart`` (the default; what ``ros2 run`` and the bring-up do) configures and activates
    in the constructor and raises the configure error (:class:`RegionError`) if that fails;
    ``autostart=False`` leaves the node unconfigured for a lifecycle manager.
    """

    def __init__(self, *, context=None, parameter_overrides=None, node_name: str = "monitor",
                 autostart: bool = True, **node_options) -> None:
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides,
                         **node_options)
        self.preset, defaults = declare_preset(self)
        self.model = declare_model(self, defaults)
        self._p = p = declare(self, MONITOR_SPECS, defaults)
        self._options = _assess_options(p)
        # inputs before the region: a wrong type or field path is refused before a long start
        self.inputs = declare_inputs(self, _P, self.model.vehicle.rear_axle_distance)
        self._input_classes = None if self.inputs is None else check_types(self.inputs)
        self.state_topic = self.resolve_topic_name(topics.STATE)
        self.stability_topic = self.resolve_topic_name(topics.STABILITY)
        """Fully qualified (expanded and remapped) names of the state and status topics."""
        self._use_friction_topic = bool(p[_P + "use_friction_topic"])
        self._friction_estimate = math.nan
        self._status_sequence = 0
        self._last_state: StateSample | None = None
        self._last: Assessment | None = None
        self._last_reason = ""  # of the last status published (with the inputs' provenance)
        self.counts = {"states": 0, "statuses": 0, "invalid": 0, "stale": 0, "lost": 0}
        """Counters (also in /diagnostics): lost = gaps in the states' sequence numbers."""
        self._cost_us: deque[float] = deque(maxlen=1000)
        self._status_msg = StabilityStatus()
        """Refilled for every status (status_to_msg ``out``): no message built per input."""
        self._lock = threading.Lock()
        self._active = False
        self._entities: list = []
        self.region_choice = None
        self.monitor: StabilityMonitor | None = None
        self.layer: InputLayer | None = None
        self.state_subscription = None
        self.configure_error: Exception | None = None
        """Why the last configure failed (None after a successful one)."""
        if autostart:
            self.start()
        else:
            self.get_logger().info("unconfigured: waiting for a lifecycle manager "
                                   "(~/change_state)")

    def start(self) -> None:
        """Configure and activate (what a lifecycle manager would do); raises the configure
        error (:class:`RegionError`, :class:`SettingsError`) if configure failed."""
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            raise self.configure_error or VehstabError("monitor: configure failed")
        if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
            raise VehstabError("monitor: activate failed")

    # ---- lifecycle transitions -----------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Load the region, build the basins, create publishers, subscriptions and timers."""
        self.configure_error = None
        try:
            self._load_region()
            self._create_entities()
        except (VehstabError, SettingsError, OSError) as exc:
            self.configure_error = exc
            self.get_logger().error(f"configure failed: {exc}")
            self._release()
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info("configured (inactive: activate to start assessing)")
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Start assessing: the lifecycle publishers are enabled, the STALE watch restarts."""
        with self._lock:
            self.monitor.resume(time.monotonic())
            self._active = True
        self.get_logger().info("active: assessing states")
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop assessing and publishing; the hysteresis state and the counters are kept."""
        with self._lock:
            self._active = False
        self.get_logger().info("inactive: states are ignored until the next activate")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Free the region, the subscriptions, timers and publishers."""
        self._release()
        self.get_logger().info("cleaned up (unconfigured)")
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Free everything (from any primary state)."""
        with self._lock:
            self._active = False
        self._release()
        return super().on_shutdown(state)

    def _load_region(self) -> None:
        log, p = self.get_logger(), self._p
        self.region_choice = resolve_region(self.model, self.preset, p[_P + "region_file"],
                                            p[_P + "cache_directory"], p[_P + "quick_region"],
                                            say=log.info, warn=log.warning)
        region = self.region_choice.region
        log.info(f"region {self.region_choice.path} ({self.region_choice.source}, "
                 f"{self.region_choice.seconds:.2f} s; V_eff {region.grid.speed_min:g}-"
                 f"{region.grid.speed_max:g} m/s, |delta| <= {region.grid.max_steering_angle:g} "
                 f"rad{', with basins' if region.has_basins else ', no basins'})")
        if region.has_basins:
            # the basin rule's arrays (or shapes) now rather than on first use inside a state
            # callback, where each one was a late status
            started = time.perf_counter()
            region.preload_basins()
            log.info(f"basin shapes ready ({time.perf_counter() - started:.2f} s)")
        self.monitor = StabilityMonitor(region, self._options, hold_time=p[_P + "hold_time"],
                                        stale_timeout=p[_P + "stale_timeout"],
                                        unstable_delay=p[_P + "unstable_delay"])

    def _create_entities(self) -> None:
        """Publishers (lifecycle: silent unless active), subscriptions and timers."""
        p = self._p
        # The state callback has a group of its own, the timers and the friction input another:
        # in a multi-threaded executor, entities that share a busy mutually exclusive group are
        # dispatched again and again for nothing (measured: thousands of idle tasks a minute).
        # The stability monitor's state is shared with the STALE timer: a lock guards it.
        group = MutuallyExclusiveCallbackGroup()
        timers = MutuallyExclusiveCallbackGroup()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # monitor.qos.* are the defaults; qos_overrides.<topic>.publisher.* (rclpy's
        # QoSOverridingOptions, as rosbag2 and the ROS 2 demos take them) override them
        self._status_pub = self.create_lifecycle_publisher(
            StabilityStatus, self.stability_topic,
            control_loop_qos(p[_P + "qos.reliability"], p[_P + "qos.depth"]),
            callback_group=group, qos_overriding_options=OVERRIDABLE_QOS)
        self._diagnostics = Updater(self, p[_P + "diagnostics_period"],
                                    topics.DIAGNOSTICS, clock=steady,
                                    create_publisher=self.create_lifecycle_publisher,
                                    callback_group=timers)
        self._diagnostics.hardware_id = f"vehstab preset {self.preset}"
        self._diagnostics.add(DIAGNOSTIC_TASK, self._diagnose)
        self._subscribe_inputs(p, self._input_classes, group, timers, steady)
        entities = [self.create_timer(min(0.1, p[_P + "stale_timeout"] / 5),
                                      self._on_stale_check, callback_group=timers, clock=steady)]
        if self._use_friction_topic:
            entities.append(self.create_subscription(
                Float64, topics.FRICTION_ESTIMATE, self._on_friction,
                control_loop_qos("best_effort", 1), callback_group=timers))
        self._entities = entities

    def _release(self) -> None:
        """Destroy what configure made (whatever part of it exists) and drop the region."""
        for entity in self._entities:
            if isinstance(entity, Timer):
                self.destroy_timer(entity)
            else:
                self.destroy_subscription(entity)
        self._entities = []
        if self.state_subscription is not None:
            self.state_subscription.destroy()
            self.state_subscription = None
        pub = self.__dict__.pop("_status_pub", None)
        if pub is not None:
            self.destroy_lifecycle_publisher(pub)
        diagnostics = self.__dict__.pop("_diagnostics", None)
        if diagnostics is not None:
            diagnostics.destroy()
        self.layer = None
        self.monitor = None
        self.region_choice = None

    def _subscribe_inputs(self, p: dict, input_classes, group, timers, steady) -> None:
        """VehicleState on vehstab/state (profile vehstab), else the input layer's topics."""
        self.layer: InputLayer | None = None
        if self.inputs is None:
            self.state_subscription = AdaptiveSubscription(
                self, VehicleState, self.state_topic, self._on_state,
                p[_P + "state_reliability"], p[_P + "state_depth"], callback_group=group,
                timer_group=timers, clock=steady)
            return
        self.layer = InputLayer(self.inputs)
        self.get_logger().info(
            f"inputs: profile {self.inputs.profile} ({self.layer.provenance}); trigger "
            f"{self.inputs.trigger.value}; topics {', '.join(self.layer.topics())}")
        self.state_subscription = InputSubscriptions(
            self, self.layer, input_classes, self._on_input, p[_P + "state_reliability"],
            p[_P + "state_depth"], callback_group=group, timer_group=timers, clock=steady)

    def _on_friction(self, msg: Float64) -> None:
        self._friction_estimate = float(msg.data)

    def _on_state(self, msg: VehicleState) -> None:
        if not self._active:
            return
        started = time.perf_counter()
        state = state_from_msg(msg)
        mu = self._friction_estimate if self._use_friction_topic else state.friction_coefficient
        with self._lock:
            a = self.monitor.update(state.stamp, time.monotonic(), state.steering_angle,
                                    state.longitudinal_speed, state.sideslip_angle,
                                    state.yaw_rate, mu, state.sideslip_angle_stddev)
            self._publish(a, state, judged=True)
        last = self._last_state
        if last is not None and state.sequence > last.sequence + 1:
            self.counts["lost"] += state.sequence - last.sequence - 1
        self._last_state = state
        self.counts["states"] += 1
        if a.level is Level.INVALID:
            self.counts["invalid"] += 1
        self._cost_us.append(1e6 * (time.perf_counter() - started))

    def _on_input(self, result: Reading | InputProblem) -> None:
        """A trigger of the input layer: assess its reading, or report its problem."""
        if not self._active:
            return
        started = time.perf_counter()
        now = time.monotonic()
        nan = math.nan
        with self._lock:
            if isinstance(result, Reading):
                mu = self._friction_estimate if math.isnan(result.friction) else result.friction
                a = self.monitor.update(result.stamp, now, result.steering_angle,
                                        result.longitudinal_speed, result.sideslip_angle,
                                        result.yaw_rate, mu, result.sideslip_angle_stddev)
                reason = f"{a.reason} [{result.reason}]"  # where the inputs came from
                source = StateSample(result.stamp, self.counts["states"], result.sideslip_angle,
                                     result.yaw_rate, result.steering_angle,
                                     result.longitudinal_speed, nan, mu,
                                     result.sideslip_angle_stddev)
            else:
                if result.kind is ProblemKind.INVALID:  # through update: resets the hysteresis
                    a = replace(self.monitor.update(0.0, now, nan, nan, nan, nan),
                                reason=result.reason)
                else:
                    a = Assessment(Level.STALE, result.reason)
                reason = a.reason
                source = StateSample(0.0, self.counts["states"], *(nan,) * 7)
            self._publish(a, source, judged=isinstance(result, Reading), reason=reason)
        self._last_state = source
        self.counts["states"] += 1
        if a.level is Level.INVALID:
            self.counts["invalid"] += 1
        self._cost_us.append(1e6 * (time.perf_counter() - started))

    def _publish(self, a: Assessment, source: StateSample | None, judged: bool,
                 reason: str | None = None) -> None:
        """``header.stamp``: the judged state's stamp (= ``source_stamp``), so that a user
        lines the status up with its state; for a status that judges no state (STALE, an input
        problem) the node's clock, which is the simulated one under ``use_sim_time``."""
        stamp = seconds_to_stamp(max(source.stamp, 0.0)) if judged \
            else self.get_clock().now().to_msg()
        self._status_pub.publish(status_to_msg(a, self._status_sequence, source, stamp,
                                               self._status_msg, reason))
        self._status_sequence += 1
        self.counts["statuses"] += 1
        self._last = a
        self._last_reason = a.reason if reason is None else reason

    def _on_stale_check(self) -> None:
        with self._lock:
            if not self._active:
                return
            a = self.monitor.check_stale(time.monotonic())
            if a is not None and self.layer is not None:  # name the late inputs
                late = self.layer.store.late(time.monotonic())
                if late:
                    a = replace(a, reason="; ".join(x.describe() for x in late))
            if a is not None:
                self.counts["stale"] += 1
                self._publish(a, self._last_state, judged=False)
        if a is not None:
            self.get_logger().warning(f"STALE: {a.reason}")

    def _diagnose(self, stat: DiagnosticStatusWrapper) -> DiagnosticStatusWrapper:
        """The diagnostics task ``lateral stability`` (every ``monitor.diagnostics_period``)."""
        a = self._last
        if a is None:
            stat.summary(STALE, "no vehicle state received yet")
        else:
            stat.summary(DIAGNOSTIC_LEVELS[a.level], f"{a.level.name}: {self._last_reason}")
        cost = sorted(self._cost_us)
        for key, value in self.counts.items():
            stat.add(key, value)
        stat.add("level", "none" if a is None else a.level.name)
        stat.add("steering_margin_rad", "nan" if a is None else f"{a.steering_margin:.6g}")
        stat.add("basin_distance", "nan" if a is None else f"{a.basin_distance:.6g}")
        stat.add("last_source_sequence",
                 "none" if self._last_state is None else self._last_state.sequence)
        stat.add("state_subscription_reliability",
                 self.state_subscription.reliability or "waiting")
        stat.add("state_publishers", self.state_subscription.publisher_count())
        stat.add("region_file", self.region_choice.path)
        stat.add("callback_us_p50", f"{statistics.median(cost):.1f}" if cost else "nan")
        stat.add("callback_us_p99", f"{cost[min(len(cost) - 1, int(0.99 * len(cost)))]:.1f}"
                 if cost else "nan")
        return stat


WAIT_FOR_MANAGER = "--wait-for-manager"
"""Argument of the executable (before ``--ros-args``): start unconfigured, for a lifecycle
manager to configure and activate through ``~/change_state``, instead of autostarting."""


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run vehstab_ros monitor [--wait-for-manager] [--ros-args ...]``."""
    args = list(sys.argv if argv is None else argv)
    own = args[:args.index("--ros-args")] if "--ros-args" in args else args
    wait = WAIT_FOR_MANAGER in own
    if wait:
        args.remove(WAIT_FOR_MANAGER)
    return run_node(partial(MonitorNode, autostart=not wait), args, "monitor")


if __name__ == "__main__":
    sys.exit(main())
