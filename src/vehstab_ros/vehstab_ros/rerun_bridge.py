"""rerun_bridge: the rerun views of ``vehstab rerun``, live, from the running topics.

``ros2 run vehstab_ros rerun_bridge [--ros-args -p connect:=URL | -p spawn:=true |
-p save:=FILE.rrd ...]``

Subscribes ``VehicleState``, ``VehicleCommand`` and ``StabilityStatus`` (best effort, which also
receives reliable publishers) and hands plain numbers to
:class:`vehstab_core.viz.rerun_live.LiveRerunView`: the same entities, styles and blueprint as the
converter of recorded logs, decimated to ``max_rate_hz`` rows per second. Time lines are
those of the converter: ``time`` from the messages' stamps (states and commands their
``header.stamp``, statuses their ``source_stamp``, the stamp of the state judged), seconds since
the first one, so that a loaded machine's late deliveries do not bend the curves; ``log_time``:
receive time. Topics are relative (``vehstab/state`` ...: ``/vehstab/...`` in the default
namespace; ``-r __ns:=/car1`` or remapping moves them).
With ``region_file`` (the monitor's region; empty = none) the boundary curves, equilibria
and basin edge are drawn as well. Sinks: a running viewer at ``connect`` (start one with
``rerun``; its default address is ``rerun+http://127.0.0.1:9876/proxy``), a viewer started by the
node (``spawn``), and/or an ``.rrd`` file (``save``). The ``bringup`` executable adds
this node with ``--rerun [URL]``.
"""
from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from vehstab_core.errors import VehstabError
from vehstab_core.viz.rerun_live import LiveOptions, LiveRerunView, LiveSummary
from vehstab_msgs.msg import StabilityStatus, VehicleCommand, VehicleState

from vehstab_ros import topics
from vehstab_ros.log_topics import run_until_signal
from vehstab_ros.settings import ParamSpec, SettingsError, declare, declare_preset

_P = "rerun_bridge."
BRIDGE_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(_P + "connect", "", "gRPC URL of a running rerun viewer (e.g. "
              "rerun+http://127.0.0.1:9876/proxy); empty: none"),
    ParamSpec(_P + "spawn", False, "start a rerun viewer and stream to it"),
    ParamSpec(_P + "save", "", "also write the recording to this .rrd file; empty: none"),
    ParamSpec(_P + "region_file", "", "region file whose overlays are drawn; empty: none"),
    ParamSpec(_P + "max_rate_hz", 50.0, "highest row rate per source; 0 = every message",
              (0.0, 10000.0), unit="1/s"),
)
"""The bridge's parameters (``rerun.*``)."""


def _stamp_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> ns: where a message goes on the views' ``time`` line."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class RerunBridge(Node):
    """Subscriptions feeding a :class:`LiveRerunView` (see the module docstring)."""

    def __init__(self, *, context: Any = None, parameter_overrides: Any = None,
                 node_name: str = "rerun_bridge", **node_options: Any) -> None:
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides,
                         **node_options)
        _, defaults = declare_preset(self)
        p = declare(self, BRIDGE_SPECS, defaults)
        overlays = None
        if p[_P + "region_file"]:
            from vehstab_core.viz.overlay import load_overlay

            overlays = load_overlay(p[_P + "region_file"])
        if not (p[_P + "connect"] or p[_P + "spawn"] or p[_P + "save"]):
            raise SettingsError("rerun_bridge needs a sink: parameter connect, spawn or save")
        self.view = LiveRerunView(connect=p[_P + "connect"] or None, spawn=p[_P + "spawn"],
                                  save=p[_P + "save"] or None, overlays=overlays,
                                  options=LiveOptions(max_rate_hz=p[_P + "max_rate_hz"]))
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(VehicleState, topics.STATE, self._on_state, qos)
        self.create_subscription(VehicleCommand, topics.COMMAND, self._on_command, qos)
        self.create_subscription(StabilityStatus, topics.STABILITY, self._on_status, qos)
        where = ", ".join(s for s in (p[_P + "connect"], "spawned viewer" if p[_P + "spawn"]
                                      else "", p[_P + "save"]) if s)
        self.get_logger().info(f"streaming the rerun views to {where}")

    def _on_state(self, m: VehicleState) -> None:
        self.view.state(_stamp_ns(m.header.stamp), m.sideslip_angle, m.yaw_rate, m.steering_angle,
                        m.longitudinal_speed, m.friction_coefficient)

    def _on_command(self, m: VehicleCommand) -> None:
        self.view.command(_stamp_ns(m.header.stamp), m.steering_angle, m.longitudinal_speed)

    def _on_status(self, m: StabilityStatus) -> None:
        # source_stamp: the judged state's stamp (= header.stamp of a judged status; for a STALE
        # one the last state's, where header.stamp is the monitor's clock)
        self.view.status(_stamp_ns(m.source_stamp), m.level, m.steering_margin, m.speed_margin,
                         m.basin_distance, m.reason)

    def close(self) -> LiveSummary:
        """Flush and disconnect the view (finishes a saved ``.rrd``); idempotent."""
        return self.view.close()

    def destroy_node(self) -> None:
        """Close the view, then destroy the node."""
        try:
            self.close()
        except VehstabError as exc:
            self.get_logger().error(str(exc))
        super().destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    """Run the bridge until SIGINT/SIGTERM (status 0, the ``.rrd`` finished); 2 for a bad
    parameter or an unreachable viewer.

    (Signals only set a flag that ends the spin -- :class:`vehstab_ros.log_topics.StopSignal` --
    so both end it after the current callback and the view is closed properly.)
    """
    argv = list(sys.argv if argv is None else argv)

    def close(node: RerunBridge) -> None:
        summary = node.close()
        r = summary.received
        print(f"rerun_bridge: received {r['state']} states, {r['command']} commands, "
              f"{r['status']} statuses" + (f"; wrote {summary.save}" if summary.save else ""),
              file=sys.stderr)

    # a signal must not interrupt a callback mid-recording
    return run_until_signal(argv, RerunBridge, (SettingsError, VehstabError),
                            lambda exc: f"rerun_bridge: error: {exc}", close)


if __name__ == "__main__":
    sys.exit(main())
