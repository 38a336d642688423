"""One log through the batch monitor: the work of one scan task, without Dask.

:func:`scan_log` reads a log's states (:mod:`.logstates`), assesses them in one batch per topic,
runs the monitor's hysteresis over the series (:func:`~vehstab_core.region.series.run_monitor`)
and returns its rows (:mod:`.episodes`). A large log is split by log time into windows
(:func:`assess_window`, one task each) whose assessments :func:`finish_log` joins before the
monitor runs: the assessment is the expensive part and has no state; the hysteresis is cheap and
needs the whole series in order. With :attr:`ScanOptions.inputs` every log is read as a log of
another stack through that input profile (:mod:`.stacklog`), one window per log. Any
:class:`~vehstab_core.errors.VehstabError` of the input becomes an error row.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import VehstabError
from ..region.assess import AssessOptions, StabilityMonitor
from ..region.batch import BatchAssessment, assess_batch, concat_batches
from ..region.series import StateSeries, run_monitor
from ..region.table import Region
from .episodes import Episode, LogStatus, LogSummaryRow, episodes, summarise
from .logstates import StateSource, read_log_states
from .stacklog import StackInputs, read_stack_states

__all__ = ["ScanOptions", "WindowResult", "scan_log", "assess_window", "finish_log",
           "error_row"]


@dataclass(frozen=True)
class ScanOptions:
    """The monitor's settings for a scan, and how logs are cut into tasks."""

    assess: AssessOptions = field(default_factory=AssessOptions)
    hold_time: float = 0.3
    """As :class:`~vehstab_core.region.assess.StabilityMonitor` [s]."""
    stale_timeout: float = 0.5
    """[s]"""
    unstable_delay: float = 0.0
    """[s]"""
    window_states: int = 500_000
    """A log with more states than this is assessed in windows of about this many states, one
    task each (about 40 s of one core at known friction; 83 min of states at 100 Hz, so a
    one-hour log is one task: a window's assessments travel to the joining task, ~200 bytes
    per state)."""
    inputs: StackInputs | None = None
    """Read every log through this input profile (logs of another stack; never split); None:
    our own VehicleState logs."""

    def monitor(self, region: Region) -> StabilityMonitor:
        """A fresh monitor with these settings."""
        return StabilityMonitor(region, self.assess, self.hold_time, self.stale_timeout,
                                self.unstable_delay)


@dataclass(frozen=True)
class WindowResult:
    """The assessed states of one window of a log, per topic."""

    path: str
    states: dict[str, StateSeries]
    batches: dict[str, BatchAssessment]
    recovered: bool = False
    error: str = ""
    sources: dict[str, StateSource] = field(default_factory=dict)
    """Per topic: where its states came from."""


def error_row(path: str | os.PathLike[str], error: str, profile: str = "") -> LogSummaryRow:
    """The row of a log that could not be scanned (``profile``: the one it was read through)."""
    return LogSummaryRow(str(path), "", LogStatus.UNREADABLE.value, error=error,
                         profile=profile)


def assess_window(region: Region, path: str, options: ScanOptions,
                  start_ns: int | None = None, end_ns: int | None = None) -> WindowResult:
    """Read and assess the states of ``path`` with log times in [start_ns, end_ns) (the whole
    log with :attr:`ScanOptions.inputs`)."""
    try:
        if options.inputs is None:
            states = read_log_states(path, start_ns, end_ns)
        else:
            states = read_stack_states(path, options.inputs, region.params)
    except VehstabError as exc:
        return WindowResult(str(path), {}, {}, error=str(exc))
    return WindowResult(str(path), states.series, {
        t: assess_batch(region, s.steering_angle, s.longitudinal_speed, s.sideslip_angle,
                        s.yaw_rate, s.mu, s.sideslip_angle_stddev, options.assess)
        for t, s in states.series.items()}, states.recovered, sources=states.sources)


def _concat_series(parts: list[StateSeries]) -> StateSeries:
    f = lambda k: np.concatenate([getattr(p, k) for p in parts])
    return StateSeries(f("stamp"), f("steering_angle"), f("longitudinal_speed"),
                       f("sideslip_angle"), f("yaw_rate"), f("mu"), f("sideslip_angle_stddev"))


def finish_log(region: Region, windows: list[WindowResult], options: ScanOptions
               ) -> list[Episode | LogSummaryRow]:
    """The rows of a log from its windows in time order: the monitor over each topic's series."""
    path = windows[0].path
    errors = [w.error for w in windows if w.error]
    if errors:
        return [error_row(path, errors[0],
                          options.inputs.profile if options.inputs is not None else "")]
    status = LogStatus.RECOVERED if any(w.recovered for w in windows) else LogStatus.OK
    rows: list[Episode | LogSummaryRow] = []
    topics = sorted({t for w in windows for t in w.states})
    for topic in topics:
        have = [w for w in windows if topic in w.states]
        series = _concat_series([w.states[topic] for w in have])
        batch = concat_batches([w.batches[topic] for w in have])
        run = run_monitor(options.monitor(region), series, batch)
        eps = episodes(path, topic, series, run)
        rows.extend(eps)
        row = summarise(path, topic, series, run, len(eps), options.stale_timeout, status)
        source = next((w.sources[topic] for w in have if topic in w.sources), None)
        if source is not None:
            row = replace(row, profile=source.profile, beta_source=source.beta_source,
                          input_topics=source.input_topics)
        rows.append(row)
    return rows


def scan_log(region: Region, path: str | os.PathLike[str], options: ScanOptions = ScanOptions()
             ) -> list[Episode | LogSummaryRow]:
    """All rows of one log in one go (episodes of every topic, then its summary)."""
    return finish_log(region, [assess_window(region, str(path), options)], options)
