"""Replay: republish the messages of an MCAP log on their topics, with their recorded timing.

``ros2 run vehstab_ros replay LOG.mcap [--rate R] [--start S] [--end S] [--loop] [--all-topics |
--topics T ...] [--remap FROM=TO ...] [--clock [HZ]] [--wait-for-subscriber TOPIC ...]``

Works on our logs and on any ``ros2``-profile MCAP whose types are installed. By default only the
inputs are replayed (every ``VehicleCommand`` and ``VehicleState`` topic), so that a live monitor's
statuses are not mixed with the recorded ones; ``--all-topics`` replays everything. The recorded CDR
bytes are published as they are (a topic recorded before fields were appended to its type is
re-encoded in the installed layout first, the new fields unknown:
:mod:`vehstab_core.logs.upgrade`): rclpy's ``Publisher.publish`` accepts ``bytes`` and hands them to
``rcl_publish_serialized_message`` (rclpy ``publisher.py``, Kilted), so nothing is deserialised.
Each publisher offers the recorded publisher's reliability and durability with a ``keep_last``
depth of ``--qos-depth``. Timing follows the recorded receive times divided by ``--rate``, on the
steady clock; ``--clock HZ`` also publishes ``/clock`` (``rosgraph_msgs/Clock``) with the recorded
time at that rate, for nodes with ``use_sim_time``.

Exit status: 0 when done (or after SIGINT/SIGTERM), 2 for a bad file or option (one line on stderr
naming the file and the problem, no traceback), 1 if a subscriber awaited with
``--wait-for-subscriber`` did not appear within ``--wait-timeout``.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock
from vehstab_core.errors import VehstabError
from vehstab_core.logs.replay import ReplayOptions, ReplayPlan, parse_remap, plan_replay
from vehstab_core.logs.ros2msg import default_definition_source

from vehstab_ros.log_topics import StopSignal, init_without_signals, message_class, rclpy_qos

_NS = 1_000_000_000
_SLICE_NS = 50_000_000  # longest uninterrupted wait, so that a signal is noticed quickly


def build_parser() -> argparse.ArgumentParser:
    """Arguments of ``replay`` (ROS arguments after ``--ros-args`` are removed first)."""
    p = argparse.ArgumentParser(prog="replay", description=__doc__.splitlines()[0])
    p.add_argument("log", help="MCAP log (ros2 profile) to replay")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1)")
    p.add_argument("--start", type=float, default=0.0, metavar="S",
                   help="start this many seconds after the log's first message")
    p.add_argument("--end", type=float, default=None, metavar="S",
                   help="stop this many seconds after the log's first message")
    p.add_argument("--loop", action="store_true", help="repeat until stopped")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--all-topics", action="store_true",
                       help="replay every topic (default: VehicleCommand and VehicleState only)")
    which.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                       help="replay exactly these recorded topics")
    p.add_argument("--remap", nargs="+", default=[], metavar="FROM=TO",
                   help="publish recorded topic FROM on TO (ROS's own --ros-args -r FROM:=TO "
                        "works as well)")
    p.add_argument("--clock", type=float, nargs="?", const=100.0, default=None, metavar="HZ",
                   help="publish /clock with the recorded time at HZ (default 100 if given)")
    p.add_argument("--qos-depth", type=int, default=1000, help="keep_last depth of the publishers")
    p.add_argument("--wait-for-subscriber", nargs="+", default=[], metavar="TOPIC",
                   help="start only once each of these (published) topics is matched with its "
                        "subscribers (every one the ROS graph shows, at least one)")
    p.add_argument("--wait-timeout", type=float, default=30.0, metavar="S",
                   help="how long to wait for them (default 30 s)")
    return p


class Replayer:
    """Publishers for a :class:`ReplayPlan` and the loop that keeps its time."""

    def __init__(self, node: Node, plan: ReplayPlan, qos_depth: int,
                 clock_hz: float | None) -> None:
        self.node = node
        self.plan = plan
        self.publishers: dict[str, Any] = {}
        for topic in plan.topics.values():
            cls = message_class(topic.type_name)
            self.publishers[topic.recorded] = node.create_publisher(
                cls, topic.published, rclpy_qos(topic.qos, qos_depth))
        self.clock_period_ns = round(_NS / clock_hz) if clock_hz else None
        self.clock_pub = (node.create_publisher(Clock, "/clock", QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE)) if clock_hz else None)
        self.published = 0

    def wait_for_subscribers(self, topics: Sequence[str], timeout_s: float,
                             stop: StopSignal | None = None) -> list[str]:
        """Wait until the publisher of each published topic in ``topics`` is matched with every
        subscription the ROS graph shows on it (at least one); returns the topics with none.

        Every shown one, not just one: an endpoint of a process that just exited can linger in
        the graph, and must not stand in for the subscriber that is awaited. After ``timeout_s``
        a topic with at least one matched subscription counts as ready (a subscription with
        incompatible QoS never matches), with a warning.
        """
        by_name = {t.published: self.publishers[t.recorded] for t in self.plan.topics.values()}
        unknown = [t for t in topics if t not in by_name]
        if unknown:
            raise VehstabError(f"--wait-for-subscriber {' '.join(unknown)}: not replayed "
                               f"(replaying {', '.join(by_name)})")

        def pending(topic: str) -> bool:
            matched = by_name[topic].get_subscription_count()
            return matched == 0 or matched < len(self.node.get_subscriptions_info_by_topic(topic))

        deadline = time.monotonic() + timeout_s
        while True:
            waiting = [t for t in topics if pending(t)]
            if not waiting or not rclpy.ok() or (stop is not None and stop.requested):
                return []
            if time.monotonic() >= deadline:
                partial = [t for t in waiting if by_name[t].get_subscription_count() > 0]
                for t in partial:
                    print(f"replay: warning: {t}: not matched with every subscription in the "
                          f"graph after {timeout_s:g} s; starting", file=sys.stderr)
                return [t for t in waiting if t not in partial]
            time.sleep(0.02)  # discovery runs in the middleware's threads

    def run(self, stop: StopSignal | None = None) -> None:
        """Publish every scheduled message at its time; returns at the end or on shutdown.

        ``/clock`` between two messages is the next message's log time minus the wall time
        still to wait (times the rate): continuous, and exact when a message goes out.
        """
        t0 = time.monotonic_ns()
        next_clock = t0 if self.clock_pub is not None else None
        rate = self.plan.options.rate
        for item in self.plan.schedule():
            due = t0 + item.offset_ns
            while True:
                now = time.monotonic_ns()
                if next_clock is not None and next_clock <= now:
                    self._clock(max(item.log_time_ns - round(max(due - now, 0) * rate), 0))
                    next_clock = now + self.clock_period_ns
                if now >= due:
                    break
                if not rclpy.ok() or (stop is not None and stop.requested):
                    return
                wake = due if next_clock is None else min(due, next_clock)
                time.sleep(min(wake - now, _SLICE_NS) / _NS)
            self.publishers[item.topic.recorded].publish(item.data)
            self.published += 1

    def _clock(self, t_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), _NS)
        self.clock_pub.publish(msg)


def main(argv: Sequence[str] | None = None) -> int:
    """Replay a log; see the module docstring for the exit status."""
    argv = list(sys.argv if argv is None else argv)
    args = build_parser().parse_args(remove_ros_args(argv)[1:])
    try:
        if args.qos_depth < 1:
            raise VehstabError(f"--qos-depth must be >= 1, got {args.qos_depth}")
        if args.clock is not None and not args.clock > 0:
            raise VehstabError(f"--clock must be > 0 Hz, got {args.clock}")
        options = ReplayOptions(
            rate=args.rate, start_offset_s=args.start, end_offset_s=args.end, loop=args.loop,
            topics=tuple(args.topics) if args.topics else None, all_topics=args.all_topics,
            remap=parse_remap(args.remap))
        # the installed definitions: a log of an older layout is republished in the current one
        plan = plan_replay(args.log, options, default_definition_source())
    except VehstabError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return 2
    stop = init_without_signals(argv)
    node = None
    started = time.monotonic()
    try:
        node = Node("vehstab_replay")
        replayer = Replayer(node, plan, args.qos_depth, args.clock)
        topics = ", ".join(f"{t.recorded}" + (f" -> {t.published}" if t.published != t.recorded
                                              else "")
                           + (" (older layout: appended fields unknown)" if t.upgrade else "")
                           for t in plan.topics.values())
        print(f"replay: {plan.path}: {topics}", file=sys.stderr)
        missing = replayer.wait_for_subscribers(args.wait_for_subscriber, args.wait_timeout,
                                                stop)
        if stop.requested:
            return 0
        if missing:
            print(f"replay: error: no subscriber on {', '.join(missing)} within "
                  f"{args.wait_timeout:g} s", file=sys.stderr)
            return 1
        started = time.monotonic()
        replayer.run(stop)
        print(f"replay: published {replayer.published} messages in "
              f"{time.monotonic() - started:.2f} s", file=sys.stderr)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except VehstabError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return 2
    finally:
        plan.close()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
