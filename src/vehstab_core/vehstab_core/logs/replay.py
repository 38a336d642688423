"""What a replay of an MCAP log publishes, and when (no ROS): topic choice, remapping, timing.

:func:`plan_replay` opens and checks a finished ``ros2``-profile log (ours or any other with the
same types), chooses the topics and returns a :class:`ReplayPlan`, whose
:meth:`ReplayPlan.schedule` yields every message with the time after the start at which to publish
it. The replay node (``vehstab_ros.replay``) only creates publishers and keeps that time.

* Topics: by default only the *inputs* of the monitor, i.e. every topic of type
  ``vehstab_msgs/msg/VehicleCommand`` or ``vehstab_msgs/msg/VehicleState`` (whatever its name),
  so that a live monitor's output is not mixed with the recorded one; ``all_topics`` replays every
  topic; ``topics`` names them explicitly.
* Timing: the recorded log times (receive times), relative to the start, divided by ``rate``;
  ``start_offset_s`` and ``end_offset_s`` cut the log (seconds after its first message);
  ``loop`` repeats the cut, each pass starting one mean message interval after the last message of
  the previous one.
* Remapping: ``{recorded topic: published topic}``.
* Old layouts: given the current message definitions, a topic recorded with an older layout of
  its type (fields appended since) is re-encoded in the current one, the appended fields
  "unknown" (:mod:`vehstab_core.logs.upgrade`); a layout that is not a prefix of the current one
  is refused.

Bad input raises the :class:`vehstab_core.errors.LogFileError` subclass of its cause, with a
message that names the file; a bad option raises :class:`vehstab_core.errors.ConfigError`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ConfigError
from .errors import LogFormatError, LogSchemaError
from .reader import McapLogReader, TopicInfo
from .ros2msg import MessageDefinitionSource
from .upgrade import layout_upgrade
from .writer import QosProfile

__all__ = ["INPUT_TYPES", "ReplayOptions", "ReplayTopic", "ScheduledMessage", "ReplayPlan",
           "plan_replay", "parse_remap"]

INPUT_TYPES = ("vehstab_msgs/msg/VehicleCommand", "vehstab_msgs/msg/VehicleState")
"""Types replayed by default: the monitor's and the simulator's inputs."""
_NS = 1_000_000_000


@dataclass(frozen=True)
class ReplayOptions:
    """How to replay a log (all times in seconds of the log's own time line)."""

    rate: float = 1.0
    """Speed factor: 2 plays twice as fast [-], > 0."""
    start_offset_s: float = 0.0
    """Skip the messages before this time after the first message [s], >= 0."""
    end_offset_s: float | None = None
    """Stop before this time after the first message [s]; None: to the end."""
    loop: bool = False
    """Repeat the (cut) log until stopped."""
    topics: tuple[str, ...] | None = None
    """Replay exactly these recorded topics; None: the default choice (see ``all_topics``)."""
    all_topics: bool = False
    """Replay every topic (ignored when ``topics`` is given)."""
    remap: Mapping[str, str] = field(default_factory=dict)
    """Recorded topic -> published topic."""

    def __post_init__(self) -> None:
        if not (self.rate > 0.0 and math.isfinite(self.rate)):
            raise ConfigError(f"rate must be > 0 and finite, got {self.rate!r}")
        if not (self.start_offset_s >= 0.0 and math.isfinite(self.start_offset_s)):
            raise ConfigError(f"start offset must be >= 0 s, got {self.start_offset_s!r}")
        if self.end_offset_s is not None and not (
                math.isfinite(self.end_offset_s) and self.end_offset_s > self.start_offset_s):
            raise ConfigError(f"end offset must be after the start offset "
                              f"({self.start_offset_s} s), got {self.end_offset_s!r}")
        for src, dst in self.remap.items():
            for name in (src, dst):
                if not name.startswith("/") or name.endswith("/") or " " in name:
                    raise ConfigError(f"remapping {src!r} -> {dst!r}: topics must be absolute "
                                      "ROS names")


def parse_remap(items: Sequence[str]) -> dict[str, str]:
    """``["/a=/b", ...]`` -> ``{"/a": "/b", ...}``; :class:`ConfigError` on a malformed item.

    (``=``, not ROS's ``:=``: a bare ``a:=b`` on a node's command line is taken by rcl as a
    remapping rule of the node itself.)
    """
    out: dict[str, str] = {}
    for item in items:
        src, sep, dst = item.partition("=")
        if not sep or not src or not dst:
            raise ConfigError(f"remapping {item!r} is not FROM=TO")
        out[src] = dst
    return out


@dataclass(frozen=True)
class ReplayTopic:
    """One replayed topic."""

    recorded: str
    """Topic name in the log."""
    published: str
    """Topic name it is published on (after remapping)."""
    type_name: str
    """``pkg/msg/Type``."""
    qos: QosProfile
    """The recorded publisher's offered QoS (the first one; a default if none was recorded)."""
    message_count: int
    """Messages of the topic in the whole log."""
    upgrade: Callable[[bytes], bytes] | None = field(default=None, compare=False)
    """Recorded CDR -> the current layout, for a log recorded before fields were appended;
    None: published as recorded."""


@dataclass(frozen=True)
class ScheduledMessage:
    """A message and when to publish it."""

    offset_ns: int
    """Wall time after the start of the replay at which to publish it [ns] (rate applied)."""
    topic: ReplayTopic
    """Where it goes."""
    data: bytes
    """The CDR bytes as recorded (in the current layout if the topic's was older)."""
    log_time_ns: int
    """Its recorded log time [ns] (the replayed clock, for ``/clock``)."""
    loop: int
    """Pass number, from 0."""


@dataclass
class ReplayPlan:
    """An opened, checked log and the chosen topics; iterate :meth:`schedule`. Close it after use."""

    path: Path
    topics: dict[str, ReplayTopic]
    """Replayed topics by recorded name."""
    start_ns: int
    """First replayed log time [ns] (the log's first message plus the start offset)."""
    end_ns: int | None
    """Replayed log times are before this [ns]; None: to the end."""
    options: ReplayOptions
    reader: McapLogReader

    def close(self) -> None:
        """Release the file."""
        self.reader.close()

    def __enter__(self) -> ReplayPlan:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def schedule(self) -> Iterator[ScheduledMessage]:
        """Messages in log-time order with their publish offsets; endless with ``loop``.

        Raises :class:`LogFormatError` (naming the file) if a chunk cannot be read, and also if a
        loop pass yields no message at all (which would otherwise spin forever).
        """
        rate = self.options.rate
        base_ns = 0
        loop = 0
        while True:
            first = last = None
            count = 0
            for m in self.reader.messages(list(self.topics), self.start_ns, self.end_ns):
                if first is None:
                    first = m.log_time_ns
                last = m.log_time_ns
                count += 1
                offset = base_ns + round((m.log_time_ns - self.start_ns) / rate)
                topic = self.topics[m.topic]
                data = m.data if topic.upgrade is None else topic.upgrade(m.data)
                yield ScheduledMessage(offset, topic, data, m.log_time_ns, loop)
            if not self.options.loop:
                return
            if first is None or last is None:
                raise LogFormatError(f"{self.path}: nothing to replay in the chosen interval")
            gap = (last - first) / max(count - 1, 1) if count > 1 else 0.1 * _NS
            base_ns += round((last - self.start_ns + gap) / rate)
            loop += 1


def _choose(path: Path, topics: Mapping[str, TopicInfo], options: ReplayOptions) -> list[str]:
    if options.topics is not None:
        missing = [t for t in options.topics if t not in topics]
        if missing:
            raise LogSchemaError(f"{path}: no topic {', '.join(missing)} in the log "
                                 f"(has: {', '.join(sorted(topics)) or 'none'})")
        return list(dict.fromkeys(options.topics))
    if options.all_topics:
        return sorted(topics)
    chosen = sorted(t for t, info in topics.items() if info.type_name in INPUT_TYPES)
    if not chosen:
        raise LogSchemaError(
            f"{path}: no VehicleCommand or VehicleState topic to replay (has: "
            f"{', '.join(f'{t} ({i.type_name})' for t, i in sorted(topics.items())) or 'none'}); "
            "name topics explicitly or replay all of them")
    return chosen


def _upgrade(path: Path, info: TopicInfo, definitions: MessageDefinitionSource | None
             ) -> Callable[[bytes], bytes] | None:
    """The topic's converter to the current layout (None: as recorded, or no definition)."""
    if definitions is None or not info.schema_text:
        return None
    try:
        current = definitions.schema_text(info.type_name)
    except LogSchemaError:  # not one we know: published as recorded, for its installed class
        return None
    try:
        return layout_upgrade(info.type_name, info.schema_text, current)
    except LogSchemaError as exc:
        raise LogSchemaError(f"{path}: topic {info.topic}: {exc}") from None


def plan_replay(path: str | os.PathLike[str], options: ReplayOptions | None = None,
                definitions: MessageDefinitionSource | None = None) -> ReplayPlan:
    """Open ``path``, check it and choose what to replay (see the module docstring).

    ``definitions``: the current message definitions (the installed ones in the replay node);
    with them, topics recorded in an older layout are re-encoded in the current one.

    Raises
    ------
    LogFileError
        Missing, not MCAP, truncated/unfinished, another profile, no replayable topic, or a
        topic without a ``ros2msg``/``cdr`` schema.
    """
    opts = options if options is not None else ReplayOptions()
    reader = McapLogReader(path)
    try:
        summary = reader.summary
        names = _choose(reader.path, summary.topics, opts)
        unknown = sorted(set(opts.remap) - set(names))
        if unknown:
            raise LogSchemaError(f"{reader.path}: remapped topic(s) {', '.join(unknown)} are not "
                                 f"replayed (replaying: {', '.join(names)})")
        chosen: dict[str, ReplayTopic] = {}
        for name in names:
            info = summary.topics[name]
            if info.schema_encoding != "ros2msg" or info.message_encoding != "cdr":
                raise LogSchemaError(
                    f"{reader.path}: topic {name} is {info.schema_encoding or 'no schema'}/"
                    f"{info.message_encoding}, not ros2msg/cdr: cannot be published in ROS 2")
            qos = info.qos_profiles[0] if info.qos_profiles else QosProfile()
            chosen[name] = ReplayTopic(name, opts.remap.get(name, name), info.type_name, qos,
                                       info.message_count, _upgrade(reader.path, info,
                                                                    definitions))
        published = [t.published for t in chosen.values()]
        if len(set(published)) != len(published):
            raise ConfigError(f"remapping sends two topics to one name: {published}")
        start = summary.start_time_ns + round(opts.start_offset_s * _NS)
        end = (summary.start_time_ns + round(opts.end_offset_s * _NS)
               if opts.end_offset_s is not None else None)
        return ReplayPlan(reader.path, chosen, start, end, opts, reader)
    except BaseException:
        reader.close()
        raise
