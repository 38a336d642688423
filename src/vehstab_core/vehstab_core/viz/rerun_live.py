"""Stream the views of :mod:`vehstab_core.viz.rerun_view` live, one sample at a time (no ROS).

:class:`LiveRerunView` logs the same entity paths, with the same styles and the same blueprint, as
the converter of recorded logs, but row by row as samples arrive: states, commands and statuses
(plain numbers: the ROS bridge node converts the messages at the edge). Each sample's ``t_ns``
is its message's stamp (the ``time`` line, as the converter's); ``log_time`` is when it was
handed over. Sinks, any combination:

* ``connect=URL`` -- a running viewer (``rerun`` started by the user; the default URL
  ``rerun+http://127.0.0.1:9876/proxy`` is the viewer's own gRPC server);
* ``spawn=True`` -- start a viewer process and stream to it;
* ``save=PATH`` -- write an ``.rrd`` file as well (also what the tests use).

Row-by-row logging costs far more than the converter's columns (docs/design.md section 8), so the
scalar series and points are decimated to at most ``LiveOptions.max_rate_hz`` rows per second per
source (0: none); a change of level is always logged. The trajectory and the path through the region are
re-logged every ``LiveOptions.trail_period_s`` as the last ``LiveOptions.trail_points`` samples.
"""

from __future__ import annotations

import math
import os
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import VehstabError
from .rerun_view import (
    _ABOVE,
    LEVEL_COLORS,
    LEVEL_NAMES,
    REGION_DELTA_SCALE,
    SERIES_STYLE,
    ConversionOptions,
    RegionOverlay,
    ViewerError,
    _import_rerun,
    _LEVEL_LOG,
    _log_boundaries,
    _overlay_archetypes,
    _overlay_key,
    build_blueprint,
)

__all__ = ["DEFAULT_VIEWER_URL", "LiveOptions", "LiveSummary", "LiveRerunView"]

DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"
"""gRPC address of a rerun viewer started with its defaults."""


@dataclass(frozen=True)
class LiveOptions:
    """Decimation and overlay sampling of the live view."""

    max_rate_hz: float = 50.0
    """Highest row rate per source (state, command, status) [1/s]; level changes always pass;
    0: every sample."""
    overlay_period_s: float = 0.2
    """Interval between overlay (equilibria, basin edge) samples [s of message time]."""
    trail_period_s: float = 0.5
    """Interval between updates of the trajectory and region path [s of message time]."""
    trail_points: int = 3000
    """Samples kept in the trajectory and region path (after decimation)."""
    application_id: str = "vehstab"
    """rerun application id."""

    def __post_init__(self) -> None:
        if not (self.max_rate_hz >= 0.0 and math.isfinite(self.max_rate_hz)):
            raise VehstabError(f"LiveOptions.max_rate_hz must be >= 0 and finite, "
                               f"got {self.max_rate_hz!r}")
        for name in ("overlay_period_s", "trail_period_s"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise VehstabError(f"LiveOptions.{name} must be > 0 and finite, got {value!r}")
        if isinstance(self.trail_points, bool) or not isinstance(self.trail_points, int) or (
                self.trail_points < 2):
            raise VehstabError(f"LiveOptions.trail_points must be an integer >= 2, "
                               f"got {self.trail_points!r}")


@dataclass(frozen=True)
class LiveSummary:
    """What a :class:`LiveRerunView` logged, returned by :meth:`LiveRerunView.close`."""

    rows: dict[str, int] = field(default_factory=dict)
    """Temporal rows logged per entity path."""
    received: dict[str, int] = field(default_factory=dict)
    """Samples handed in per source (``state``, ``command``, ``status``), before decimation."""
    save: Path | None = None
    """The ``.rrd`` file written, if any."""


class LiveRerunView:
    """Live rerun recording with the converter's entities and blueprint.

    Parameters
    ----------
    connect
        gRPC URL of a running viewer (e.g. :data:`DEFAULT_VIEWER_URL`); None: none.
    spawn
        Start a rerun viewer and stream to it.
    save
        Also write the recording to this ``.rrd`` file.
    overlays
        Region overlays (boundary curves once; equilibria and basin edge while running).
    options
        Decimation and sampling.

    Raises
    ------
    ViewerError
        No sink given, rerun missing, the viewer cannot be started, or ``save`` cannot be written.
    """

    def __init__(self, *, connect: str | None = None, spawn: bool = False,
                 save: str | os.PathLike[str] | None = None,
                 overlays: RegionOverlay | None = None,
                 options: LiveOptions | None = None) -> None:
        if connect is None and not spawn and save is None:
            raise ViewerError("nothing to stream to: give connect=URL, spawn=True and/or save=PATH")
        self._opts = options if options is not None else LiveOptions()
        rr, _ = _import_rerun()
        self._rr = rr
        self._overlays = overlays
        self._save = Path(save) if save is not None else None
        self._rec = rr.RecordingStream(self._opts.application_id, send_properties=False)
        sinks: list[Any] = []
        try:
            if spawn:
                rr.spawn(connect=False, hide_welcome_screen=True)
                sinks.append(rr.GrpcSink())
            if connect is not None:
                sinks.append(rr.GrpcSink(connect))
        except Exception as exc:  # no viewer binary, bad URL, ...
            raise ViewerError(f"cannot reach the rerun viewer: {exc}") from exc
        if self._save is not None:
            try:
                self._save.parent.mkdir(parents=True, exist_ok=True)
                with open(self._save, "wb"):
                    pass
            except OSError as exc:
                raise ViewerError(f"{self._save}: cannot write the recording: "
                                  f"{exc.strerror or exc}") from exc
            sinks.append(rr.FileSink(str(self._save)))
        self._rec.set_sinks(*sinks, default_blueprint=build_blueprint())
        self._t0: int | None = None
        self._last: dict[str, int] = {}
        self._last_level: int | None = None
        self._next_overlay: int | None = None
        self._next_trail: int | None = None
        self._cache: dict[tuple[int, int, int], tuple[Any, Any]] = {}
        self._phase: deque[tuple[float, float]] = deque(maxlen=self._opts.trail_points)
        self._path: deque[tuple[float, float]] = deque(maxlen=self._opts.trail_points)
        self._rows: dict[str, int] = {}
        self._received = {"state": 0, "command": 0, "status": 0}
        self._closed = False
        self._log_static()

    # -- samples -----------------------------------------------------------------------------
    def state(self, t_ns: int, sideslip_angle: float, yaw_rate: float, steering_angle: float,
              speed: float, mu: float = math.nan) -> None:
        """One VehicleState: beta [rad], r [rad/s], delta [rad], V_x [m/s], mu [-] (NaN unknown)."""
        self._received["state"] += 1
        t = int(t_ns)
        if not self._due("state", t):
            return
        rr = self._rr
        self._time(t)
        for path, value in (("/signals/sideslip_angle", sideslip_angle),
                            ("/signals/yaw_rate", yaw_rate),
                            ("/signals/steering_angle", steering_angle),
                            ("/signals/longitudinal_speed", speed)):
            self._scalar(path, value)
        if math.isfinite(sideslip_angle) and math.isfinite(yaw_rate):
            self._phase.append((sideslip_angle, yaw_rate))
            self._log("/phase_plane/state",
                      rr.Points3D([[sideslip_angle, yaw_rate, _ABOVE]]))
        if math.isfinite(steering_angle) and math.isfinite(speed):
            self._path.append((steering_angle, speed))
            self._log("/region/plane/operating_point",
                      rr.Points3D([[steering_angle, speed, _ABOVE]]))
            self._overlay(t, steering_angle, speed, mu)
        if self._next_trail is None or t >= self._next_trail:
            self._next_trail = t + int(self._opts.trail_period_s * 1e9)
            self._trails()

    def command(self, t_ns: int, steering_angle: float, speed: float) -> None:
        """One VehicleCommand: delta [rad], V_x [m/s]."""
        self._received["command"] += 1
        t = int(t_ns)
        if not self._due("command", t):
            return
        self._time(t)
        self._scalar("/command/steering_angle", steering_angle)
        self._scalar("/command/longitudinal_speed", speed)

    def status(self, t_ns: int, level: int, steering_margin: float, speed_margin: float,
               basin_distance: float, reason: str = "") -> None:
        """One StabilityStatus: level code, margins [rad, m/s, -] and the reason text."""
        self._received["status"] += 1
        t, code = int(t_ns), int(level)
        changed = code != self._last_level
        if not (self._due("status", t) or changed):
            return
        rr = self._rr
        self._time(t)
        self._scalar("/margins/steering_margin", steering_margin)
        self._scalar("/margins/speed_margin", speed_margin)
        self._scalar("/margins/basin_distance", basin_distance)
        k = min(max(code, 0), len(LEVEL_NAMES) - 1)
        self._log("/stability/level", rr.Scalars(float(code)),
                  rr.SeriesPoints(colors=[LEVEL_COLORS[k]]))
        if changed:
            self._last_level = code
            name = LEVEL_NAMES[k] if 0 <= code < len(LEVEL_NAMES) else f"level {code}"
            self._log("/stability/log", rr.TextLog(f"{name}: {reason}", level=_LEVEL_LOG[k],
                                                   color=LEVEL_COLORS[k]))

    def close(self) -> LiveSummary:
        """Flush and disconnect every sink (finishes the ``.rrd``); idempotent."""
        if not self._closed:
            self._closed = True
            try:
                self._trails()
                self._rec.flush(timeout_sec=10.0)
            finally:
                self._rec.disconnect()
        return LiveSummary(dict(self._rows), dict(self._received), self._save)

    def __enter__(self) -> LiveRerunView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ---------------------------------------------------------------------------
    def _log_static(self) -> None:
        rr, rec = self._rr, self._rec
        rec.log("/", rr.TextDocument("vehstab live view"), static=True)
        for path, (name, color) in SERIES_STYLE.items():
            rec.log(path, rr.SeriesLines(names=name, colors=[color]), static=True)
        rec.log("/stability/level", rr.SeriesPoints(names="level", marker_sizes=[3.0]),
                static=True)
        rec.log("/phase_plane", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
        rec.log("/region", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
        rec.log("/region/plane", rr.Transform3D(scale=[REGION_DELTA_SCALE, 1.0, 1.0]),
                static=True)
        for path in ("/phase_plane/state", "/region/plane/operating_point"):
            rec.log(path, rr.Points3D.from_fields(colors=[(60, 160, 255)], radii=[-7.0]),
                    static=True)
        if self._overlays is not None:
            _log_boundaries(rr, rec, self._overlays)

    def _due(self, source: str, t: int) -> bool:
        last = self._last.get(source)
        rate = self._opts.max_rate_hz
        if rate > 0.0 and last is not None and 0 <= t - last < 1e9 / rate:
            return False
        self._last[source] = t
        return True

    def _time(self, t: int) -> None:
        """``time``: the sample's own stamp (since the first); ``log_time``: now (its receipt)."""
        if self._t0 is None:
            self._t0 = t
        self._rec.set_time("time", duration=(t - self._t0) / 1e9)
        self._rec.set_time("log_time", timestamp=np.datetime64(time.time_ns(), "ns"))

    def _log(self, path: str, data: Any, *extra: Any) -> None:
        self._rec.log(path, data, *extra)
        self._rows[path] = self._rows.get(path, 0) + 1

    def _scalar(self, path: str, value: float) -> None:
        v = float(value)
        if math.isfinite(v):
            self._log(path, self._rr.Scalars(v))

    def _overlay(self, t: int, d: float, v: float, mu: float) -> None:
        if self._overlays is None or (self._next_overlay is not None and t < self._next_overlay):
            return
        self._next_overlay = t + int(self._opts.overlay_period_s * 1e9)
        key = _overlay_key(ConversionOptions(), d, v, mu)
        if key not in self._cache:
            if len(self._cache) > 4096:
                self._cache.clear()
            self._cache[key] = _overlay_archetypes(self._rr, self._overlays, d, v, mu)
        points, strips = self._cache[key]
        self._log("/phase_plane/equilibria", points)
        self._log("/phase_plane/basin_edge", strips)

    def _trails(self) -> None:
        rr = self._rr
        for path, pts in (("/phase_plane/trajectory", self._phase),
                           ("/region/plane/path", self._path)):
            if len(pts) >= 2:
                xy = np.asarray(pts, dtype=np.float64)
                line = np.column_stack([xy, np.full(len(xy), _ABOVE)])
                self._log(path, rr.LineStrips3D([line], colors=[(150, 150, 150)], radii=[-1.0]))
