"""Read and check MCAP logs with the ``ros2`` profile, without ROS.

* :class:`McapLogReader` opens a finished file (ours, or any ``ros2``-profile MCAP), checks it,
  summarises it (:class:`LogSummary`) and iterates its messages in log-time order, raw (CDR bytes,
  for republishing) or decoded with mcap-ros2-support's decoder (for analysis).
* :class:`StreamingLogReader` reads a file front to back with mcap's non-seeking record reader,
  without needing the summary at its end: the way to read a file whose recorder was killed. It
  yields every message of every complete chunk and stops cleanly at the first incomplete record,
  reporting where (:class:`StreamResult`). :func:`recover_log` copies those messages into a new,
  finished file.
* :func:`verify_log` decodes every message of a file and returns a :class:`LogCheck`.

Every problem with the input raises a :class:`vehstab_core.errors.LogFileError` subclass whose
message names the file and the problem: missing file (:class:`LogNotFoundError`), not MCAP or
malformed (:class:`LogFormatError`), truncated or unfinished (:class:`LogTruncatedError`), another
profile (:class:`LogProfileError`), a schema that cannot be decoded (:class:`LogSchemaError`).
No other exception type escapes for bad input.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mcap.exceptions import EndOfFile, InvalidMagic
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory

from ..errors import ConfigError, VehstabError
from .errors import (
    LogFileError,
    LogFormatError,
    LogNotFoundError,
    LogProfileError,
    LogSchemaError,
    LogTruncatedError,
    LogWriteError,
)
from .writer import PROFILE, QosProfile, parse_qos_profiles_yaml
from .ros2msg import MESSAGE_ENCODING, SCHEMA_ENCODING

__all__ = [
    "MCAP_MAGIC",
    "TopicInfo",
    "LogSummary",
    "RawMessage",
    "DecodedMessage",
    "McapLogReader",
    "open_log",
    "StreamResult",
    "StreamingLogReader",
    "RecoveryResult",
    "recover_log",
    "LogCheck",
    "verify_log",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The 8 bytes an MCAP file starts and ends with."""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a log."""

    topic: str
    """Topic name."""
    type_name: str
    """Schema name, ``pkg/msg/Type`` in the ``ros2`` profile."""
    message_count: int
    """Messages on the topic (from the statistics record; -1 if the file has none)."""
    schema_encoding: str
    """Schema encoding (``ros2msg`` is the one we decode)."""
    message_encoding: str
    """Message encoding (``cdr``)."""
    qos_profiles: tuple[QosProfile, ...]
    """Offered QoS profiles recorded with the channel; empty if absent or unparseable."""
    metadata: Mapping[str, str]
    """The channel's metadata as stored."""
    schema_text: str = ""
    """The recorded schema (``ros2msg`` text: the definition, then its dependencies); what an
    old log's layout is told from (:mod:`vehstab_core.logs.upgrade`)."""


@dataclass(frozen=True)
class LogSummary:
    """What a finished log contains."""

    path: Path
    """The file."""
    profile: str
    """MCAP profile (``ros2``)."""
    library: str
    """Writer library recorded in the header."""
    message_count: int
    """Messages in the file."""
    start_time_ns: int
    """Log time of the first message [ns]; 0 if there is none."""
    end_time_ns: int
    """Log time of the last message [ns]; 0 if there is none."""
    chunk_count: int
    """Chunks in the file."""
    topics: Mapping[str, TopicInfo]
    """Topics by name."""
    metadata: Mapping[str, Mapping[str, str]]
    """Metadata records by name (the ``vehstab`` record holds preset, region hash, version)."""

    @property
    def duration_s(self) -> float:
        """Log time between the first and the last message [s]."""
        return (self.end_time_ns - self.start_time_ns) / 1e9


@dataclass(frozen=True)
class RawMessage:
    """One message as stored: CDR bytes and its times."""

    topic: str
    """Topic name."""
    type_name: str
    """``pkg/msg/Type``."""
    log_time_ns: int
    """Time the recorder received it [ns]."""
    publish_time_ns: int
    """Time it was published [ns]."""
    sequence: int
    """Per-channel counter assigned by the writer."""
    data: bytes = field(repr=False)
    """CDR-serialised message."""


@dataclass(frozen=True)
class DecodedMessage:
    """One message decoded into an object with the message's fields as attributes."""

    topic: str
    """Topic name."""
    type_name: str
    """``pkg/msg/Type``."""
    log_time_ns: int
    """Time the recorder received it [ns]."""
    publish_time_ns: int
    """Time it was published [ns]."""
    message: Any
    """Decoded message (mcap-ros2-support dynamic class: ``msg.header.stamp.sec``, ...)."""


# -- error translation -------------------------------------------------------------------------
def _translate(path: Path, exc: BaseException, what: str = "read") -> LogFileError:
    """Map an exception raised while parsing ``path`` to the package's error for that cause."""
    if isinstance(exc, LogFileError):
        return exc
    if isinstance(exc, VehstabError):
        return LogFormatError(f"{path}: {exc}")
    if isinstance(exc, InvalidMagic):
        return LogFormatError(f"{path}: not an MCAP file (no MCAP magic bytes)")
    if isinstance(exc, EndOfFile):
        return LogTruncatedError(
            f"{path}: ends in the middle of a record while trying to {what}: truncated, or not "
            "finished (recorder killed?); `vehstab log recover` (recover_log) copies its complete "
            "chunks into a finished file"
        )
    return LogFormatError(
        f"{path}: malformed MCAP, cannot {what} ({type(exc).__name__}: {exc})"
    )


def _check_path(path: str | os.PathLike[str]) -> tuple[Path, int]:
    p = Path(path)
    try:
        if not p.exists():
            raise LogNotFoundError(f"{p}: no such log file")
        if not p.is_file():
            raise LogNotFoundError(f"{p}: not a regular file")
        size = p.stat().st_size
    except OSError as exc:
        raise LogNotFoundError(f"{p}: cannot access the log file: {exc.strerror or exc}") from exc
    return p, size


def _open(path: Path) -> IO[bytes]:
    try:
        return open(path, "rb")  # noqa: SIM115 - closed by the owning reader
    except OSError as exc:
        raise LogNotFoundError(f"{path}: cannot open the log file: {exc.strerror or exc}") from exc


def _check_start(path: Path, stream: IO[bytes], size: int) -> None:
    if size == 0:
        raise LogTruncatedError(f"{path}: empty file (the recorder wrote nothing?)")
    head = stream.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC[: len(head)] or (len(head) < len(MCAP_MAGIC) and size >= len(MCAP_MAGIC)):
        raise LogFormatError(f"{path}: not an MCAP file (no MCAP magic bytes at the start)")
    if len(head) < len(MCAP_MAGIC):
        raise LogTruncatedError(f"{path}: truncated inside the MCAP magic ({size} bytes)")
    stream.seek(0)


def _check_header(path: Path, header: object) -> Header:
    if not isinstance(header, Header):
        raise LogFormatError(f"{path}: malformed MCAP, first record is not a Header")
    if header.profile != PROFILE:
        raise LogProfileError(
            f"{path}: MCAP profile is {header.profile!r}, not {PROFILE!r}: not a ROS 2 log"
        )
    return header


def _qos(metadata: Mapping[str, str]) -> tuple[QosProfile, ...]:
    text = metadata.get("offered_qos_profiles")
    if text is None:
        return ()
    try:
        return parse_qos_profiles_yaml(text)
    except ConfigError:
        return ()


def _decoder(
    path: Path, factory: DecoderFactory, schema: Schema | None, channel: Channel
) -> Callable[[bytes], Any]:
    """Decoder of one channel; :class:`LogSchemaError` if it has no decodable schema."""
    if schema is None:
        raise LogSchemaError(f"{path}: topic {channel.topic} has no schema")
    if schema.encoding != SCHEMA_ENCODING:
        raise LogSchemaError(
            f"{path}: topic {channel.topic} ({schema.name}) has schema encoding "
            f"{schema.encoding!r}; only {SCHEMA_ENCODING!r} (ROS 2 .msg) can be decoded"
        )
    if channel.message_encoding != MESSAGE_ENCODING:
        raise LogSchemaError(
            f"{path}: topic {channel.topic} has message encoding "
            f"{channel.message_encoding!r}; only {MESSAGE_ENCODING!r} can be decoded"
        )
    try:
        decoder = factory.decoder_for(channel.message_encoding, schema)
    except Exception as exc:  # parse errors of arbitrary schema text: report, never crash
        raise LogSchemaError(
            f"{path}: cannot parse the {schema.name} schema of {channel.topic}: "
            f"{type(exc).__name__}: {exc}"
        ) from exc
    if decoder is None:
        raise LogSchemaError(f"{path}: no decoder for {schema.name} on {channel.topic}")
    return decoder  # type: ignore[no-any-return]


def _decode(path: Path, decoder: Callable[[bytes], Any], topic: str, log_time: int, data: bytes) -> Any:
    try:
        return decoder(data)
    except Exception as exc:  # malformed CDR can fail in many ways inside the decoder
        raise LogFormatError(
            f"{path}: cannot decode the message on {topic} at log time {log_time} ns "
            f"({type(exc).__name__}: {exc})"
        ) from exc


# -- finished files ----------------------------------------------------------------------------
_Record = tuple[Schema | None, Channel, Message]
"""A message record with its channel and schema (None: the channel has none)."""


def _raw_messages(records: Iterable[_Record]) -> Iterator[RawMessage]:
    """The records as :class:`RawMessage` (the one loop of both readers)."""
    for schema, channel, message in records:
        yield RawMessage(
            topic=channel.topic,
            type_name=schema.name if schema is not None else "",
            log_time_ns=message.log_time,
            publish_time_ns=message.publish_time,
            sequence=message.sequence,
            data=message.data,
        )


def _decoded_messages(
    path: Path,
    factory: DecoderFactory,
    decoders: dict[int, Callable[[bytes], Any]],
    records: Iterable[_Record],
) -> Iterator[DecodedMessage]:
    """The records decoded (the one loop of both readers); ``decoders`` by channel id, filled
    on first use of a channel."""
    for schema, channel, message in records:
        decoder = decoders.get(channel.id)
        if decoder is None:
            decoder = decoders[channel.id] = _decoder(path, factory, schema, channel)
        yield DecodedMessage(
            topic=channel.topic,
            type_name=schema.name if schema is not None else "",
            log_time_ns=message.log_time,
            publish_time_ns=message.publish_time,
            message=_decode(path, decoder, channel.topic, message.log_time, message.data),
        )


class McapLogReader:
    """A finished ``ros2``-profile MCAP file, checked on opening.

    Opening reads the header, the footer and the summary; it raises :class:`LogNotFoundError`,
    :class:`LogFormatError`, :class:`LogTruncatedError` (no footer: truncated or unfinished; use
    :class:`StreamingLogReader`) or :class:`LogProfileError`. Use as a context manager or call
    :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self._path, self._size = _check_path(path)
        self._stream = _open(self._path)
        try:
            self._summary = self._read_summary()
        except BaseException:
            self._stream.close()
            raise
        self._factory = DecoderFactory()

    @property
    def path(self) -> Path:
        """The file."""
        return self._path

    @property
    def summary(self) -> LogSummary:
        """What the file contains."""
        return self._summary

    def close(self) -> None:
        """Release the file."""
        self._stream.close()

    def __enter__(self) -> McapLogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _read_summary(self) -> LogSummary:
        path, stream, size = self._path, self._stream, self._size
        _check_start(path, stream, size)
        try:
            header = next(StreamReader(stream, record_size_limit=size).records)
        except Exception as exc:
            raise _translate(path, exc, "read the header") from exc
        header = _check_header(path, header)
        if size < 2 * len(MCAP_MAGIC) + 29:  # magic, footer record (9 + 20 bytes), magic
            raise LogTruncatedError(f"{path}: too short for a finished MCAP file ({size} bytes)")
        stream.seek(size - len(MCAP_MAGIC))
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise LogTruncatedError(
                f"{path}: no MCAP footer: truncated, or not finished (recorder killed?); "
                "`vehstab log recover` (recover_log) copies its complete chunks into a finished file"
            )
        try:
            stream.seek(0)
            reader = self._reader = SeekingReader(stream, validate_crcs=True, record_size_limit=size)
            summary = reader.get_summary()
            metadata: dict[str, dict[str, str]] = {}
            for record in reader.iter_metadata():
                metadata.setdefault(record.name, {}).update(record.metadata)
        except Exception as exc:
            raise _translate(path, exc, "read the summary") from exc
        if summary is None:  # a valid file may leave out the summary: scan it instead
            return self._scan_summary(header, metadata)
        stats = summary.statistics
        counts: Mapping[int, int] = stats.channel_message_counts if stats is not None else {}
        topics: dict[str, TopicInfo] = {}
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            n = counts.get(channel.id, 0) if stats is not None else -1
            self._add_topic(topics, channel, schema, n)
        return LogSummary(
            path=path,
            profile=header.profile,
            library=header.library,
            message_count=stats.message_count if stats is not None else -1,
            start_time_ns=stats.message_start_time if stats is not None else 0,
            end_time_ns=stats.message_end_time if stats is not None else 0,
            chunk_count=len(summary.chunk_indexes),
            topics=topics,
            metadata=metadata,
        )

    def _add_topic(
        self, topics: dict[str, TopicInfo], channel: Channel, schema: Schema | None, n: int
    ) -> None:
        type_name = schema.name if schema is not None else ""
        old = topics.get(channel.topic)
        if old is not None:
            if old.type_name != type_name:
                raise LogFormatError(
                    f"{self._path}: topic {channel.topic} has two types, {old.type_name} and "
                    f"{type_name}"
                )
            n = old.message_count + n if old.message_count >= 0 and n >= 0 else -1
        topics[channel.topic] = TopicInfo(
            topic=channel.topic,
            type_name=type_name,
            message_count=n,
            schema_encoding=schema.encoding if schema is not None else "",
            message_encoding=channel.message_encoding,
            qos_profiles=_qos(channel.metadata),
            metadata=dict(channel.metadata),
            schema_text=schema.data.decode("utf-8", "replace") if schema is not None else "",
        )

    def _scan_summary(self, header: Header, metadata: dict[str, dict[str, str]]) -> LogSummary:
        scan = StreamingLogReader(self._path)
        counts: dict[int, int] = {}
        start = end = None
        for _schema, channel, message in scan._records():
            counts[channel.id] = counts.get(channel.id, 0) + 1
            start = message.log_time if start is None else min(start, message.log_time)
            end = message.log_time if end is None else max(end, message.log_time)
        if not scan.result.complete:
            raise LogTruncatedError(f"{self._path}: {scan.result.message}")
        topics: dict[str, TopicInfo] = {}
        for channel in scan._channels.values():
            self._add_topic(topics, channel, scan._schemas.get(channel.schema_id), counts.get(channel.id, 0))
        return LogSummary(
            path=self._path, profile=header.profile, library=header.library,
            message_count=sum(counts.values()), start_time_ns=start or 0, end_time_ns=end or 0,
            chunk_count=scan.result.chunk_count, topics=topics,
            metadata={**scan.result.metadata, **metadata},
        )

    def _iter(
        self, topics: Iterable[str] | None, start_ns: int | None, end_ns: int | None,
        ordered: bool = True,
    ) -> Iterator[_Record]:
        selected = None if topics is None else list(topics)
        try:
            yield from self._reader.iter_messages(
                topics=selected, starting_at=start_ns, ending_before=end_ns,
                log_time_order=ordered,
            )
        except LogFileError:
            raise
        except Exception as exc:
            raise _translate(self._path, exc, "read messages") from exc

    def messages(
        self,
        topics: Iterable[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
        log_time_order: bool = True,
    ) -> Iterator[RawMessage]:
        """Messages in log-time order, as stored (CDR bytes).

        Parameters
        ----------
        topics
            Only these topics (None: all). Names not in the file select nothing.
        start_ns, end_ns
            Only log times in ``[start_ns, end_ns)`` [ns]; None: unbounded.
        log_time_order
            False: in file order instead (no merge heap: about a quarter faster, for a reader
            that sorts by its own time anyway).
        """
        return _raw_messages(self._iter(topics, start_ns, end_ns, log_time_order))

    def decoded_messages(
        self,
        topics: Iterable[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[DecodedMessage]:
        """Messages in log-time order, decoded; :class:`LogSchemaError` up front if a selected
        topic's schema cannot be decoded (not ``ros2msg``/``cdr``, or unparseable)."""
        selected = set(self._summary.topics) if topics is None else set(topics)
        summary = self._reader.get_summary()  # cached by the reader since opening
        decoders: dict[int, Callable[[bytes], Any]] = {}
        if summary is not None:
            for channel in summary.channels.values():
                if channel.topic in selected:
                    schema = summary.schemas.get(channel.schema_id)
                    decoders[channel.id] = _decoder(self._path, self._factory, schema, channel)
        yield from _decoded_messages(self._path, self._factory, decoders,
                                     self._iter(selected, start_ns, end_ns))


def open_log(path: str | os.PathLike[str]) -> McapLogReader:
    """Open and check a finished ``ros2``-profile MCAP log (see :class:`McapLogReader`)."""
    return McapLogReader(path)


# -- unfinished files --------------------------------------------------------------------------
@dataclass
class StreamResult:
    """How far a :class:`StreamingLogReader` got; final once its iterator is exhausted."""

    complete: bool = False
    """True if the file was read to its footer (a finished file)."""
    message: str = "not read yet"
    """What happened, e.g. where an unfinished file stops."""
    message_count: int = 0
    """Messages yielded."""
    chunk_count: int = 0
    """Complete chunks read."""
    valid_bytes: int = 0
    """Offset just past the last complete record [bytes]."""
    file_bytes: int = 0
    """Size of the file [bytes]."""
    profile: str = ""
    """Profile from the header."""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    """Metadata records seen before the end."""


class StreamingLogReader:
    """Reads an MCAP file front to back without its summary: the way to read an unfinished file.

    Uses mcap's non-seeking record reader with chunk CRCs checked. Every message in a complete
    chunk is yielded; at the first incomplete or corrupt record it stops without raising and
    :attr:`result` says where. A file that is not MCAP, empty, or of another profile still raises
    (:class:`LogFormatError`, :class:`LogTruncatedError`, :class:`LogProfileError`), as does a
    missing file (:class:`LogNotFoundError`). One pass per instance.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self._path, self._size = _check_path(path)
        self.result = StreamResult(file_bytes=self._size)
        """Outcome of the pass, filled in while iterating."""
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._used = False

    @property
    def path(self) -> Path:
        """The file."""
        return self._path

    @property
    def topics(self) -> dict[str, str]:
        """Topics seen so far and their types."""
        return {
            c.topic: (self._schemas[c.schema_id].name if c.schema_id in self._schemas else "")
            for c in self._channels.values()
        }

    def _records(self) -> Iterator[_Record]:
        if self._used:
            raise LogFileError(f"{self._path}: a StreamingLogReader reads its file only once")
        self._used = True
        stream = _open(self._path)
        with stream:
            _check_start(self._path, stream, self._size)
            records = StreamReader(
                stream, emit_chunks=True, validate_crcs=True, record_size_limit=self._size
            ).records
            first = True
            while True:
                try:
                    record = next(records)
                    inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else [record]
                except StopIteration:
                    self.result.message = f"{self._path}: ends without a footer"
                    break
                except Exception as exc:
                    if first:
                        raise _translate(self._path, exc, "read the header") from exc
                    self.result.message = (
                        f"{self._path}: stopped at byte {self.result.valid_bytes} of "
                        f"{self._size}: {_translate(self._path, exc, 'read the next record')}"
                    )
                    break
                if first:
                    header = _check_header(self._path, record)
                    self.result.profile = header.profile
                    first = False
                self.result.valid_bytes = stream.tell()
                if isinstance(record, Chunk):
                    self.result.chunk_count += 1
                for item in inner:
                    out = self._take(item)
                    if out is not None:
                        self.result.message_count += 1
                        yield out
                if isinstance(record, Footer):
                    if stream.read(len(MCAP_MAGIC)) == MCAP_MAGIC:
                        self.result.complete = True
                        self.result.message = f"{self._path}: complete, read to the footer"
                    else:
                        self.result.message = f"{self._path}: truncated after the footer"
                    break

    def _take(self, record: object) -> _Record | None:
        if isinstance(record, Schema):
            self._schemas[record.id] = record
        elif isinstance(record, Channel):
            self._channels[record.id] = record
        elif isinstance(record, Metadata):
            self.result.metadata.setdefault(record.name, {}).update(record.metadata)
        elif isinstance(record, Message):
            channel = self._channels.get(record.channel_id)
            if channel is None:
                raise LogFormatError(
                    f"{self._path}: message on channel {record.channel_id} before its Channel record"
                )
            return (self._schemas.get(channel.schema_id), channel, record)
        return None

    def messages(self) -> Iterator[RawMessage]:
        """Messages in file order, as stored; stops cleanly at the first incomplete record."""
        return _raw_messages(self._records())

    def decoded_messages(self) -> Iterator[DecodedMessage]:
        """Messages in file order, decoded; :class:`LogSchemaError` if a schema cannot be."""
        return _decoded_messages(self._path, DecoderFactory(), {}, self._records())


@dataclass(frozen=True)
class RecoveryResult:
    """Outcome of :func:`recover_log`."""

    success: bool
    """True if ``destination`` was written and finished."""
    message: str
    """What was recovered, and where the source stops."""
    destination: Path
    """The new, finished file."""
    message_count: int
    """Messages copied."""
    source_complete: bool
    """True if the source was a finished file already."""
    valid_bytes: int
    """Bytes of the source that held complete records."""
    source_bytes: int
    """Size of the source [bytes]."""


def recover_log(
    source: str | os.PathLike[str], destination: str | os.PathLike[str]
) -> RecoveryResult:
    """Copy every message of the complete chunks of ``source`` into a new finished MCAP file.

    Schemas, channels (with their QoS metadata), metadata records and profile are kept.
    ``destination`` must not exist. Raises like :class:`StreamingLogReader` for an unreadable
    source and :class:`LogWriteError` if ``destination`` cannot be written.
    """
    dst = Path(destination)
    scan = StreamingLogReader(source)
    records = scan._records()
    first = next(records, None)  # checks the source (magic, header, profile) before creating dst
    try:
        out = open(dst, "xb")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise LogWriteError(f"{dst}: cannot create the recovered file: {exc.strerror or exc}") from exc
    count = 0
    try:
        with out:
            writer = Writer(out, compression=CompressionType.ZSTD)
            writer.start(profile=scan.result.profile or PROFILE, library="vehstab recover_log")
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}
            item = first
            while item is not None:
                schema, channel, message = item
                if channel.id not in channel_ids:
                    sid = 0
                    if schema is not None:
                        if schema.id not in schema_ids:
                            schema_ids[schema.id] = writer.register_schema(
                                schema.name, schema.encoding, schema.data
                            )
                        sid = schema_ids[schema.id]
                    channel_ids[channel.id] = writer.register_channel(
                        channel.topic, channel.message_encoding, sid, dict(channel.metadata)
                    )
                writer.add_message(
                    channel_ids[channel.id], message.log_time, message.data,
                    message.publish_time, message.sequence,
                )
                count += 1
                item = next(records, None)
            for name, data in scan.result.metadata.items():
                writer.add_metadata(name, data)
            writer.finish()
    except BaseException as exc:
        dst.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise LogWriteError(
                f"{dst}: cannot write the recovered file: {exc.strerror or exc}"
            ) from exc
        raise
    r = scan.result
    return RecoveryResult(
        success=True,
        message=f"recovered {count} messages from {r.chunk_count} chunks; {r.message}",
        destination=dst,
        message_count=count,
        source_complete=r.complete,
        valid_bytes=r.valid_bytes,
        source_bytes=r.file_bytes,
    )


@dataclass(frozen=True)
class LogCheck:
    """Outcome of :func:`verify_log`."""

    success: bool
    """True if the file opened, every message decoded and the counts match the statistics."""
    message: str
    """What was found (the error, if any)."""
    summary: LogSummary | None
    """The file's summary if it could be read."""
    decoded_count: int
    """Messages decoded."""


def verify_log(path: str | os.PathLike[str]) -> LogCheck:
    """Open ``path``, decode every message and compare the counts with its statistics."""
    summary: LogSummary | None = None
    decoded = 0
    try:
        with McapLogReader(path) as reader:
            summary = reader.summary
            for _ in reader.decoded_messages():
                decoded += 1
    except LogFileError as exc:
        return LogCheck(False, str(exc), summary, decoded)
    if summary.message_count >= 0 and decoded != summary.message_count:
        return LogCheck(
            False,
            f"{summary.path}: statistics say {summary.message_count} messages, decoded {decoded}",
            summary,
            decoded,
        )
    return LogCheck(True, f"{summary.path}: {decoded} messages decoded", summary, decoded)

