"""Write serialised ROS 2 messages to MCAP files with the ``ros2`` profile, without ROS.

Two layers:

* :class:`McapFileWriter` writes one MCAP file to a binary stream: schema ``pkg/msg/Type``
  (encoding ``ros2msg``, full concatenated definition), one channel per topic (encoding ``cdr``,
  complete ``offered_qos_profiles`` metadata), a ``vehstab`` metadata record, zstd chunks, and a
  chunk flushed at least every ``flush_interval_s`` so that a killed process loses at most that.
* :class:`McapLogWriter` writes a sequence of such files into a directory, starting a new,
  timestamped file when the current one reaches a size or a duration.

Both take the CDR bytes as they come off the wire (a raw subscription), so recording costs no
deserialisation. Failures to create or write a file raise :class:`LogWriteError` (a
:class:`vehstab_core.errors.LogFileError`) naming the file; after one, the writer refuses further
messages with the same error instead of retrying on every message.

Worst-case loss after ``kill -9``: the messages written since the last flushed chunk, i.e. at most
``flush_interval_s`` seconds of data, plus one polling period if messages stop arriving and the
caller flushes from a timer (:meth:`McapLogWriter.flush_if_due`). Data already flushed sits in the
operating system's page cache and survives the process; only an OS crash or power loss needs
``fsync=True``.
"""

from __future__ import annotations

import datetime as _dt
import errno
import io
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import IO, Literal, TypeVar

import yaml
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from ..errors import ConfigError
from .errors import LogSchemaError, LogWriteError
from .ros2msg import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    MessageDefinitionSource,
    normalize_type_name,
)

__all__ = [
    "PROFILE",
    "METADATA_NAME",
    "QosProfile",
    "RecordingInfo",
    "WriterOptions",
    "WriteSummary",
    "McapFileWriter",
    "McapLogWriter",
    "qos_profiles_yaml",
    "parse_qos_profiles_yaml",
    "software_version",
    "cdr_header_stamp_ns",
]

PROFILE = "ros2"
"""MCAP profile of every file written here."""
METADATA_NAME = "vehstab"
"""Name of the metadata record with the preset, region hash and software version."""

_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = ("system_default", "automatic", "manual_by_topic", "unknown", "best_available")
_NS = 1_000_000_000
_MESSAGE_OVERHEAD = 31 + 16  # message record header, plus its entry in the message index [bytes]


@dataclass(frozen=True)
class QosProfile:
    """One publisher's offered QoS, as stored in a channel's ``offered_qos_profiles``.

    Policy names are rmw's strings (``rmw_qos_*_policy_to_str``), the form rosbag2 writes from
    metadata version 9 (Iron) on and reads back; durations are ``(sec, nsec)``, ``(0, 0)`` being
    rmw's "unspecified" default. The nodes build one from
    ``node.get_publishers_info_by_topic(topic)[i].qos_profile``.
    """

    history: str = "keep_last"
    """``keep_last``, ``keep_all``, ``system_default`` or ``unknown``."""
    depth: int = 10
    """Queue depth for ``keep_last`` [messages]."""
    reliability: str = "reliable"
    """``reliable``, ``best_effort``, ``system_default``, ``best_available`` or ``unknown``."""
    durability: str = "volatile"
    """``volatile``, ``transient_local``, ``system_default``, ``best_available`` or ``unknown``."""
    deadline: tuple[int, int] = (0, 0)
    """Deadline ``(sec, nsec)``."""
    lifespan: tuple[int, int] = (0, 0)
    """Lifespan ``(sec, nsec)``."""
    liveliness: str = "system_default"
    """``automatic``, ``manual_by_topic``, ``system_default``, ``best_available`` or ``unknown``."""
    liveliness_lease_duration: tuple[int, int] = (0, 0)
    """Liveliness lease duration ``(sec, nsec)``."""
    avoid_ros_namespace_conventions: bool = False
    """rmw's flag of the same name."""

    def __post_init__(self) -> None:
        for name, allowed in (
            ("history", _HISTORY),
            ("reliability", _RELIABILITY),
            ("durability", _DURABILITY),
            ("liveliness", _LIVELINESS),
        ):
            value = getattr(self, name)
            if value not in allowed:
                raise ConfigError(f"QoS {name} {value!r} is not one of {', '.join(allowed)}")
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 0:
            raise ConfigError(f"QoS depth must be an integer >= 0, got {self.depth!r}")
        for name in ("deadline", "lifespan", "liveliness_lease_duration"):
            value = getattr(self, name)
            if (
                len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in value)
            ):
                raise ConfigError(f"QoS {name} must be (sec, nsec) integers >= 0, got {value!r}")

    def to_dict(self) -> dict[str, object]:
        """The nine keys in rosbag2's order, durations as ``{sec, nsec}`` maps."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": {"sec": self.deadline[0], "nsec": self.deadline[1]},
            "lifespan": {"sec": self.lifespan[0], "nsec": self.lifespan[1]},
            "liveliness": self.liveliness,
            "liveliness_lease_duration": {
                "sec": self.liveliness_lease_duration[0],
                "nsec": self.liveliness_lease_duration[1],
            },
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> QosProfile:
        """Inverse of :meth:`to_dict`; :class:`ConfigError` on a missing or malformed key."""
        try:
            def duration(key: str) -> tuple[int, int]:
                value = data[key]
                if not isinstance(value, Mapping):
                    raise TypeError(f"{key} is not a {{sec, nsec}} map")
                return (int(value["sec"]), int(value["nsec"]))

            return cls(
                history=str(data["history"]),
                depth=int(data["depth"]),  # type: ignore[call-overload]
                reliability=str(data["reliability"]),
                durability=str(data["durability"]),
                deadline=duration("deadline"),
                lifespan=duration("lifespan"),
                liveliness=str(data["liveliness"]),
                liveliness_lease_duration=duration("liveliness_lease_duration"),
                avoid_ros_namespace_conventions=bool(data["avoid_ros_namespace_conventions"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"malformed QoS profile {dict(data)!r}: {exc}") from exc


def qos_profiles_yaml(profiles: Sequence[QosProfile]) -> str:
    """YAML list of complete profiles, the value of a channel's ``offered_qos_profiles``."""
    return yaml.safe_dump(
        [p.to_dict() for p in profiles], sort_keys=False, default_flow_style=False
    )


def parse_qos_profiles_yaml(text: str) -> tuple[QosProfile, ...]:
    """Parse an ``offered_qos_profiles`` value; :class:`ConfigError` unless a list of complete ones."""
    try:
        data = yaml.safe_load(text) if text.strip() else []
    except yaml.YAMLError as exc:
        raise ConfigError(f"offered_qos_profiles is not YAML: {exc}") from exc
    if not isinstance(data, list) or not all(isinstance(d, Mapping) for d in data):
        raise ConfigError("offered_qos_profiles is not a YAML list of maps")
    return tuple(QosProfile.from_dict(d) for d in data)


def cdr_header_stamp_ns(data: bytes) -> int:
    """``header.stamp`` [ns] of a CDR message whose first field is a ``std_msgs/Header``.

    Reads 8 bytes after the 4-byte encapsulation header (``int32 sec``, ``uint32 nanosec``, in
    the byte order it names), so a recorder gets the publish time without deserialising.
    Raises :class:`LogWriteError` if ``data`` is too short or not plain CDR.
    """
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        raise LogWriteError("not a CDR message with a std_msgs/Header first")
    order = "little" if data[1] == 1 else "big"
    sec = int.from_bytes(data[4:8], order, signed=True)
    nanosec = int.from_bytes(data[8:12], order)
    return sec * _NS + nanosec


def software_version() -> str:
    """Installed version of the ``vehstab_core`` distribution, or ``0+unknown``."""
    for dist in ("vehstab_core", "vehstab-core"):
        try:
            return version(dist)
        except PackageNotFoundError:
            continue
    return "0+unknown"


@dataclass(frozen=True)
class RecordingInfo:
    """What the ``vehstab`` metadata record of every file says about the recording."""

    preset: str = ""
    """Name of the vehicle preset (e.g. ``vehicle``)."""
    region_hash: str = ""
    """Hash of the region file the monitor used ('' if none)."""
    software_version: str = field(default_factory=software_version)
    """vehstab version that wrote the file."""
    extra: Mapping[str, str] = field(default_factory=dict)
    """Further string key/value pairs (must not reuse the keys above)."""

    def to_metadata(self) -> dict[str, str]:
        """The record's key/value map."""
        data = {
            "preset": self.preset,
            "region_hash": self.region_hash,
            "software_version": self.software_version,
        }
        for key, value in self.extra.items():
            if key in data:
                raise ConfigError(f"RecordingInfo.extra must not redefine {key!r}")
            data[str(key)] = str(value)
        return data


@dataclass(frozen=True)
class WriterOptions:
    """How files are chunked, compressed, flushed and split; defaults suit a 1 kHz recorder."""

    compression: Literal["zstd", "lz4", "none"] = "zstd"
    """Chunk compression."""
    chunk_size: int = 1024 * 1024
    """A chunk is written once its uncompressed contents exceed this [bytes]."""
    flush_interval_s: float = 1.0
    """A pending chunk is written at the latest this long after the last flush [s]; bounds the
    loss after ``kill -9``."""
    fsync: bool = False
    """Also ``os.fsync`` on every flush (survives an OS crash; costs a disk round trip)."""
    max_file_bytes: int | None = None
    """Start a new file before the current one would exceed this size [bytes]; None: never.
    The bound holds unless one message alone is larger."""
    max_file_duration_s: float | None = None
    """Start a new file once the current one spans this much log time [s]; None: never."""
    file_prefix: str = "vehstab"
    """File names are ``<prefix>_<YYYYmmddTHHMMSSZ>_<NNNN>.mcap``."""

    def __post_init__(self) -> None:
        if self.compression not in ("zstd", "lz4", "none"):
            raise ConfigError(f"compression must be zstd, lz4 or none, got {self.compression!r}")
        if isinstance(self.chunk_size, bool) or not isinstance(self.chunk_size, int) or (
            self.chunk_size < 1
        ):
            raise ConfigError(f"chunk_size must be a positive integer, got {self.chunk_size!r}")
        if not (self.flush_interval_s > 0.0 and self.flush_interval_s < float("inf")):
            raise ConfigError(f"flush_interval_s must be > 0 and finite, got {self.flush_interval_s!r}")
        if self.max_file_bytes is not None and (
            isinstance(self.max_file_bytes, bool)
            or not isinstance(self.max_file_bytes, int)
            or self.max_file_bytes < 4096
        ):
            raise ConfigError(f"max_file_bytes must be None or >= 4096, got {self.max_file_bytes!r}")
        if self.max_file_duration_s is not None and not (
            self.max_file_duration_s > 0.0 and self.max_file_duration_s < float("inf")
        ):
            raise ConfigError(
                f"max_file_duration_s must be None or > 0, got {self.max_file_duration_s!r}"
            )
        if not self.file_prefix or any(c in self.file_prefix for c in "/\\\0"):
            raise ConfigError(f"file_prefix must be a plain file-name part, got {self.file_prefix!r}")


@dataclass(frozen=True)
class WriteSummary:
    """What a writer wrote, returned by ``close()``."""

    paths: tuple[Path, ...]
    """Files written, in order (one for a :class:`McapFileWriter` given a path label)."""
    message_count: int
    """Messages written in total."""
    message_counts: Mapping[str, int]
    """Messages written per topic."""


_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}


def _library_identifier() -> str:
    return f"vehstab/{software_version()}; {LIBRARY_IDENTIFIER}"


_W = TypeVar("_W", bound="_ClosedOnExit")


class _ClosedOnExit:
    """What both writers share as context managers: ``with writer:`` closes it on the way out."""

    def close(self) -> WriteSummary:
        raise NotImplementedError

    def __enter__(self: _W) -> _W:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class McapFileWriter(_ClosedOnExit):
    """Writes one MCAP file (profile ``ros2``) to a binary stream.

    Parameters
    ----------
    stream
        Binary stream opened for writing. Closed by :meth:`close` if ``close_stream``.
    definitions
        Where the ``.msg`` definitions of the recorded types are found.
    info
        Contents of the ``vehstab`` metadata record.
    options
        Chunking, compression and flushing; the split options are ignored here.
    name
        How errors name the file (its path, usually).
    close_stream
        Close ``stream`` in :meth:`close` (the mcap writer's ``finish()`` does not).
    clock
        Monotonic clock for the flush interval [ns]; injectable for tests.
    """

    def __init__(
        self,
        stream: IO[bytes],
        definitions: MessageDefinitionSource,
        info: RecordingInfo | None = None,
        options: WriterOptions | None = None,
        *,
        name: str = "<stream>",
        close_stream: bool = True,
        clock: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        self._stream = stream
        self._definitions = definitions
        self._options = options if options is not None else WriterOptions()
        self._name = name
        self._close_stream = close_stream
        self._clock = clock
        self._schemas: dict[str, int] = {}
        self._type_names: dict[str, str] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._counts: dict[str, int] = {}
        self._message_count = 0
        self._flushed_count = 0
        self._first_log_ns: int | None = None
        self._last_log_ns: int | None = None
        self._pending_bytes = 0
        self._summary_reserve = 1024  # statistics, summary offsets, footer, magic (generous)
        self._error: LogWriteError | None = None
        self._closed = False
        if isinstance(stream, io.RawIOBase):  # buffer it here, so that close() flushes it
            self._stream = io.BufferedWriter(stream)
        self._writer = Writer(
            self._stream,
            chunk_size=self._options.chunk_size,
            compression=_COMPRESSION[self._options.compression],
        )
        try:
            with self._guard("start"):
                self._writer.start(profile=PROFILE, library=_library_identifier())
                self._writer.add_metadata(
                    METADATA_NAME, (info if info is not None else RecordingInfo()).to_metadata()
                )
                self._writer.flush()
        except LogWriteError:
            self._closed = True
            if close_stream:
                try:
                    self._stream.close()
                except OSError:
                    pass  # closing flushes again into the same failure; the fd is released
            raise
        self._last_flush_ns = self._clock()

    # -- properties -------------------------------------------------------------------------
    @property
    def name(self) -> str:
        """How errors name this file."""
        return self._name

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._closed

    @property
    def failed(self) -> bool:
        """True once a write failed; the writer then refuses further messages."""
        return self._error is not None

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._message_count

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        return dict(self._counts)

    @property
    def flushed_message_count(self) -> int:
        """Messages in chunks already handed to the operating system (survive ``kill -9``)."""
        return self._flushed_count

    @property
    def first_log_time_ns(self) -> int | None:
        """Log time of the first message [ns], None before the first message."""
        return self._first_log_ns

    @property
    def size_estimate(self) -> int:
        """Upper bound of the finished file's size if closed now [bytes]: bytes written, plus the
        pending chunk uncompressed with its message index, plus the summary section."""
        return self._tell() + self._pending_bytes + self._summary_reserve

    @property
    def topics(self) -> dict[str, str]:
        """Registered topics and their types (``pkg/msg/Type``)."""
        return {topic: type_name for topic, (_, type_name) in self._channels.items()}

    # -- writing ----------------------------------------------------------------------------
    def register_topic(
        self, topic: str, type_name: str, qos_profiles: Sequence[QosProfile] | None = None
    ) -> int:
        """Register ``topic`` (idempotent); returns its channel id.

        ``qos_profiles`` are the publishers' offered profiles; None or empty stores one default
        :class:`QosProfile` (reliable, volatile, keep_last 10), so the metadata is always complete.
        """
        self._check_open()
        full_type = self._type_names.get(type_name)
        if full_type is None:
            full_type = self._type_names[type_name] = normalize_type_name(type_name)
        known = self._channels.get(topic)
        if known is not None:
            if known[1] != full_type:
                raise LogSchemaError(
                    f"{self._name}: topic {topic} already has type {known[1]}, not {full_type}"
                )
            return known[0]
        if not topic.startswith("/"):
            raise LogSchemaError(f"{self._name}: topic {topic!r} is not an absolute ROS 2 name")
        schema_id = self._schemas.get(full_type)
        if schema_id is None:
            data = self._definitions.schema_data(full_type)
            with self._guard("register schema"):
                schema_id = self._writer.register_schema(full_type, SCHEMA_ENCODING, data)
            self._pending_bytes += len(data) + 64
            self._summary_reserve += len(data) + 64  # repeated in the summary
            self._schemas[full_type] = schema_id
        metadata = {"offered_qos_profiles": qos_profiles_yaml(qos_profiles or [QosProfile()])}
        with self._guard("register channel"):
            channel_id = self._writer.register_channel(
                topic, MESSAGE_ENCODING, schema_id, metadata
            )
        channel_bytes = len(metadata["offered_qos_profiles"]) + len(topic) + 64
        self._pending_bytes += channel_bytes
        self._summary_reserve += channel_bytes + 16  # repeated, plus its statistics entry
        self._channels[topic] = (channel_id, full_type)
        self._counts.setdefault(topic, 0)
        return channel_id

    def write(
        self,
        topic: str,
        type_name: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Append one CDR-serialised message; registers ``topic`` on first use.

        Parameters
        ----------
        topic
            Absolute topic name, e.g. ``/vehstab/state``.
        type_name
            ``pkg/msg/Type`` (or ``pkg/Type``) of the message.
        data
            The CDR bytes, as a raw subscription hands them over.
        log_time_ns
            Receive time [ns since the epoch of the recorder's clock].
        publish_time_ns
            Publish time, e.g. the header stamp [ns]; defaults to ``log_time_ns``.
        """
        channel_id = self.register_topic(topic, type_name)
        log_time = int(log_time_ns)
        publish_time = log_time if publish_time_ns is None else int(publish_time_ns)
        if log_time < 0 or publish_time < 0:
            raise LogWriteError(f"{self._name}: negative time stamp on {topic}")
        seq = self._counts[topic] & 0xFFFFFFFF
        before = self._tell()
        with self._guard("write message"):
            self._writer.add_message(channel_id, log_time, bytes(data), publish_time, seq)
        self._counts[topic] += 1
        self._message_count += 1
        if self._tell() != before:  # the mcap writer finished a chunk by size, this message in it
            self._chunk_written()
            self._flushed_count = self._message_count
        else:
            self._pending_bytes += len(data) + _MESSAGE_OVERHEAD
        if self._first_log_ns is None:
            self._first_log_ns = log_time
        self._last_log_ns = log_time if self._last_log_ns is None else max(self._last_log_ns, log_time)
        self.flush_if_due()

    def flush(self) -> None:
        """Write the pending chunk (if any) and flush the stream (and fsync if configured)."""
        self._check_open()
        with self._guard("flush"):
            self._writer.flush()
            if self._options.fsync:
                os.fsync(self._stream.fileno())
        if self._pending_bytes:
            self._chunk_written()
        self._flushed_count = self._message_count
        self._last_flush_ns = self._clock()

    def flush_if_due(self) -> bool:
        """Flush if ``flush_interval_s`` has passed since the last flush; True if it flushed."""
        self._check_open()
        due = self._clock() - self._last_flush_ns >= self._options.flush_interval_s * _NS
        if due and self._pending_bytes:
            self.flush()
            return True
        return False

    def close(self) -> WriteSummary:
        """Finish the file (summary, indexes, footer) and close the stream; idempotent.

        Must be called for the file to be complete: without it only the flushed chunks are
        readable (streaming). Raises :class:`LogWriteError` if finishing fails; after an earlier
        failure it only releases the stream.
        """
        if not self._closed:
            self._closed = True
            try:
                if self._error is None:
                    with self._guard("finish"):
                        self._writer.finish()
                        self._stream.flush()  # finish() writes but does not flush
                        if self._options.fsync:
                            os.fsync(self._stream.fileno())
            finally:
                if self._close_stream:
                    try:
                        self._stream.close()
                    except OSError as exc:
                        if self._error is None:
                            self._error = _write_error(self._name, "close", exc)
                            raise self._error from exc
        return WriteSummary(
            paths=(Path(self._name),), message_count=self._message_count,
            message_counts=dict(self._counts),
        )

    # -- internals --------------------------------------------------------------------------
    def _chunk_written(self) -> None:
        self._pending_bytes = 0
        self._summary_reserve += 96 + 16 * len(self._channels)  # its chunk index in the summary

    def _tell(self) -> int:
        try:
            return self._stream.tell()
        except (OSError, ValueError):
            return 0

    def _check_open(self) -> None:
        if self._error is not None:
            raise LogWriteError(f"{self._name}: writer stopped after an earlier error: {self._error}")
        if self._closed:
            raise LogWriteError(f"{self._name}: writer is closed")

    def _guard(self, what: str) -> _Guard:
        return _Guard(self, what)


class _Guard:
    """Turns OSError inside a block into the writer's one :class:`LogWriteError`."""

    def __init__(self, writer: McapFileWriter, what: str) -> None:
        self._writer = writer
        self._what = what

    def __enter__(self) -> None:
        return None

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> bool:
        if exc is None or not isinstance(exc, (OSError, ValueError)):
            return False
        error = _write_error(self._writer.name, self._what, exc)
        self._writer._error = error
        raise error from exc


def _write_error(name: str, what: str, exc: BaseException) -> LogWriteError:
    if isinstance(exc, OSError) and exc.errno == errno.ENOSPC:
        reason = "no space left on device (disk full)"
    elif isinstance(exc, OSError) and exc.strerror:
        reason = exc.strerror
    else:
        reason = str(exc) or type(exc).__name__
    return LogWriteError(f"{name}: cannot {what}: {reason}")


class McapLogWriter(_ClosedOnExit):
    """Records into a directory, one MCAP file at a time, split by size and by duration.

    Files are named ``<prefix>_<UTC start, YYYYmmddTHHMMSSZ>_<NNNN>.mcap`` and are created
    exclusively (never overwritten). Every file is self-contained: it repeats the metadata record
    and registers every topic seen so far, with its QoS, at its start.

    Parameters
    ----------
    out_dir
        Output directory, created if missing.
    definitions
        Where the ``.msg`` definitions of the recorded types are found.
    info
        Contents of each file's ``vehstab`` metadata record.
    options
        Chunking, compression, flushing and splitting.
    clock
        Monotonic clock for the flush interval [ns].
    wall_clock
        Clock for the file names [ns since the Unix epoch].

    Raises
    ------
    LogWriteError
        If the directory or the first file cannot be created.
    """

    def __init__(
        self,
        out_dir: str | os.PathLike[str],
        definitions: MessageDefinitionSource,
        info: RecordingInfo | None = None,
        options: WriterOptions | None = None,
        *,
        clock: Callable[[], int] = time.monotonic_ns,
        wall_clock: Callable[[], int] = time.time_ns,
    ) -> None:
        self._dir = Path(out_dir)
        self._definitions = definitions
        self._info = info if info is not None else RecordingInfo()
        self._options = options if options is not None else WriterOptions()
        self._clock = clock
        self._wall_clock = wall_clock
        self._topics: dict[str, tuple[str, tuple[QosProfile, ...]]] = {}
        self._paths: list[Path] = []
        self._counts: dict[str, int] = {}
        self._index = 0
        self._closed = False
        self._error: LogWriteError | None = None
        self._counted: McapFileWriter | None = None
        try:
            self._dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _write_error(str(self._dir), "create the output directory", exc) from exc
        if not self._dir.is_dir():
            raise LogWriteError(f"{self._dir}: output path is not a directory")
        self._file = self._open_next()

    @property
    def current_path(self) -> Path:
        """File being written."""
        return self._paths[-1]

    @property
    def paths(self) -> tuple[Path, ...]:
        """All files started so far, in order."""
        return tuple(self._paths)

    @property
    def failed(self) -> bool:
        """True once a write failed."""
        return self._error is not None or self._file.failed

    @property
    def message_count(self) -> int:
        """Messages written so far, over all files."""
        return self._over_all_files(lambda f: f.message_count)

    @property
    def flushed_message_count(self) -> int:
        """Messages already handed to the operating system, over all files (survive ``kill -9``)."""
        return self._over_all_files(lambda f: f.flushed_message_count)

    def _over_all_files(self, count: Callable[[McapFileWriter], int]) -> int:
        """The finished files' messages plus ``count`` of the current one (unless counted)."""
        current = 0 if self._closed or self._file is self._counted else count(self._file)
        return sum(self._counts.values()) + current

    def declare_topic(
        self, topic: str, type_name: str, qos_profiles: Sequence[QosProfile] | None = None
    ) -> None:
        """Register ``topic`` with its publishers' QoS now (and in every later file)."""
        self._check_usable()
        full_type = normalize_type_name(type_name)
        self._topics[topic] = (full_type, tuple(qos_profiles or ()))
        self._run(lambda: self._file.register_topic(topic, full_type, qos_profiles))

    def write(
        self,
        topic: str,
        type_name: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Append one CDR message (see :meth:`McapFileWriter.write`), starting a new file first if
        the current one has reached ``max_file_bytes`` or ``max_file_duration_s``."""
        self._check_usable()
        if topic not in self._topics:
            self._topics[topic] = (normalize_type_name(type_name), ())
        if self._should_split(int(log_time_ns), len(data)):
            self._split()
        self._run(lambda: self._file.write(topic, type_name, data, log_time_ns, publish_time_ns))

    def flush(self) -> None:
        """Write the pending chunk and flush the current file."""
        self._check_usable()
        self._run(self._file.flush)

    def flush_if_due(self) -> bool:
        """Flush if the flush interval has passed; call from a timer so idle topics lose nothing."""
        self._check_usable()
        return self._run(self._file.flush_if_due)

    def close(self) -> WriteSummary:
        """Finish and close the current file; idempotent. Returns what was written."""
        if not self._closed:
            self._closed = True
            self._finish_current()
        return WriteSummary(
            paths=tuple(self._paths), message_count=sum(self._counts.values()),
            message_counts=dict(self._counts),
        )

    # -- internals --------------------------------------------------------------------------
    def _check_usable(self) -> None:
        if self._error is not None:
            raise LogWriteError(f"recording stopped after an earlier error: {self._error}")
        if self._closed:
            raise LogWriteError(f"{self._dir}: log writer is closed")

    def _run(self, action: Callable[[], object]) -> bool:
        try:
            return bool(action())
        except LogWriteError as exc:
            self._error = exc
            raise

    def _should_split(self, log_time_ns: int, size: int) -> bool:
        f = self._file
        if f.message_count == 0:
            return False
        opts = self._options
        if opts.max_file_bytes is not None and f.size_estimate + size + 64 > opts.max_file_bytes:
            return True
        first = f.first_log_time_ns
        return (
            opts.max_file_duration_s is not None
            and first is not None
            and log_time_ns - first >= opts.max_file_duration_s * _NS
        )

    def _split(self) -> None:
        self._finish_current()
        self._file = self._open_next()

    def _finish_current(self) -> None:
        f = self._file
        try:
            f.close()
        except LogWriteError as exc:
            self._error = exc
            raise
        finally:
            if f is not self._counted:  # once per file, even if closing is tried twice
                self._counted = f
                for topic, n in f.message_counts.items():
                    self._counts[topic] = self._counts.get(topic, 0) + n

    def _open_next(self) -> McapFileWriter:
        stamp = _dt.datetime.fromtimestamp(self._wall_clock() / _NS, tz=_dt.timezone.utc)
        for _ in range(1000):
            self._index += 1
            path = self._dir / (
                f"{self._options.file_prefix}_{stamp:%Y%m%dT%H%M%S}Z_{self._index:04d}.mcap"
            )
            try:
                stream = open(path, "xb")  # noqa: SIM115 - owned and closed by McapFileWriter
            except FileExistsError:
                continue
            except OSError as exc:
                self._error = _write_error(str(path), "create the log file", exc)
                raise self._error from exc
            break
        else:
            raise LogWriteError(f"{self._dir}: no free file name for a new log file")
        self._paths.append(path)
        try:
            writer = McapFileWriter(
                stream, self._definitions, self._info, self._options, name=str(path),
                clock=self._clock,
            )
            for topic, (type_name, qos) in self._topics.items():
                writer.register_topic(topic, type_name, qos)
        except (LogWriteError, LogSchemaError) as exc:
            if isinstance(exc, LogWriteError):
                self._error = exc
            try:
                stream.close()
            except OSError:
                pass  # the error being raised already says what went wrong with this file
            # The file holds no message (at most a header): leave nothing behind, so that a
            # recorder retrying on a full disk does not litter the directory with empty files.
            try:
                path.unlink(missing_ok=True)
            except OSError:
                pass
            self._paths.pop()
            raise
        return writer
