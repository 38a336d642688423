"""Test helpers for the log and rerun tests: CDR messages made without ROS, demo logs.

Messages are serialised with the ``rosbags`` typestore (our ``.msg`` files registered), a
serialiser independent of the mcap-ros2-support decoder that the code under test reads with.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from vehstab_core.logs.writer import McapFileWriter, QosProfile, RecordingInfo, WriterOptions
from vehstab_core.logs.ros2msg import MessageDefinitionSource, bundled_msgdefs_dir

SRC_DIR = Path(__file__).resolve().parents[2]
"""The workspace's ``src/``, which holds ``vehstab_msgs/msg/*.msg``."""

STATE = "vehstab_msgs/msg/VehicleState"
COMMAND = "vehstab_msgs/msg/VehicleCommand"
STATUS = "vehstab_msgs/msg/StabilityStatus"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"

TOPICS = {
    "/vehstab/state": STATE,
    "/vehstab/command": COMMAND,
    "/vehstab/stability": STATUS,
    "/diagnostics": DIAGNOSTICS,
}
LEVELS = ("STABLE", "LOW_MARGIN", "SUBCRITICAL", "UNSTABLE", "INVALID", "STALE", "NOT_APPLICABLE")


def definitions() -> MessageDefinitionSource:
    """Our message definitions from the source tree, standard ones from the bundled copies."""
    return MessageDefinitionSource((SRC_DIR, bundled_msgdefs_dir()))


@functools.lru_cache(maxsize=1)
def typestore() -> Any:
    """rosbags typestore (Kilted) with vehstab_msgs registered."""
    store = get_typestore(Stores.ROS2_KILTED)
    types: dict[str, Any] = {}
    for name in ("VehicleState", "VehicleCommand", "StabilityStatus"):
        text = (SRC_DIR / "vehstab_msgs" / "msg" / f"{name}.msg").read_text()
        types.update(get_types_from_msg(text, f"vehstab_msgs/msg/{name}"))
    store.register(types)
    return store


def _header(t_ns: int, frame: str = "base_link") -> Any:
    ts = typestore()
    time_t = ts.types["builtin_interfaces/msg/Time"]
    header_t = ts.types["std_msgs/msg/Header"]
    return header_t(stamp=time_t(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id=frame)


def state_cdr(i: int, t_ns: int, beta: float, r: float, delta: float, v: float) -> bytes:
    """A VehicleState with sequence ``i`` and the given state and inputs."""
    ts = typestore()
    msg = ts.types[STATE](
        header=_header(t_ns), sequence=i, sideslip_angle=beta, yaw_rate=r, steering_angle=delta,
        longitudinal_speed=v, longitudinal_acceleration=0.0, friction_coefficient=math.nan,
        sideslip_angle_stddev=0.0,
    )
    return bytes(ts.serialize_cdr(msg, STATE))


def command_cdr(t_ns: int, delta: float, v: float) -> bytes:
    """A VehicleCommand."""
    ts = typestore()
    msg = ts.types[COMMAND](header=_header(t_ns), steering_angle=delta, longitudinal_speed=v)
    return bytes(ts.serialize_cdr(msg, COMMAND))


def status_cdr(i: int, t_ns: int, level: int, margin: float, reason: str = "") -> bytes:
    """A StabilityStatus with the given level and steering margin (other margins derived)."""
    import numpy as np

    ts = typestore()
    msg = ts.types[STATUS](
        header=_header(t_ns), sequence=i, source_stamp=_header(t_ns).stamp, source_sequence=i,
        level=level, reason=reason or LEVELS[level].lower(),
        boundary_type_left=1, boundary_type_right=2, boundary_type_lower=0, boundary_type_upper=1,
        critical_steering_angle_left=0.03, critical_steering_angle_right=-math.inf,
        steering_margin=margin, critical_speed_lower=-math.inf, critical_speed_upper=25.0,
        speed_margin=10.0 * margin, in_basin=level != 3, basin_distance=margin + 0.5,
        basin_depth=margin + 0.6,
        in_subcritical_region=level == 2, equilibrium_sideslip_angle=-0.01,
        equilibrium_yaw_rate=0.1, eigenvalues_real=np.array([-1.0, -2.0]),
        eigenvalues_imag=np.array([0.5, -0.5]), front_utilisation=0.4, rear_utilisation=0.3,
        time_to_loss_of_control=math.inf, lateral_acceleration_margin=math.nan, limit_kind=0,
        saturating_axle=0,
    )
    return bytes(ts.serialize_cdr(msg, STATUS))


def diagnostics_cdr(t_ns: int, text: str) -> bytes:
    """A DiagnosticArray with one status and one key/value pair."""
    ts = typestore()
    kv = ts.types["diagnostic_msgs/msg/KeyValue"](key="k", value=text)
    status = ts.types["diagnostic_msgs/msg/DiagnosticStatus"](
        level=b"\x00"[0], name="vehstab", message=text, hardware_id="sim", values=[kv]
    )
    msg = ts.types[DIAGNOSTICS](header=_header(t_ns), status=[status])
    return bytes(ts.serialize_cdr(msg, DIAGNOSTICS))


@dataclass(frozen=True)
class DemoLog:
    """A log written by :func:`write_demo_log` and what it holds."""

    path: Path
    states: int
    commands: int
    statuses: int
    diagnostics: int
    level_changes: int
    levels: tuple[int, ...]


def demo_levels(n: int) -> list[int]:
    """Level sequence passing through STABLE, LOW_MARGIN, UNSTABLE, SUBCRITICAL, STABLE."""
    pattern = (0, 1, 3, 2, 0)
    return [pattern[min(len(pattern) - 1, k * len(pattern) // n)] for k in range(n)]


def write_demo_log(
    path: Path,
    n: int = 500,
    rate_hz: float = 100.0,
    t0_ns: int = 1_700_000_000 * 10**9,
    options: WriterOptions | None = None,
    qos: Sequence[QosProfile] | None = None,
) -> DemoLog:
    """Write ``n`` states, statuses and commands at ``rate_hz`` and 1 Hz diagnostics to ``path``."""
    dt = int(round(1e9 / rate_hz))
    levels = demo_levels(n)
    diagnostics = 0
    with open(path, "wb") as stream, McapFileWriter(
        stream, definitions(), RecordingInfo(preset="vehicle", region_hash="cafe"), options,
        name=str(path),
    ) as w:
        for topic, type_name in TOPICS.items():
            w.register_topic(topic, type_name, qos)
        for i in range(n):
            t = t0_ns + i * dt
            delta = 0.05 * math.sin(2 * math.pi * i / n)
            beta, r, v = -0.2 * delta, 2.0 * delta, 20.0 + 5.0 * i / n
            w.write("/vehstab/command", COMMAND, command_cdr(t, delta, v), t, t)
            w.write("/vehstab/state", STATE, state_cdr(i, t, beta, r, delta, v), t + 1000, t)
            w.write(
                "/vehstab/stability", STATUS, status_cdr(i, t, levels[i], 0.03 - abs(delta)),
                t + 2000, t + 1500,
            )
            if i % int(rate_hz) == 0:
                w.write("/diagnostics", DIAGNOSTICS, diagnostics_cdr(t, f"ok {i}"), t + 3000, t)
                diagnostics += 1
    changes = 1 + sum(1 for a, b in zip(levels, levels[1:]) if a != b)
    return DemoLog(path, n, n, n, diagnostics, changes, tuple(levels))


@dataclass(frozen=True)
class RrdContents:
    """What a rerun recording file holds, read back with rerun's own reader."""

    rows: dict[str, int]
    """Temporal rows per entity path."""
    static: set[str]
    """Entity paths logged as static."""
    recordings: int
    blueprints: int
    timelines: set[str]
    """Timelines that every temporal chunk carries."""


def rrd_contents(path: Path, allow_no_footer: bool = False) -> RrdContents:
    """Rows per entity, static entities, stores and timelines of the ``.rrd`` at ``path``.

    ``allow_no_footer``: the file of a writer stopped by a signal has no footer; rerun warns
    (an error under ``-W error``) and reads it all.
    """
    import warnings

    from rerun.chunk import RrdReader  # rerun loads in seconds: only the tests that read .rrd

    rows: dict[str, int] = {}
    static: set[str] = set()
    timelines: set[str] | None = None
    with warnings.catch_warnings():
        if allow_no_footer:
            warnings.filterwarnings("ignore", message="RRD file has no footer")
        reader = RrdReader(path)
        for chunk in reader.stream():
            if chunk.is_static:
                static.add(chunk.entity_path)
                continue
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
            names = set(chunk.timeline_names)
            timelines = names if timelines is None else timelines & names
        recordings, blueprints = len(reader.recordings()), len(reader.blueprints())
    return RrdContents(rows, static, recordings, blueprints, timelines or set())
