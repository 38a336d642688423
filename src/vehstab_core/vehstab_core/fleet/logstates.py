"""The vehicle states of one MCAP log as arrays, from a finished file or from an unfinished one.

Every topic of type ``vehstab_msgs/msg/VehicleState`` is read (its header stamp is the state's
time, as for the monitor node; friction NaN = unknown, as the node passes it on). A finished file
is read through :class:`~vehstab_core.logs.reader.McapLogReader`, optionally one log-time window
of it (a scan splits large logs); a file whose writer was killed (no summary) is read front to
back with :class:`~vehstab_core.logs.reader.StreamingLogReader`, every complete chunk, and marked
``recovered``. Anything else that is wrong with the file raises its
:class:`~vehstab_core.errors.LogFileError` (the scan turns it into an error row).
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..logs.errors import LogSchemaError, LogTruncatedError
from ..logs.reader import McapLogReader, StreamingLogReader
from ..region.series import StateSeries

__all__ = ["STATE_TYPE", "StateSource", "LogStates", "LogExtent", "log_extent",
           "read_log_states"]

STATE_TYPE = "vehstab_msgs/msg/VehicleState"
_FIELDS = ("sideslip_angle", "yaw_rate", "steering_angle", "longitudinal_speed",
           "friction_coefficient", "sideslip_angle_stddev")


@dataclass(frozen=True)
class LogExtent:
    """What a scan needs to plan a log: its time span and state count per topic."""

    path: Path
    start_ns: int
    end_ns: int
    states: dict[str, int]
    """VehicleState topic -> messages (from the summary; -1 if the file has no summary)."""
    recovered: bool
    """The file has no summary (writer killed): it is read whole, front to back."""


@dataclass(frozen=True)
class StateSource:
    """Where the states of one series came from (the summary row says it)."""

    profile: str
    """Input profile: ``vehstab`` (our VehicleState) or one of another stack's."""
    beta_source: str
    """``measured`` (the log's own beta: VehicleState's, or a sideslip input),
    ``lateral_velocity`` (atan2(v_y + x_cg r, V_x)) or ``estimated`` (the EKF)."""
    input_topics: str
    """The topics read, with their types (and quantities, for a profile)."""


@dataclass(frozen=True)
class LogStates:
    """The states of a log (or of one window of it) per VehicleState topic, in time order."""

    path: Path
    series: dict[str, StateSeries] = field(default_factory=dict)
    recovered: bool = False
    """Read from an unfinished file (complete chunks only)."""
    note: str = ""
    """Where an unfinished file stops."""
    log_time_s: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    """Receive (log) time of each state [s]."""
    sources: dict[str, StateSource] = field(default_factory=dict)
    """Per series: where its states came from."""


def log_extent(path: str | os.PathLike[str]) -> LogExtent:
    """Time span and state counts of ``path``; an unfinished file gives ``recovered``."""
    try:
        with McapLogReader(path) as reader:
            s = reader.summary
            topics = {t: i.message_count for t, i in s.topics.items() if i.type_name == STATE_TYPE}
            if not topics:
                raise LogSchemaError(f"{reader.path}: no {STATE_TYPE} topic (has: "
                                     f"{', '.join(sorted(s.topics)) or 'none'})")
            return LogExtent(reader.path, s.start_time_ns, s.end_time_ns, topics, False)
    except LogTruncatedError:
        return LogExtent(Path(path), 0, 0, {}, True)


def _series(rows: list[tuple], times: list[int]) -> tuple[StateSeries, NDArray[np.float64]]:
    a = np.asarray(rows, dtype=float).reshape(-1, 7)
    # read in file order (an unfinished file has no other): sort by stamp, ties in log-time
    # order, as the replay path's messages sorted by stamp
    lt = np.asarray(times, dtype=np.int64)
    order = np.lexsort((lt, a[:, 0]))
    a = a[order]
    s = StateSeries(a[:, 0], a[:, 3], a[:, 4], a[:, 1], a[:, 2], a[:, 5], a[:, 6])
    return s, lt[order] * 1e-9


def _row(msg) -> tuple:
    st = msg.header.stamp
    return (st.sec + st.nanosec * 1e-9,) + tuple(float(getattr(msg, k)) for k in _FIELDS)


_HEAD = struct.Struct("<iII")
_BODY = struct.Struct("<Q7d")  # sequence, then the seven float64 fields


def _parse(data: bytes) -> tuple | None:
    """A little-endian CDR VehicleState read in place: (stamp, beta, r, delta, V_x, mu, sigma),
    or None if the bytes are not that layout (the decoder then reads them).

    Measured on a 5,000-state log: mcap-ros2-support's decoder costs ~30 us per state on top of
    the ~60 us mcap needs to yield the raw message (machine at load 4); this costs ~1 us.
    """
    if len(data) < 16 or data[1] != 1:
        return None
    sec, nsec, n = _HEAD.unpack_from(data, 4)
    pos = 16 + n
    pos += -(pos - 4) % 8  # CDR aligns the uint64 to 8 from the end of the encapsulation
    if len(data) < pos + _BODY.size:
        return None
    _, beta, r, delta, v, _, mu, sigma = _BODY.unpack_from(data, pos)
    return sec + nsec * 1e-9, beta, r, delta, v, mu, sigma


def read_log_states(path: str | os.PathLike[str], start_ns: int | None = None,
                    end_ns: int | None = None) -> LogStates:
    """The VehicleState messages of ``path`` with log times in [start_ns, end_ns) as series.

    Raises :class:`LogFileError` for a file that cannot be read, and :class:`LogSchemaError`
    if it has no VehicleState topic.
    """
    rows: dict[str, list[tuple]] = {}
    times: dict[str, list[int]] = {}
    try:
        with McapLogReader(path) as reader:
            topics = [t for t, i in reader.summary.topics.items() if i.type_name == STATE_TYPE]
            if not topics:
                raise LogSchemaError(f"{reader.path}: no {STATE_TYPE} topic")
            slow: list[str] = []
            for m in reader.messages(topics, start_ns, end_ns, log_time_order=False):
                row = _parse(m.data)
                if row is None:
                    slow.append(m.topic)
                    break
                rows.setdefault(m.topic, []).append(row)
                times.setdefault(m.topic, []).append(m.log_time_ns)
            if slow:  # another layout (big-endian, an older definition): the decoder
                rows, times = {}, {}
                for m in reader.decoded_messages(topics, start_ns, end_ns):
                    rows.setdefault(m.topic, []).append(_row(m.message))
                    times.setdefault(m.topic, []).append(m.log_time_ns)
            recovered, note, p = False, "", reader.path
    except LogTruncatedError:
        stream = StreamingLogReader(path)
        for m in stream.decoded_messages():
            if m.type_name == STATE_TYPE:
                rows.setdefault(m.topic, []).append(_row(m.message))
                times.setdefault(m.topic, []).append(m.log_time_ns)
        if not rows:
            raise LogTruncatedError(f"{stream.path}: no complete VehicleState in the file "
                                    f"({stream.result.message})") from None
        recovered, note, p = True, stream.result.message, stream.path
    out = {t: _series(rows[t], times[t]) for t in sorted(rows)}
    return LogStates(Path(p), {t: s for t, (s, _) in out.items()}, recovered, note,
                     {t: lt for t, (_, lt) in out.items()},
                     {t: StateSource("vehstab", "measured", f"{t} {STATE_TYPE}") for t in out})
