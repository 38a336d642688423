"""Running a scan on Dask (``dask.distributed``): the client, the region plugin, the tasks.

* :func:`connect`: a :class:`distributed.LocalCluster` of one single-threaded worker process per
  core by default (the assessment is numpy and Python: one thread per process avoids the GIL), or
  a client of an existing scheduler (``tcp://HOST:PORT``).
* The region is loaded once per worker by a worker plugin (:func:`region_plugin`): its ``setup``
  runs on every worker that joins, including one restarted after a crash, and loads the region
  file *from the worker's file system* (the path, never the region, travels); tasks find it with
  :func:`worker_region`.
* :func:`check_visible` runs on every worker connected at the start (at least one: a scheduler
  without workers is an error after 60 s) and fails with a clear error if a log or the region
  file is not at the same path there: a scan on a cluster needs a shared file system. A worker
  that joins later is not checked; a log it cannot open becomes an error row.
* A task that kills its worker is retried by Dask on another one, up to
  ``distributed.scheduler.allowed-failures`` times; then its future raises ``KilledWorker`` and
  the log becomes an error row (the scan goes on).

dask and distributed are an optional extra (``pip install vehstab_core[fleet]``): they are
imported inside the functions that need them.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..region.batch import warm_up
from ..region.table import Region, load_region

__all__ = ["PLUGIN_NAME", "plugin_name", "region_plugin", "worker_region", "connect",
           "check_visible", "Cluster"]

PLUGIN_NAME = "vehstab-region"


def plugin_name(path: str, expected_hash: str | None = None) -> str:
    """The plugin's name for one region file: registering it again on the same cluster (another
    scan of the same region) is then a no-op instead of a reload on every worker."""
    digest = hashlib.sha1(f"{path}\0{expected_hash}".encode()).hexdigest()[:12]
    return f"{PLUGIN_NAME}-{digest}"


def region_plugin(path: str, expected_hash: str | None = None, preload: bool = True) -> Any:
    """A :class:`distributed.WorkerPlugin` that loads the region at ``path`` on each worker."""
    from distributed import WorkerPlugin  # reason: optional extra (fleet), loaded only to scan

    class RegionPlugin(WorkerPlugin):
        name = plugin_name(path, expected_hash)
        idempotent = True

        def __init__(self) -> None:
            self.path, self.expected_hash, self.preload = path, expected_hash, preload
            self.region: Region | None = None
            self.loads = 0

        def setup(self, worker: Any) -> None:
            self.region = load_region(self.path, self.expected_hash)
            if self.preload:
                warm_up(self.region)
            self.loads += 1

        def __getstate__(self) -> dict:  # the region is never shipped, only its path
            return {"path": self.path, "expected_hash": self.expected_hash,
                    "preload": self.preload, "region": None, "loads": 0}

    return RegionPlugin()


def worker_region(name: str) -> Region:
    """The region loaded on this worker by the plugin called ``name``."""
    from distributed import get_worker  # reason: optional extra (fleet), runs on a worker

    plugin = get_worker().plugins[name]
    if plugin.region is None:
        raise RuntimeError("the region plugin has not loaded its region on this worker")
    return plugin.region


def _missing(paths: Sequence[str]) -> list[str]:
    return [p for p in paths if not os.path.exists(p)]


@dataclass
class Cluster:
    """A connected client, and the local cluster if we started one (closed with the client)."""

    client: Any
    local: Any | None = None

    def close(self) -> None:
        """Close the client and a local cluster."""
        self.client.close()
        if self.local is not None:
            self.local.close()

    def __enter__(self) -> Cluster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def connect(scheduler: str | None = None, workers: int | None = None) -> Cluster:
    """A client of ``scheduler`` (``tcp://HOST:PORT``), or of a new local cluster of ``workers``
    single-threaded processes (default: one per core). :class:`ConfigError` if it cannot."""
    try:
        from distributed import Client, LocalCluster  # reason: optional extra (fleet)
    except ImportError:
        raise ConfigError("scanning needs dask.distributed: pip install "
                          "'vehstab_core[fleet]'") from None
    if scheduler:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        try:  # the visibility check needs workers to ask
            client.wait_for_workers(1, timeout=60)
        except TimeoutError:
            client.close()
            raise ConfigError(f"the Dask scheduler at {scheduler} has no worker (waited 60 s)"
                              ) from None
        return Cluster(client)
    n = workers or os.cpu_count() or 1
    # Loopback only: a scan on this machine opens no port on its network interfaces. The
    # scheduler serves its HTTP routes (health, metrics) even without a dashboard, by default on
    # port 8787: a second local scan at the same time (two test runs) then gets "Port 8787 is
    # already in use" (an error under -W error). Any free loopback port instead.
    local = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                         dashboard_address=None,
                         scheduler_kwargs={"dashboard": False,
                                           "dashboard_address": "127.0.0.1:0"})
    return Cluster(Client(local), local)


def check_visible(client: Any, paths: Sequence[str]) -> None:
    """:class:`ConfigError` naming what a worker cannot see at the same path."""
    found = client.run(_missing, list(paths))
    bad = {w: m for w, m in found.items() if m}
    if bad:
        worker, missing = next(iter(bad.items()))
        more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
        raise ConfigError(
            f"{len(bad)} of {len(found)} Dask workers cannot see the input, e.g. {worker} "
            f"lacks {', '.join(missing[:3])}{more}: a scan on a cluster needs the logs and the "
            "region file at the same absolute paths on every worker (a shared file system)")
