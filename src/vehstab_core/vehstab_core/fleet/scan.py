"""``vehstab scan``: every MCAP log under some paths through the batch monitor, on Dask.

One task per log (:func:`_log_task`); a log of our own with more states than
:attr:`~.scanlog.ScanOptions.window_states` comes back as a plan of time windows, each assessed by
its own task, joined by a final task that runs the monitor (:mod:`.scanlog`); a log of another stack
(:attr:`~.scanlog.ScanOptions.inputs`) is always one task. The region is loaded
on each worker by the plugin of :mod:`.cluster`. What a task returns is a list of rows; a task
that raises, or whose worker dies more often than Dask allows, becomes an error row for its log.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError, VehstabError
from ..region.table import load_region
from .cluster import Cluster, check_visible, plugin_name, region_plugin, worker_region
from .episodes import Episode, LogStatus, LogSummaryRow
from .logstates import log_extent
from .scanlog import ScanOptions, assess_window, error_row, finish_log

__all__ = ["ScanResult", "find_logs", "scan", "Progress"]

Progress = Callable[[int, int, str], None]
"""progress(logs done, logs in all, last log)"""


@dataclass(frozen=True)
class ScanResult:
    """What a scan found."""

    rows: list[Episode | LogSummaryRow]
    """Per log in input order: its episodes, then its summary (or its error row)."""
    logs: int
    seconds: float
    """Wall time of the scan (after the cluster was up) [s]."""
    tasks: int
    """Tasks submitted (logs plus windows and joins of split logs)."""

    @property
    def states(self) -> int:
        """States assessed."""
        return sum(r.states for r in self.rows if isinstance(r, LogSummaryRow))


def find_logs(paths: Sequence[str | os.PathLike[str]]) -> list[Path]:
    """Every ``*.mcap`` under the directories, and the files given, as absolute paths."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out.extend(sorted(q.resolve() for q in p.rglob("*.mcap") if q.is_file()))
        elif p.exists():
            out.append(p.resolve())
        else:
            raise ConfigError(f"{p}: no such file or directory")
    return list(dict.fromkeys(out))


@dataclass(frozen=True)
class _Split:
    """A log too large for one task: its windows [start_ns, end_ns)."""

    path: str
    windows: list[tuple[int, int]] = field(default_factory=list)


def _log_task(path: str, plugin: str, options: ScanOptions,
              before: Callable[[str], None] | None):
    if before is not None:
        before(path)  # a test's hook (e.g. a log whose content kills the worker)
    region = worker_region(plugin)
    if options.inputs is not None:  # another stack's log: read whole (the layer is stateful)
        return finish_log(region, [assess_window(region, path, options)], options)
    try:
        ext = log_extent(path)
    except VehstabError as exc:
        return [error_row(path, str(exc))]
    n = max(ext.states.values(), default=0)
    if ext.recovered or n <= options.window_states:
        return finish_log(region, [assess_window(region, path, options)], options)
    k = -(-n // options.window_states)
    step = (ext.end_ns + 1 - ext.start_ns) / k
    cuts = [ext.start_ns + round(i * step) for i in range(k)] + [ext.end_ns + 1]
    return _Split(path, list(zip(cuts[:-1], cuts[1:])))


def _window_task(path: str, plugin: str, start_ns: int, end_ns: int, options: ScanOptions):
    return assess_window(worker_region(plugin), path, options, start_ns, end_ns)


def _finish_task(plugin: str, options: ScanOptions, *windows):
    return finish_log(worker_region(plugin), list(windows), options)


def _failed(path: str, exc: BaseException) -> list[LogSummaryRow]:
    name = type(exc).__name__
    if name == "KilledWorker":
        return [error_row(path, f"{path}: the Dask worker died on this log each time it was "
                                f"tried (KilledWorker: {exc})")]
    return [error_row(path, f"{path}: task failed: {name}: {exc}")]


def scan(paths: Sequence[str | os.PathLike[str]], region_path: str | os.PathLike[str],
         cluster: Cluster, options: ScanOptions = ScanOptions(),
         progress: Progress | None = None, expected_hash: str | None = None,
         before_log: Callable[[str], None] | None = None) -> ScanResult:
    """Scan every log under ``paths`` against the region file at ``region_path`` on ``cluster``.

    ``before_log``: called on the worker with each log's path before it is read (tests).
    Raises :class:`ConfigError` for a missing path, an unreadable region or a worker that cannot
    see the files.
    """
    from distributed import as_completed  # reason: optional extra (fleet), loaded only to scan

    files = [str(p) for p in find_logs(paths)]
    region_file = str(Path(region_path).resolve())
    load_region(region_file, expected_hash)  # a clear error here rather than on every worker
    client = cluster.client
    check_visible(client, files + [region_file])
    plugin = plugin_name(region_file, expected_hash)
    client.register_plugin(region_plugin(region_file, expected_hash), name=plugin)
    t0 = time.perf_counter()
    futures = {client.submit(_log_task, f, plugin, options, before_log, pure=False): f
               for f in files}
    tasks = len(futures)
    rows: dict[str, list] = {}
    pending = as_completed(list(futures))
    for fut in pending:
        path = futures[fut]
        try:
            result = fut.result()
        except Exception as exc:  # the task's own failure or its worker's death: a row
            result = _failed(path, exc)
        if isinstance(result, _Split):
            parts = [client.submit(_window_task, path, plugin, a, b, options, pure=False)
                     for a, b in result.windows]
            done = client.submit(_finish_task, plugin, options, *parts, pure=False)
            futures[done] = path
            tasks += len(parts) + 1
            pending.add(done)
            continue
        rows[path] = result
        if progress is not None:
            progress(len(rows), len(files), path)
    ordered = [r for f in files for r in rows[f]]
    return ScanResult(ordered, len(files), time.perf_counter() - t0, tasks)
