"""Convert a vehstab MCAP log into a rerun recording with a blueprint made for lateral stability.

Entities (time lines ``time``: the messages' stamps, seconds since the first; ``log_time``:
receive time)
----------------------------------------------------------------------------------------------
From ``VehicleState`` (SI units, as in the message):

* ``/signals/sideslip_angle`` beta [rad], ``/signals/yaw_rate`` r [rad/s],
  ``/signals/steering_angle`` delta [rad], ``/signals/longitudinal_speed`` V_x [m/s]
* ``/phase_plane/state`` the current (beta, r); ``/phase_plane/trajectory`` the whole path (static)
* ``/region/operating_point`` the current (delta, V_x); ``/region/path`` the whole path (static)

From ``VehicleCommand``: ``/command/steering_angle`` [rad], ``/command/longitudinal_speed`` [m/s].

From ``StabilityStatus``: ``/margins/steering_margin`` [rad], ``/margins/speed_margin`` [m/s],
``/margins/basin_distance`` [-] (non-finite values, e.g. "no boundary", are left out of the plot),
``/stability/level`` (level code as coloured points) and ``/stability/log`` (a text line per
change of level, with the reason).

From an optional :class:`RegionOverlay` (the precomputed stability region):
``/region/boundary/<name>`` boundary curves in (delta, V_x) (static),
``/phase_plane/equilibria`` the equilibria for the current input (green stable, red unstable) and
``/phase_plane/basin_edge`` the edge of the current equilibrium's basin of attraction.

The planes are drawn in 3D views seen from above (x right, y up; rerun's 2D views point y down):
the phase plane in (beta [rad], r [rad/s]); the region with delta scaled by
:data:`REGION_DELTA_SCALE` on screen (an entity transform: logged values stay SI) so that
steering angles of a few hundredths of a radian and speeds of tens of m/s share one picture.

Signals are logged column-wise with ``send_columns`` (a 10-minute 100 Hz log converts in seconds;
decoding the CDR dominates), the overlays row by row at most every
``ConversionOptions.overlay_period_s`` of log time.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ..errors import VehstabError
from ..logs.errors import LogSchemaError
from ..logs.reader import McapLogReader

if TYPE_CHECKING:  # rerun is imported lazily: `vehstab --help` must not pay for it
    import rerun as rr
    import rerun.blueprint as rrb

__all__ = [
    "STATE_TYPE",
    "COMMAND_TYPE",
    "STATUS_TYPE",
    "LEVEL_NAMES",
    "LEVEL_COLORS",
    "REGION_DELTA_SCALE",
    "SERIES_STYLE",
    "RegionOverlay",
    "ConversionOptions",
    "ConversionResult",
    "ViewerError",
    "log_to_rerun",
    "build_blueprint",
    "add_rerun_arguments",
    "main_rerun",
]

STATE_TYPE = "vehstab_msgs/msg/VehicleState"
COMMAND_TYPE = "vehstab_msgs/msg/VehicleCommand"
STATUS_TYPE = "vehstab_msgs/msg/StabilityStatus"

LEVEL_NAMES = ("STABLE", "LOW_MARGIN", "SUBCRITICAL", "UNSTABLE", "INVALID", "STALE",
               "NOT_APPLICABLE")
"""Level names by code, as in ``StabilityStatus.msg``."""
LEVEL_COLORS = (
    (46, 160, 67), (230, 190, 30), (240, 120, 20), (220, 40, 40), (170, 60, 200),
    (130, 130, 130), (90, 140, 200),
)
"""RGB colour of each level code."""
_LEVEL_LOG = ("INFO", "WARN", "WARN", "ERROR", "ERROR", "WARN", "DEBUG")
REGION_DELTA_SCALE = 100.0
"""On-screen stretch of the steering axis of the region view [m/s per rad]."""
_STABLE_COLOR = (46, 160, 67)
_UNSTABLE_COLOR = (220, 40, 40)
SERIES_STYLE: Mapping[str, tuple[str, tuple[int, int, int]]] = {
    "/signals/sideslip_angle": ("β [rad]", (31, 119, 180)),
    "/signals/yaw_rate": ("r [rad/s]", (255, 127, 14)),
    "/signals/steering_angle": ("δ state [rad]", (44, 160, 44)),
    "/signals/longitudinal_speed": ("V_x state [m/s]", (148, 103, 189)),
    "/command/steering_angle": ("δ command [rad]", (23, 190, 207)),
    "/command/longitudinal_speed": ("V_x command [m/s]", (188, 189, 34)),
    "/margins/steering_margin": ("steering margin [rad]", (44, 160, 44)),
    "/margins/speed_margin": ("speed margin [m/s]", (148, 103, 189)),
    "/margins/basin_distance": ("basin distance [-]", (31, 119, 180)),
}
"""Legend name and RGB colour of each scalar series (shared with the live view)."""


class ViewerError(VehstabError):
    """rerun is missing or the viewer cannot be started or written to."""


@runtime_checkable
class RegionOverlay(Protocol):
    """What the converter needs from a stability region to draw the model-dependent overlays.

    Implementations must be cheap enough to call a few times per second of log; return empty
    sequences where nothing is known. Angles in rad, speeds in m/s, yaw rates in rad/s.
    """

    def boundary_curves(self) -> Sequence[tuple[str, NDArray[np.float64]]]:
        """Named stability-boundary curves, each an ``(N, 2)`` array of (delta, V_x)."""
        ...

    def equilibria(
        self, steering_angle: float, speed: float, mu: float
    ) -> Sequence[tuple[float, float, bool]]:
        """Equilibria ``(beta, r, stable)`` at these inputs; ``mu`` NaN means the preset's road."""
        ...

    def basin_edge(
        self, steering_angle: float, speed: float, mu: float
    ) -> Sequence[NDArray[np.float64]]:
        """Edge of the basin of the stable equilibrium, as ``(N, 2)`` polylines of (beta, r)."""
        ...


@dataclass(frozen=True)
class ConversionOptions:
    """Which topics to convert and how often to sample the overlays."""

    state_topic: str | None = None
    """VehicleState topic; None: the only topic of that type in the log."""
    command_topic: str | None = None
    """VehicleCommand topic; None: the only one, or none if the log has none."""
    status_topic: str | None = None
    """StabilityStatus topic; None: the only one, or none if the log has none."""
    overlay_period_s: float = 0.1
    """Log-time interval between overlay samples [s]."""
    overlay_steering_step: float = 1e-3
    """Inputs closer than this in delta share one overlay evaluation (cache) [rad]."""
    overlay_speed_step: float = 0.1
    """Inputs closer than this in V_x share one overlay evaluation (cache) [m/s]."""
    application_id: str = "vehstab"
    """rerun application id."""

    def __post_init__(self) -> None:
        for name in ("overlay_period_s", "overlay_steering_step", "overlay_speed_step"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise VehstabError(f"ConversionOptions.{name} must be > 0 and finite, got {value!r}")


@dataclass(frozen=True)
class ConversionResult:
    """What :func:`log_to_rerun` logged."""

    success: bool
    """True if the recording was written (and/or sent to the viewer)."""
    message: str
    """One-line summary."""
    rrd_path: Path | None
    """The saved recording, if ``save`` was given."""
    rows: Mapping[str, int] = field(default_factory=dict)
    """Rows logged per (non-static) entity path."""
    topics: Mapping[str, str] = field(default_factory=dict)
    """Topics converted, by role (``state``, ``command``, ``status``)."""
    seconds: float = 0.0
    """Wall time of the conversion [s]."""


def _import_rerun() -> tuple[Any, Any]:
    try:
        import rerun  # optional extra: ~660 MB, loaded only to convert
        import rerun.blueprint  # optional extra (rerun)
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ViewerError(f"rerun-sdk is not installed ({exc}); pip install rerun-sdk") from exc
    return rerun, rerun.blueprint


# -- blueprint ---------------------------------------------------------------------------------
def _plane_view(rrb: Any, rr: Any, name: str, origin: str, center: tuple[float, float],
                height: float, spacing: float) -> Any:
    """A 3D view looking straight down on the z = 0 plane, x right and y up."""
    return rrb.Spatial3DView(
        name=name,
        origin=origin,
        line_grid=rrb.LineGrid3D(visible=True, spacing=spacing, plane=rr.components.Plane3D.XY),
        eye_controls=rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=[center[0], center[1], height],
            look_target=[center[0], center[1], 0.0],
            eye_up=[0.0, 1.0, 0.0],
        ),
    )


def build_blueprint() -> rrb.Blueprint:
    """The layout: time series on the left; phase plane, region and level log on the right."""
    rr, rrb = _import_rerun()
    series = rrb.Vertical(
        rrb.TimeSeriesView(
            name="sideslip β [rad], yaw rate r [rad/s]",
            origin="/signals",
            contents=["/signals/sideslip_angle", "/signals/yaw_rate"],
        ),
        rrb.TimeSeriesView(
            name="steering δ [rad]: state and command",
            origin="/",
            contents=["/signals/steering_angle", "/command/steering_angle"],
        ),
        rrb.TimeSeriesView(
            name="speed V_x [m/s]: state, command and speed margin",
            origin="/",
            contents=["/signals/longitudinal_speed", "/command/longitudinal_speed",
                      "/margins/speed_margin"],
        ),
        rrb.TimeSeriesView(
            name="steering margin [rad], basin distance [-] (> 0: inside)",
            origin="/margins",
            contents=["/margins/steering_margin", "/margins/basin_distance"],
        ),
        rrb.TimeSeriesView(
            name="level (0 STABLE, 1 LOW_MARGIN, 2 SUBCRITICAL, 3 UNSTABLE, 4-6 no verdict)",
            origin="/stability/level",
            axis_y=rrb.ScalarAxis(range=(-0.5, 6.5), zoom_lock=True),
        ),
    )
    planes = rrb.Vertical(
        _plane_view(rrb, rr, "phase plane: β [rad] →, r [rad/s] ↑", "/phase_plane",
                    (0.0, 0.0), 1.2, 0.1),
        _plane_view(rrb, rr, f"stability region: δ [rad] ×{REGION_DELTA_SCALE:g} →, V_x [m/s] ↑",
                    "/region", (0.0, 25.0), 55.0, 5.0),
        rrb.TextLogView(name="level changes", origin="/stability/log"),
        row_shares=[2.0, 2.0, 1.0],
    )
    return rrb.Blueprint(
        rrb.Horizontal(series, planes, column_shares=[3.0, 2.0]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="time"),
    )


# -- conversion --------------------------------------------------------------------------------
def _pick_topic(
    reader: McapLogReader, type_name: str, wanted: str | None, required: bool
) -> str | None:
    topics = reader.summary.topics
    if wanted is not None:
        info = topics.get(wanted)
        if info is None:
            raise LogSchemaError(f"{reader.path}: no topic {wanted} (has: {', '.join(topics)})")
        if info.type_name != type_name:
            raise LogSchemaError(
                f"{reader.path}: topic {wanted} has type {info.type_name}, not {type_name}"
            )
        return wanted
    found = sorted(t for t, info in topics.items() if info.type_name == type_name)
    if len(found) > 1:
        raise LogSchemaError(
            f"{reader.path}: several {type_name} topics ({', '.join(found)}); choose one"
        )
    if not found:
        if required:
            raise LogSchemaError(f"{reader.path}: no {type_name} topic in the log")
        return None
    return found[0]


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _columns(
    reader: McapLogReader, topic: str | None, fields: Mapping[str, Callable[[Any], Any]],
    stamp: Callable[[Any], Any] = lambda m: m.header.stamp,
) -> dict[str, NDArray[Any]]:
    """Decode ``topic`` into one array per field, plus ``t_ns``: rows of (the message's stamp,
    its log time) [ns], the ``time`` and ``log_time`` lines.

    The ``time`` line is the stamp, not the receive time: on a loaded machine messages arrive in
    bursts, and receive times drew the demo's straight steering ramp as stairs.
    """
    values: dict[str, list[Any]] = {"t_ns": [], **{k: [] for k in fields}}
    if topic is not None:
        getters = list(fields.items())
        t_list = values["t_ns"]
        for item in reader.decoded_messages([topic]):
            m = item.message
            t_list.append((_stamp_ns(stamp(m)), item.log_time_ns))
            for key, get in getters:
                values[key].append(get(m))
    out: dict[str, NDArray[Any]] = {}
    for key, seq in values.items():
        dtype: Any = np.int64 if key in ("t_ns", "level") else (
            object if key == "reason" else np.float64)
        out[key] = np.asarray(seq, dtype=dtype)
    out["t_ns"] = out["t_ns"].reshape(-1, 2)
    return out


class _Logger:
    """Sends columns and rows to one recording and counts rows per entity."""

    def __init__(self, rr: Any, rec: Any, t0_ns: int) -> None:
        self.rr = rr
        self.rec = rec
        self.t0_ns = t0_ns
        self.rows: dict[str, int] = {}

    def indexes(self, t_ns: NDArray[np.int64]) -> list[Any]:
        """``t_ns``: rows of (stamp, log time) [ns] (see :func:`_columns`)."""
        rr = self.rr
        return [
            rr.TimeColumn("time", duration=(t_ns[:, 0] - self.t0_ns) / 1e9),
            rr.TimeColumn("log_time", timestamp=t_ns[:, 1].astype("datetime64[ns]")),
        ]

    def columns(self, path: str, t_ns: NDArray[np.int64], columns: Any) -> None:
        if len(t_ns) == 0:
            return
        self.rec.send_columns(path, indexes=self.indexes(t_ns), columns=columns)
        self.rows[path] = self.rows.get(path, 0) + len(t_ns)

    def scalars(self, path: str, t_ns: NDArray[np.int64], values: NDArray[Any]) -> None:
        values = np.asarray(values, dtype=np.float64)
        keep = np.isfinite(values)
        name, color = SERIES_STYLE[path]
        self.rec.log(path, self.rr.SeriesLines(names=name, colors=[color]), static=True)
        self.columns(path, t_ns[keep], self.rr.Scalars.columns(scalars=values[keep]))

    def row(self, path: str, t_ns: NDArray[np.int64], archetype: Any) -> None:
        """One row at ``t_ns`` = (stamp, log time) [ns]."""
        self.rec.set_time("time", duration=(int(t_ns[0]) - self.t0_ns) / 1e9)
        self.rec.set_time("log_time", timestamp=np.datetime64(int(t_ns[1]), "ns"))
        self.rec.log(path, archetype)
        self.rows[path] = self.rows.get(path, 0) + 1


def _xy0(x: NDArray[Any], y: NDArray[Any], z: float = 0.0) -> NDArray[np.float64]:
    """Points on the plane z = ``z`` (the moving points sit slightly above the overlays)."""
    return np.column_stack([x, y, np.full(len(x), z)]).astype(np.float64)


_ABOVE = 1e-3  # z of the moving points, so that they are drawn over equilibria and curves


def _safe_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "_-" else "_" for c in name) or "curve"


def _log_states(log: _Logger, s: dict[str, NDArray[Any]]) -> None:
    rr = log.rr
    t = s["t_ns"]
    log.scalars("/signals/sideslip_angle", t, s["beta"])
    log.scalars("/signals/yaw_rate", t, s["r"])
    log.scalars("/signals/steering_angle", t, s["delta"])
    log.scalars("/signals/longitudinal_speed", t, s["v"])
    ok = np.isfinite(s["beta"]) & np.isfinite(s["r"])
    phase = _xy0(s["beta"][ok], s["r"][ok], _ABOVE)
    log.rec.log("/phase_plane", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
    if len(phase):
        log.rec.log("/phase_plane/trajectory",
                    rr.LineStrips3D([phase], colors=[(150, 150, 150)], radii=[-1.0]), static=True)
    log.rec.log("/phase_plane/state", rr.Points3D.from_fields(colors=[(60, 160, 255)],
                                                                radii=[-7.0]), static=True)
    log.columns("/phase_plane/state", t[ok], rr.Points3D.columns(positions=phase))
    ok = np.isfinite(s["delta"]) & np.isfinite(s["v"])
    region = _xy0(s["delta"][ok], s["v"][ok], _ABOVE)
    log.rec.log("/region", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
    log.rec.log("/region/plane", rr.Transform3D(scale=[REGION_DELTA_SCALE, 1.0, 1.0]), static=True)
    if len(region):
        log.rec.log("/region/plane/path",
                    rr.LineStrips3D([region], colors=[(150, 150, 150)], radii=[-1.0]), static=True)
    log.rec.log("/region/plane/operating_point",
                rr.Points3D.from_fields(colors=[(60, 160, 255)], radii=[-7.0]), static=True)
    log.columns("/region/plane/operating_point", t[ok], rr.Points3D.columns(positions=region))


def _log_commands(log: _Logger, c: dict[str, NDArray[Any]]) -> None:
    log.scalars("/command/steering_angle", c["t_ns"], c["delta"])
    log.scalars("/command/longitudinal_speed", c["t_ns"], c["v"])


def _log_statuses(log: _Logger, st: dict[str, NDArray[Any]]) -> None:
    rr = log.rr
    t = st["t_ns"]
    log.scalars("/margins/steering_margin", t, st["steering_margin"])
    log.scalars("/margins/speed_margin", t, st["speed_margin"])
    log.scalars("/margins/basin_distance", t, st["basin_distance"])
    level = st["level"]
    if len(level) == 0:
        return
    code = np.clip(level, 0, len(LEVEL_NAMES) - 1)
    palette = np.array(LEVEL_COLORS, dtype=np.uint8)
    log.rec.log("/stability/level", rr.SeriesPoints(names="level", marker_sizes=[3.0]), static=True)
    log.columns(
        "/stability/level", t,
        [*rr.Scalars.columns(scalars=level.astype(np.float64)),
         *rr.SeriesPoints.columns(colors=palette[code])],
    )
    change = np.flatnonzero(np.r_[True, level[1:] != level[:-1]])
    text = [
        f"{LEVEL_NAMES[code[i]] if 0 <= level[i] < len(LEVEL_NAMES) else f'level {level[i]}'}"
        f": {st['reason'][i]}" for i in change
    ]
    log.columns(
        "/stability/log", t[change],
        rr.TextLog.columns(text=text, level=[_LEVEL_LOG[code[i]] for i in change],
                           color=palette[code[change]]),
    )


def _log_boundaries(rr: Any, rec: Any, overlay: RegionOverlay) -> None:
    """The overlay's boundary curves as static line strips in the region view."""
    for name, curve in overlay.boundary_curves():
        pts = np.asarray(curve, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise VehstabError(f"overlay boundary curve {name!r} is not an (N, 2) array")
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) >= 2:
            rec.log(f"/region/plane/boundary/{_safe_name(name)}",
                    rr.LineStrips3D([_xy0(pts[:, 0], pts[:, 1])], labels=[name],
                                    show_labels=False, colors=[(220, 40, 40)],
                                    radii=[-2.0]), static=True)


def _overlay_archetypes(rr: Any, overlay: RegionOverlay, d: float, speed: float,
                        m: float) -> tuple[Any, Any]:
    """(equilibria points, basin-edge strips) of the overlay at one input."""
    eq = np.asarray([(b, r, bool(st)) for b, r, st in overlay.equilibria(d, speed, m)],
                    dtype=np.float64).reshape(-1, 3)
    edges = [np.asarray(e, dtype=np.float64) for e in overlay.basin_edge(d, speed, m)]
    points = rr.Points3D(
        _xy0(eq[:, 0], eq[:, 1]),
        colors=[_STABLE_COLOR if st else _UNSTABLE_COLOR for st in eq[:, 2]],
        radii=[-5.0],
    )
    strips = rr.LineStrips3D(
        [_xy0(e[:, 0], e[:, 1]) for e in edges if e.ndim == 2 and len(e) >= 2],
        colors=[(230, 190, 30)], radii=[-2.0],
    )
    return points, strips


def _overlay_key(options: ConversionOptions, d: float, speed: float,
                 m: float) -> tuple[int, int, int]:
    """Cache key: inputs closer than the options' steps share one overlay evaluation."""
    return (round(d / options.overlay_steering_step), round(speed / options.overlay_speed_step),
            round(m * 1000) if math.isfinite(m) else -1)


def _log_overlays(log: _Logger, s: dict[str, NDArray[Any]], overlay: RegionOverlay,
                  options: ConversionOptions) -> None:
    rr = log.rr
    _log_boundaries(rr, log.rec, overlay)
    period_ns = int(options.overlay_period_s * 1e9)
    cache: dict[tuple[int, int, int], tuple[Any, Any]] = {}
    next_t: int | None = None
    t_all, delta, v, mu = s["t_ns"], s["delta"], s["v"], s["mu"]
    for i in range(len(t_all)):
        t = int(t_all[i, 0])
        if next_t is not None and t < next_t:
            continue
        d, speed, m = float(delta[i]), float(v[i]), float(mu[i])
        if not (math.isfinite(d) and math.isfinite(speed)):
            continue
        next_t = t + period_ns
        key = _overlay_key(options, d, speed, m)
        if key not in cache:
            cache[key] = _overlay_archetypes(rr, overlay, d, speed, m)
        points, strips = cache[key]
        log.row("/phase_plane/equilibria", t_all[i], points)
        log.row("/phase_plane/basin_edge", t_all[i], strips)


def _open_sinks(rr: Any, rec: Any, save: Path | None, spawn: bool, blueprint: Any) -> None:
    sinks = []
    if spawn:
        try:
            rr.spawn(connect=False, hide_welcome_screen=True)
        except Exception as exc:  # no viewer binary, no display, port taken, ...
            raise ViewerError(f"cannot start the rerun viewer: {exc}") from exc
        sinks.append(rr.GrpcSink())
    if save is not None:
        try:
            save.parent.mkdir(parents=True, exist_ok=True)
            with open(save, "wb"):
                pass
        except OSError as exc:
            raise ViewerError(f"{save}: cannot write the recording: {exc.strerror or exc}") from exc
        sinks.append(rr.FileSink(str(save)))
    rec.set_sinks(*sinks, default_blueprint=blueprint)


@dataclass(frozen=True)
class _LogColumns:
    """What a recording is made of: the chosen topics and their messages as columns."""

    state_topic: str
    command_topic: str | None
    status_topic: str | None
    states: dict[str, Any]
    commands: dict[str, Any]
    statuses: dict[str, Any]
    t0: int
    """Time origin of the recording [ns]: the first message of the three topics."""

    def topics(self) -> dict[str, str]:
        """Role -> topic of the topics found."""
        return {k: v for k, v in (("state", self.state_topic), ("command", self.command_topic),
                                  ("status", self.status_topic)) if v is not None}


def _read_log(log_path: str | os.PathLike[str], opts: ConversionOptions) -> _LogColumns:
    """The state, command and status columns of an MCAP log (LogFileError when unreadable)."""
    with McapLogReader(log_path) as reader:
        state_topic = _pick_topic(reader, STATE_TYPE, opts.state_topic, required=True)
        command_topic = _pick_topic(reader, COMMAND_TYPE, opts.command_topic, required=False)
        status_topic = _pick_topic(reader, STATUS_TYPE, opts.status_topic, required=False)
        states = _columns(reader, state_topic, {
            "beta": lambda m: m.sideslip_angle, "r": lambda m: m.yaw_rate,
            "delta": lambda m: m.steering_angle, "v": lambda m: m.longitudinal_speed,
            "mu": lambda m: m.friction_coefficient,
        })
        commands = _columns(reader, command_topic, {
            "delta": lambda m: m.steering_angle, "v": lambda m: m.longitudinal_speed,
        })
        statuses = _columns(reader, status_topic, {
            "level": lambda m: m.level, "steering_margin": lambda m: m.steering_margin,
            "speed_margin": lambda m: m.speed_margin, "basin_distance": lambda m: m.basin_distance,
            "reason": lambda m: m.reason,
        }, stamp=lambda m: m.source_stamp)  # the judged state's (header.stamp of a STALE
        # status is the monitor's clock, not the states' time line)
        t0 = reader.summary.start_time_ns
    starts = [int(a["t_ns"][:, 0].min()) for a in (states, commands, statuses)
              if len(a["t_ns"])]
    t0 = min(starts) if starts else t0
    return _LogColumns(state_topic, command_topic, status_topic, states, commands, statuses, t0)


def _record(rr: Any, name: str, data: _LogColumns, save_path: Path | None, spawn: bool,
            overlays: RegionOverlay | None, opts: ConversionOptions) -> dict[str, int]:
    """Log everything to a new recording stream sent to its sinks; rows logged per entity."""
    blueprint = build_blueprint()
    rec = rr.RecordingStream(opts.application_id, send_properties=False)
    try:
        _open_sinks(rr, rec, save_path, spawn, blueprint)
        log = _Logger(rr, rec, data.t0)
        rec.log("/", rr.TextDocument(
            f"vehstab log {name}: state {data.state_topic}, command {data.command_topic}, "
            f"status {data.status_topic}"), static=True)
        _log_states(log, data.states)
        _log_commands(log, data.commands)
        _log_statuses(log, data.statuses)
        if overlays is not None:
            _log_overlays(log, data.states, overlays, opts)
        rec.flush()
    finally:
        rec.disconnect()
    return dict(log.rows)


def log_to_rerun(
    log_path: str | os.PathLike[str],
    *,
    save: str | os.PathLike[str] | None = None,
    spawn: bool = False,
    overlays: RegionOverlay | None = None,
    options: ConversionOptions | None = None,
) -> ConversionResult:
    """Convert an MCAP log into a rerun recording, saved to ``save`` and/or sent to a new viewer.

    Parameters
    ----------
    log_path
        A finished ``ros2``-profile MCAP log with a ``VehicleState`` topic.
    save
        Write the recording (with its blueprint) to this ``.rrd`` file.
    spawn
        Start a rerun viewer and stream the recording to it.
    overlays
        Source of the region overlays (boundary curves, equilibria, basin edge); None: none.
    options
        Topic choice and overlay sampling.

    Raises
    ------
    LogFileError
        The log is missing, malformed, truncated, of another profile, or has no state topic.
    ViewerError
        rerun is missing, the viewer cannot start, or ``save`` cannot be written.
    """
    started = time.perf_counter()
    opts = options if options is not None else ConversionOptions()
    if save is None and not spawn:
        raise ViewerError("nothing to do: give save=PATH and/or spawn=True")
    data = _read_log(log_path, opts)  # a bad log fails before the seconds of importing rerun
    rr, _ = _import_rerun()
    save_path = Path(save) if save is not None else None
    rows = _record(rr, Path(log_path).name, data, save_path, spawn, overlays, opts)
    elapsed = time.perf_counter() - started
    where = f" into {save_path}" if save_path is not None else ""
    return ConversionResult(
        success=True,
        message=(f"converted {len(data.states['t_ns'])} states, {len(data.commands['t_ns'])} "
                 f"commands and {len(data.statuses['t_ns'])} statuses{where} in {elapsed:.1f} s"),
        rrd_path=save_path,
        rows=rows,
        topics=data.topics(),
        seconds=elapsed,
    )


# -- command line ------------------------------------------------------------------------------
def add_rerun_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``vehstab rerun`` to ``parser``."""
    parser.add_argument("log", help="MCAP log (ros2 profile) to convert")
    parser.add_argument("--save", default=None, metavar="OUT.rrd",
                        help="write the recording here (default: LOG with suffix .rrd, "
                             "unless --spawn is given)")
    parser.add_argument("--spawn", action="store_true", help="open a rerun viewer and stream to it")
    parser.add_argument("--state-topic", default=None, help="VehicleState topic (default: the only one)")
    parser.add_argument("--status-topic", default=None,
                        help="StabilityStatus topic (default: the only one)")
    parser.add_argument("--command-topic", default=None,
                        help="VehicleCommand topic (default: the only one)")
    parser.add_argument("--json", action="store_true", help="machine-readable result on stdout")


def main_rerun(args: argparse.Namespace, overlays: RegionOverlay | None = None) -> int:
    """Run ``vehstab rerun`` for parsed ``args``: 0 on success, 2 with a message on stderr."""
    save = args.save
    if save is None and not args.spawn:
        save = str(Path(args.log).with_suffix(".rrd"))
    try:
        result = log_to_rerun(
            args.log, save=save, spawn=args.spawn, overlays=overlays,
            options=ConversionOptions(state_topic=args.state_topic, status_topic=args.status_topic,
                                      command_topic=args.command_topic),
        )
    except VehstabError as exc:
        print(f"vehstab rerun: error: {exc}", file=sys.stderr)
        return 2
    if getattr(args, "json", False):
        print(json.dumps({
            "success": result.success, "message": result.message,
            "rrd_path": str(result.rrd_path) if result.rrd_path else None,
            "rows": dict(result.rows), "topics": dict(result.topics), "seconds": result.seconds,
        }, indent=2))
    else:
        print(result.message, file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry point: ``python -m vehstab_core.viz.rerun_view LOG.mcap [--save] [--spawn]``."""
    parser = argparse.ArgumentParser(prog="vehstab rerun", description=__doc__.split("\n")[0])
    add_rerun_arguments(parser)
    return main_rerun(parser.parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
