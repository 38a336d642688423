"""Recorder: raw (serialised) subscriptions to a list of topics, written to MCAP files.

``ros2 run vehstab_ros recorder [--ros-args -p output_dir:=out -p topics:="[...]"
...]``; the default topics are relative (``vehstab/state`` ...: ``/vehstab/...`` in the default
namespace, ``/car1/vehstab/...`` with ``-r __ns:=/car1``) plus ``/diagnostics``.; parameters: :data:`RECORDER_SPECS` (``recorder.*``, with units and ranges) and ``preset``
(default ``vehicle``: its name and model hash go into the metadata record).

Every configured topic is subscribed with ``raw=True`` once a publisher appears in the ROS graph
(its type is taken from the graph), with a QoS that matches every publisher's offered QoS
(:func:`vehstab_core.logs.recording.subscription_qos`: best-effort as soon as one publisher is
best-effort) and a deep ``keep_last`` queue (``recorder.queue_depth``). The graph is checked again
every ``recorder.discovery_period_s``: a topic whose publishers appear later is picked up then, and
a subscription is recreated when a new publisher needs a different QoS (messages in flight during
the switch may be lost; the channel keeps the QoS of the publishers seen first, later files of a
split recording the updated list). The CDR bytes go unchanged into
:class:`vehstab_core.logs.writer.McapLogWriter`: profile ``ros2``, one channel per topic with the
publishers' offered QoS, log time = receive time (system clock), publish time = the message's
``header.stamp``, a ``vehstab`` metadata record (preset, region hash, software version), zstd
chunks, new timestamped files by size and duration.

Worst-case loss after ``kill -9``: the messages received since the last flushed chunk. A chunk is
flushed when it reaches ``recorder.chunk_size_bytes`` and at the latest
``recorder.flush_interval_s`` after the previous flush (checked on every message and by a timer
every ``recorder.flush_check_period_s``), so at most ``flush_interval_s + flush_check_period_s``
seconds of messages are lost (1.25 s with the defaults); flushed data is in the operating
system's page cache and survives the process. SIGINT and SIGTERM finish the file (summary and
footer) and exit with status 0.

A directory that cannot be created or written, or a full disk, is an ERROR on ``/diagnostics``
(status ``<node name>: recording``, e.g. ``recorder: recording``, from
:class:`vehstab_ros.diagnostics.Updater`; hardware_id the node's full name) and in the log,
once per distinct error; the node stays up, counts
the messages it cannot record, and tries again with a new file every ``recorder.retry_period_s``.
"""
from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from vehstab_core.errors import VehstabError
from vehstab_core.logs.errors import LogFileError
from vehstab_core.logs.writer import (
    McapLogWriter,
    QosProfile,
    RecordingInfo,
    WriterOptions,
    cdr_header_stamp_ns,
)
from vehstab_core.logs.recording import has_header_first, subscription_qos
from vehstab_core.logs.ros2msg import default_definition_source

from vehstab_core.model.params import load_preset

from vehstab_ros import paths, topics
from vehstab_ros.diagnostics import ERROR, OK, WARN, DiagnosticStatusWrapper, Updater
from vehstab_ros.log_topics import message_class, offered_profile, rclpy_qos, run_until_signal
from vehstab_ros.settings import ParamSpec, SettingsError, declare, declare_preset

DEFAULT_TOPICS = [topics.COMMAND, topics.STATE, topics.STABILITY, topics.DIAGNOSTICS]
"""Relative names (the monitor's and the simulator's topics in the node's namespace) and
/diagnostics: ``/vehstab/...`` in the default namespace, as before."""
STATUS_TASK = "recording"
"""The recorder's diagnostics task: the status ``<node name>: recording``."""

_R = "recorder."
RECORDER_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(_R + "topics", DEFAULT_TOPICS, "names of the topics to record; relative ones are "
              "in the node's namespace, and remapping applies (as for the nodes' own topics)"),
    ParamSpec(_R + "output_dir", "out", "directory of the MCAP files (created if missing; "
              "relative to the working directory)"),
    ParamSpec(_R + "file_prefix", "vehstab", "file names are <prefix>_<UTC start>_<NNNN>.mcap"),
    ParamSpec(_R + "compression", "zstd", "chunk compression", choices=("zstd", "lz4", "none")),
    ParamSpec(_R + "chunk_size_bytes", 1024 * 1024, "a chunk is written when it holds this much "
              "(uncompressed)", (1, 1 << 30), unit="B"),
    ParamSpec(_R + "flush_interval_s", 1.0, "a pending chunk is written at the latest this long "
              "after the previous flush; bounds the loss after kill -9", (0.001, 3600.0),
              unit="s"),
    ParamSpec(_R + "flush_check_period_s", 0.25, "period of the timer that flushes when no "
              "message arrives", (0.001, 60.0), unit="s"),
    ParamSpec(_R + "fsync", False, "also fsync every flush (survives an OS crash, costs a disk "
              "round trip)"),
    ParamSpec(_R + "max_file_bytes", 0, "start a new file before the current one exceeds this; "
              "0: never", (0, 1 << 62), unit="B"),
    ParamSpec(_R + "max_file_duration_s", 0.0, "start a new file once the current one spans this "
              "much log time; 0: never", (0.0, 1e9), unit="s"),
    ParamSpec(_R + "queue_depth", 1000, "keep_last depth of every subscription", (1, 1 << 20),
              unit="messages"),
    ParamSpec(_R + "discovery_period_s", 0.5, "period of the ROS graph check for new publishers",
              (0.01, 60.0), unit="s"),
    ParamSpec(_R + "retry_period_s", 5.0, "after a write error, the time before trying a new "
              "file", (0.01, 3600.0), unit="s"),
    ParamSpec(_R + "diagnostics_period_s", 1.0, "period of the recorder's status on /diagnostics",
              (0.01, 60.0), unit="s"),
    ParamSpec(_R + "region_hash", "", "hash of the region file the monitor uses, for the "
              "metadata record; empty: the preset's model hash (what its region file must carry)"),
)
"""The recorder's parameters (``recorder.*``; the preset comes from ``preset``)."""



@dataclass
class _Topic:
    name: str
    type_name: str = ""
    subscription: Any = None
    requested: QosProfile | None = None
    offered: tuple[QosProfile, ...] = ()
    header_first: bool = False
    received: int = 0
    error: str = ""


@dataclass
class RecorderSummary:
    """What a recorder run wrote (printed on exit)."""

    paths: list[Path] = field(default_factory=list)
    messages: dict[str, int] = field(default_factory=dict)
    dropped: int = 0
    errors: list[str] = field(default_factory=list)


class Recorder(Node):
    """The recorder node (see the module docstring for parameters and guarantees)."""

    def __init__(self, *, context: Any = None, parameter_overrides: Any = None,
                 node_name: str = "recorder", **node_options: Any) -> None:
        super().__init__(node_name, context=context, parameter_overrides=parameter_overrides,
                         **node_options)
        preset, defaults = declare_preset(self)
        p = {k[len(_R):]: v for k, v in declare(self, RECORDER_SPECS, defaults).items()}
        if not p["region_hash"]:
            p["region_hash"] = load_preset(paths.preset_file(preset)).hash
        self._preset = preset
        names = self._resolve_topics(list(p["topics"]))
        self._options = WriterOptions(
            compression=p["compression"], chunk_size=int(p["chunk_size_bytes"]),
            flush_interval_s=float(p["flush_interval_s"]), fsync=bool(p["fsync"]),
            max_file_bytes=int(p["max_file_bytes"]) or None,
            max_file_duration_s=float(p["max_file_duration_s"]) or None,
            file_prefix=p["file_prefix"],
        )
        self._depth = int(p["queue_depth"])
        subscription_qos((), self._depth)  # validates the depth
        self._retry_period_s = float(p["retry_period_s"])
        self._flush_check_period_s = float(p["flush_check_period_s"])
        self._output_dir = Path(p["output_dir"])
        self._info = RecordingInfo(preset=preset, region_hash=p["region_hash"])
        self._definitions = default_definition_source()
        self._topics = {t: _Topic(t) for t in dict.fromkeys(names)}
        self._writer: McapLogWriter | None = None
        self._error = ""
        self._reported: set[str] = set()
        self._next_retry = 0.0
        self.summary = RecorderSummary()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diagnostics = Updater(self, float(p["diagnostics_period_s"]), clock=self._steady)
        self._diagnostics.hardware_id = self.get_fully_qualified_name()
        self._diagnostics.add(STATUS_TASK, self._diagnose)
        self._open_writer()
        self._discover()
        self.create_timer(float(p["discovery_period_s"]), self._discover, clock=self._steady)
        self.create_timer(float(p["flush_check_period_s"]), self._flush_if_due,
                          clock=self._steady)

    # -- properties ------------------------------------------------------------------------
    @property
    def worst_case_loss_s(self) -> float:
        """Longest span of messages a ``kill -9`` can lose [s]."""
        return self._options.flush_interval_s + self._flush_check_period_s

    def _resolve_topics(self, names: list[str]) -> list[str]:
        """Fully qualified names of ``recorder.topics`` (namespace and remapping applied)."""
        if not names:
            raise SettingsError(f"parameter topics: must be a non-empty list of topic names")
        out = []
        for name in names:
            try:
                out.append(self.resolve_topic_name(name))
            except RuntimeError as exc:  # rclpy's RCLError: "failed to resolve name: ..."
                raise SettingsError(f"parameter topics: {name!r} is not a valid topic "
                                    f"name ({exc})") from None
        return out

    @property
    def topics(self) -> list[str]:
        """The configured topics."""
        return list(self._topics)

    def received(self, topic: str) -> int:
        """Messages received on ``topic`` so far (recorded or not); 0 for an unknown topic."""
        t = self._topics.get(topic)
        return t.received if t is not None else 0

    def subscribed(self, topic: str) -> bool:
        """True once ``topic`` (a configured one) has its subscription and it is matched with a
        publisher (DDS delivers to it from then on)."""
        t = self._topics.get(topic)
        return t is not None and t.subscription is not None and (
            t.subscription.get_publisher_count() >= 1)

    @property
    def current_path(self) -> Path | None:
        """File being written, if any."""
        return self._writer.current_path if self._writer is not None else None

    # -- writer ------------------------------------------------------------------------------
    def _open_writer(self) -> None:
        try:
            self._writer = McapLogWriter(self._output_dir, self._definitions, self._info,
                                         self._options)
        except LogFileError as exc:
            self._fail(exc)
            return
        self._error = ""
        for topic in self._topics.values():
            if topic.subscription is not None:
                self._declare(topic)
        self.get_logger().info(f"recording {', '.join(self._topics)} into "
                               f"{self._writer.current_path}")

    def _declare(self, topic: _Topic) -> None:
        if self._writer is None:
            return
        try:
            self._writer.declare_topic(topic.name, topic.type_name, topic.offered)
        except LogFileError as exc:
            self._fail(exc)

    def _fail(self, exc: BaseException) -> None:
        """Stop writing after an error: report it once, release the file, retry later."""
        text = str(exc)
        self._error = text
        if text not in self._reported:
            self._reported.add(text)
            self.summary.errors.append(text)
            self.get_logger().error(f"cannot record: {text}; retrying every "
                                    f"{self._retry_period_s:g} s")
        if self._writer is not None:
            self._collect(self._writer)
            self._writer = None
        self._next_retry = time.monotonic() + self._retry_period_s
        self._publish_diagnostics()

    def _collect(self, writer: McapLogWriter) -> None:
        try:
            result = writer.close()
        except LogFileError as exc:
            if str(exc) not in self._reported:
                self._reported.add(str(exc))
                self.summary.errors.append(str(exc))
                self.get_logger().error(str(exc))
            result = None
        self.summary.paths += [p for p in writer.paths if p not in self.summary.paths]
        if result is not None:
            for t, n in result.message_counts.items():
                self.summary.messages[t] = self.summary.messages.get(t, 0) + n

    def close(self) -> RecorderSummary:
        """Finish the current file (summary, footer); idempotent. Returns what was written."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            self._collect(writer)
        return self.summary

    def destroy_node(self) -> None:
        """Finish the file (if still open), then destroy the node."""
        self.close()
        super().destroy_node()

    # -- subscriptions -----------------------------------------------------------------------
    def _discover(self) -> None:
        types = dict(self.get_topic_names_and_types())
        for topic in self._topics.values():
            names = types.get(topic.name)
            if not names:
                continue
            if len(names) > 1 or (topic.type_name and names[0] != topic.type_name):
                text = f"{topic.name} has publishers of several types ({', '.join(names)}): " \
                       f"recording {topic.type_name or names[0]} only"
                if text != topic.error:
                    topic.error = text
                    self.get_logger().warning(text)
            type_name = topic.type_name or names[0]
            try:
                infos = self.get_publishers_info_by_topic(topic.name)
            except rclpy.exceptions.InvalidTopicNameException:
                continue
            # (the recorder's own /diagnostics publisher counts too: its status is recorded)
            offered = tuple(offered_profile(i.qos_profile) for i in infos
                            if i.topic_type == type_name)
            if not offered:
                continue
            wanted = subscription_qos(offered, self._depth)
            if topic.subscription is not None and wanted == topic.requested:
                continue
            self._subscribe(topic, type_name, offered, wanted)

    def _subscribe(self, topic: _Topic, type_name: str, offered: tuple[QosProfile, ...],
                   wanted: QosProfile) -> None:
        try:
            cls = message_class(type_name)
            self._definitions.schema_data(type_name)  # the log needs its definition
        except (VehstabError, LogFileError) as exc:
            if str(exc) != topic.error:
                topic.error = str(exc)
                self.get_logger().error(f"cannot record {topic.name}: {exc}")
            return
        if topic.subscription is not None:
            self.destroy_subscription(topic.subscription)
            self.get_logger().info(f"{topic.name}: publishers changed, resubscribing with "
                                   f"{wanted.reliability}")
        first = not topic.type_name
        topic.type_name = type_name
        topic.offered = offered
        topic.requested = wanted
        topic.header_first = has_header_first(self._definitions, type_name)
        topic.error = ""
        topic.subscription = self.create_subscription(
            cls, topic.name, lambda data, t=topic: self._on_message(t, data),
            rclpy_qos(wanted), raw=True)
        if first:
            self._declare(topic)
            self.get_logger().info(f"subscribed {topic.name} ({type_name}, {wanted.reliability}, "
                                   f"depth {wanted.depth})")

    def _on_message(self, topic: _Topic, data: bytes) -> None:
        log_ns = time.time_ns()
        topic.received += 1
        writer = self._writer
        if writer is None:
            self.summary.dropped += 1
            self._retry_if_due()
            return
        publish_ns = log_ns
        if topic.header_first:
            try:
                publish_ns = cdr_header_stamp_ns(data)
            except LogFileError:
                publish_ns = log_ns
            if publish_ns < 0:
                publish_ns = log_ns
        try:
            writer.write(topic.name, topic.type_name, data, log_ns, publish_ns)
        except LogFileError as exc:
            self.summary.dropped += 1
            self._fail(exc)

    # -- timers ------------------------------------------------------------------------------
    def _flush_if_due(self) -> None:
        if self._writer is None:
            self._retry_if_due()
            return
        try:
            self._writer.flush_if_due()
        except LogFileError as exc:
            self._fail(exc)

    def _retry_if_due(self) -> None:
        if self._writer is None and time.monotonic() >= self._next_retry:
            self._open_writer()
            if self._writer is None:
                self._next_retry = time.monotonic() + self._retry_period_s

    def _diagnose(self, stat: DiagnosticStatusWrapper) -> DiagnosticStatusWrapper:
        """The diagnostics task ``recording`` (every ``recorder.diagnostics_period_s``)."""
        writer = self._writer
        missing = [t.name for t in self._topics.values() if t.subscription is None]
        if writer is None:
            stat.summary(ERROR, f"not recording: {self._error}")
        elif missing:
            stat.summary(WARN, f"recording; no publisher yet on {', '.join(missing)}")
        else:
            stat.summary(OK, "recording")
        stat.add("file", writer.current_path if writer is not None else "")
        stat.add("messages", writer.message_count if writer is not None else 0)
        stat.add("flushed_messages", writer.flushed_message_count if writer is not None else 0)
        stat.add("dropped", self.summary.dropped)
        stat.add("worst_case_loss_s", f"{self.worst_case_loss_s:g}")
        for t in self._topics.values():
            stat.add(f"received {t.name}", t.received)
            stat.add(f"publishers {t.name}",
                     t.subscription.get_publisher_count() if t.subscription is not None else 0)
            if t.error:
                stat.add(f"error {t.name}", t.error)
        return stat

    def _publish_diagnostics(self) -> None:
        try:
            self._diagnostics.force_update()
        except Exception:  # the context may be shutting down  # noqa: BLE001
            pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run the recorder until SIGINT/SIGTERM; exit status 0 after finishing the file."""
    argv = list(sys.argv if argv is None else argv)
    extra = remove_ros_args(argv)[1:]
    if extra:
        print(f"recorder: error: unexpected arguments {extra}; settings are ROS parameters "
              "(--ros-args -p output_dir:=DIR ...)", file=sys.stderr)
        return 2
    def close(node: Recorder) -> None:
        summary = node.close()
        for path in summary.paths:
            print(f"recorder: wrote {path}", file=sys.stderr)
        total = sum(summary.messages.values())
        print(f"recorder: {total} messages recorded, {summary.dropped} not recorded"
              + (f"; errors: {'; '.join(summary.errors)}" if summary.errors else ""),
              file=sys.stderr)

    # a signal must not interrupt a callback mid-file
    return run_until_signal(argv, Recorder, (SettingsError, VehstabError, paths.InstallationError),
                            lambda exc: f"recorder: invalid parameter: {exc}", close)


if __name__ == "__main__":
    sys.exit(main())
