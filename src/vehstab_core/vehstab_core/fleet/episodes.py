"""Warning episodes and the per-log summary of a monitored series: the rows of a scan's table.

An episode is a maximal run of consecutive states whose *reported* level (after the monitor's
hysteresis and on-delay) is a warning (LOW_MARGIN, SUBCRITICAL or UNSTABLE); a STALE report, or a
state of another level, ends it. Per episode: first and last state's time [s], the worst reported
level, the smallest finite steering margin [rad] and basin distance [rad, scaled state] of the
unfiltered assessments, the largest |beta| [rad] and the reported reason at the first state of
the worst level. The summary's level shares are shares of time: each state holds until the next
one, at most ``stale_timeout`` (a gap beyond that counts as no data); the last state holds for the
median interval.
"""

from __future__ import annotations

import enum
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..region.assess import Level, _SEVERITY
from ..region.series import MonitorRun, StateSeries

__all__ = ["RowKind", "LogStatus", "WARNING", "Episode", "LogSummaryRow", "episodes",
           "summarise", "COLUMNS", "to_record"]

WARNING = (Level.LOW_MARGIN, Level.SUBCRITICAL, Level.UNSTABLE)
SHARE_LEVELS = (Level.STABLE, Level.LOW_MARGIN, Level.SUBCRITICAL, Level.UNSTABLE, Level.INVALID,
                Level.NOT_APPLICABLE)


class RowKind(enum.Enum):
    """Kind of a row of the scan table."""

    EPISODE = "episode"
    SUMMARY = "summary"
    ERROR = "error"


class LogStatus(enum.Enum):
    """How a log was read."""

    OK = "ok"
    RECOVERED = "truncated_recovered"
    """The writer was killed: read up to the last complete chunk."""
    UNREADABLE = "unreadable"
    """Not an MCAP log, corrupt, no VehicleState topic, or its task failed (see ``error``)."""


@dataclass(frozen=True)
class Episode:
    """One warning episode on one topic of one log."""

    log: str
    topic: str
    start_s: float
    end_s: float
    worst_level: str
    min_steering_margin: float
    min_basin_distance: float
    max_abs_beta: float
    reason: str


@dataclass(frozen=True)
class LogSummaryRow:
    """One log (per VehicleState topic; topic "" for an unreadable log)."""

    log: str
    topic: str
    status: str
    duration_s: float = math.nan
    states: int = 0
    episodes: int = 0
    shares: dict[str, float] = field(default_factory=dict)
    """Level name -> share of time [-]."""
    error: str = ""
    profile: str = ""
    """Input profile the log was read through (``vehstab``: our VehicleState)."""
    beta_source: str = ""
    """Where beta came from: ``measured``, ``lateral_velocity`` or ``estimated``."""
    input_topics: str = ""
    """The topics read (``/topic type (quantities); ...``)."""
    points: dict[str, list[float]] | None = field(default=None, repr=False, compare=False)
    """A subsample (at most :data:`POINTS` states, evenly spaced) of the operating points for the
    report: delta [rad], V_x [m/s], steering margin [rad], reported level; not in the table."""


POINTS = 2000


def _nanmin(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(x.min()) if x.size else math.nan


def episodes(log: str, topic: str, series: StateSeries, run: MonitorRun) -> list[Episode]:
    """The warning episodes of one monitored series."""
    lv = run.level
    warn = np.isin(lv, [int(x) for x in WARNING])
    start = warn & ~np.r_[False, warn[:-1]]
    start |= warn & run.stale_before  # a STALE report between two warnings splits them
    begins = np.flatnonzero(start)
    calm = np.r_[np.flatnonzero(~warn), lv.size]
    first_calm = calm[np.searchsorted(calm, begins)]
    stops = np.minimum(first_calm, np.r_[begins[1:], lv.size])
    out = []
    sev = np.array([_SEVERITY[Level(i)] for i in range(len(Level))])
    a = run.assessment
    for b0, stop in zip(begins.tolist(), stops.tolist()):
        seg = slice(b0, stop)
        worst_i = b0 + int(np.argmax(sev[lv[seg]]))
        out.append(Episode(log, topic, float(series.stamp[b0]), float(series.stamp[stop - 1]),
                           Level(int(lv[worst_i])).name, _nanmin(a.steering_margin[seg]),
                           _nanmin(a.basin_distance[seg]),
                           float(np.max(np.abs(series.sideslip_angle[seg]))),
                           run.reason(worst_i)))
    return out


def summarise(log: str, topic: str, series: StateSeries, run: MonitorRun, n_episodes: int,
              stale_timeout: float, status: LogStatus) -> LogSummaryRow:
    """The summary row of one monitored series."""
    t = series.stamp
    n = t.size
    if n == 0:
        return LogSummaryRow(log, topic, status.value, 0.0, 0, 0, {})
    dt = np.diff(t)
    last = float(np.median(dt)) if dt.size else 0.0
    hold = np.minimum(np.r_[dt, last], stale_timeout)
    total = float(hold.sum())
    shares = {}
    for lvl in SHARE_LEVELS:
        w = float(hold[run.level == int(lvl)].sum())
        shares[lvl.name] = w / total if total > 0 else float(np.mean(run.level == int(lvl)))
    k = np.unique(np.linspace(0, n - 1, min(n, POINTS)).astype(int))
    points = {"steering_angle": series.steering_angle[k].tolist(),
              "speed": series.longitudinal_speed[k].tolist(),
              "steering_margin": run.assessment.steering_margin[k].tolist(),
              "level": run.level[k].astype(int).tolist()}
    return LogSummaryRow(log, topic, status.value, float(t[-1] - t[0]), int(n), n_episodes,
                         shares, points=points)


COLUMNS = ("kind", "log", "topic", "start_s", "end_s", "worst_level", "min_steering_margin",
           "min_basin_distance", "max_abs_beta", "reason", "status", "duration_s", "states",
           "episodes") + tuple(f"share_{lv.name}" for lv in SHARE_LEVELS) + (
    "profile", "beta_source", "input_topics", "error")
"""Columns of the scan table: episode rows fill the first ten, summary and error rows the rest
(an error row of a scan with a profile names it)."""


def to_record(row: Episode | LogSummaryRow) -> dict:
    """A row as a dict over :data:`COLUMNS` (missing values NaN or "")."""
    rec: dict = {c: "" for c in COLUMNS}
    for c in ("start_s", "end_s", "min_steering_margin", "min_basin_distance", "max_abs_beta",
              "duration_s") + tuple(f"share_{lv.name}" for lv in SHARE_LEVELS):
        rec[c] = math.nan
    rec["states"] = rec["episodes"] = 0
    if isinstance(row, Episode):
        rec.update(asdict(row))
        rec["kind"] = RowKind.EPISODE.value
    else:
        d = asdict(row)
        shares = d.pop("shares")
        d.pop("points")
        rec.update(d)
        rec.update({f"share_{k}": v for k, v in shares.items()})
        rec["kind"] = (RowKind.ERROR if row.status == LogStatus.UNREADABLE.value
                       else RowKind.SUMMARY).value
    return rec
