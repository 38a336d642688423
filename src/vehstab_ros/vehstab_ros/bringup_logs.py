"""The bring-up's logs: the recorder's MCAP files converted to rerun recordings, and ``--rerun``.

``bringup`` runs a :class:`vehstab_ros.recorder.Recorder` (:func:`make_recorder`) with the
simulator and the monitor: on their topics (vehstab/command, vehstab/state, vehstab/stability and
/diagnostics, as the nodes resolve them), into the bring-up's output directory; the other ``recorder.*``
parameters apply as given. The simulator's clock starts once the recorder has subscribed the
states and the statuses, so the log holds the run from its first state. At the end, :func:`finish_logs` finishes the recorder's file(s) and
converts each into an ``.rrd`` beside it with the monitor's region as overlays (boundary curves at
the preset's friction, equilibria, basin edge), so the run leaves ``out/vehstab_<UTC>_0001.mcap``
and ``out/vehstab_<UTC>_0001.rrd``.

``bringup --rerun [URL|spawn]`` (:func:`split_rerun_flag`) also streams the same views live through
a :class:`vehstab_ros.rerun_bridge.RerunBridge` node: to a running viewer at URL (default
``rerun+http://127.0.0.1:9876/proxy``, the address of a viewer started with ``rerun``), or to a
viewer it spawns.
"""
from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rclpy.parameter import Parameter
from vehstab_core.errors import VehstabError

from vehstab_ros import topics

__all__ = ["split_rerun_flag", "make_recorder", "make_bridge", "finish_logs"]


def split_rerun_flag(argv: Sequence[str]) -> tuple[list[str], str | None]:
    """Remove ``--rerun [URL|spawn]`` / ``--rerun=URL`` from ``argv`` (before ``--ros-args``).

    Returns (the other arguments, the target: a URL, ``"spawn"``, or None without the flag).
    """
    from vehstab_core.viz.rerun_live import DEFAULT_VIEWER_URL

    out: list[str] = []
    target: str | None = None
    args = list(argv)
    i = 0
    ros = False
    while i < len(args):
        a = args[i]
        if a == "--ros-args":
            ros = True
        if not ros and a == "--rerun":
            nxt = args[i + 1] if i + 1 < len(args) else ""
            if nxt and not nxt.startswith("-"):
                target, i = nxt, i + 2
            else:
                target, i = DEFAULT_VIEWER_URL, i + 1
            continue
        if not ros and a.startswith("--rerun="):
            target = a.split("=", 1)[1] or DEFAULT_VIEWER_URL
            i += 1
            continue
        out.append(a)
        i += 1
    return out, target


def make_recorder(context: Any, simulator: Any, monitor: Any, output_dir: str | Path,
                  state_topic: str | None = None, extra_topics: Sequence[str] = (),
                  **node_options: Any):
    """The bring-up's :class:`Recorder`: the simulator's and the monitor's topics into
    ``output_dir`` (these two parameters are set here; the other ``recorder.*`` ones as given).

    ``state_topic``: the VehicleState topic (default the simulator's); ``extra_topics`` are
    recorded too (the car topics of the stack scenario)."""
    from vehstab_ros.recorder import Recorder

    names = [simulator.resolve_topic_name(topics.COMMAND),
             state_topic or simulator.resolve_topic_name(topics.STATE),
             monitor.stability_topic, monitor.resolve_topic_name(topics.DIAGNOSTICS),
             *extra_topics]  # fully qualified: the recorder node resolves nothing further
    overrides = [Parameter("topics", value=list(dict.fromkeys(names))),
                 Parameter("output_dir", value=str(output_dir))]
    return Recorder(context=context, parameter_overrides=overrides, **node_options)


def make_bridge(context: Any, target: str, region_file: str | Path | None, **node_options: Any):
    """A :class:`RerunBridge` streaming to ``target`` (URL or ``"spawn"``) with the region's
    overlays. Raises VehstabError (viewer unreachable) or SettingsError."""
    from vehstab_ros.rerun_bridge import RerunBridge

    overrides = [Parameter("spawn", value=True) if target == "spawn"
                 else Parameter("connect", value=str(target))]
    if region_file:
        overrides.append(Parameter("region_file", value=str(region_file)))
    return RerunBridge(context=context, parameter_overrides=overrides, **node_options)


def finish_logs(recorder: Any, region: Any, say=print) -> dict[str, Any]:
    """Finish the recorder's file(s) and convert each to an ``.rrd`` beside it.

    Parameters
    ----------
    recorder
        The bring-up's :class:`vehstab_ros.recorder.Recorder`.
    region
        The monitor's loaded :class:`vehstab_core.region.table.Region` (its overlays), or None.
    say
        Where the lines ``wrote <file>`` go.

    Returns
    -------
    dict
        ``{"mcap": [...], "rrd": [...], "messages": {topic: n}, "errors": [...]}`` for
        ``summary.json``. A failed conversion is reported there and on stderr; it does not fail
        the run.
    """
    from vehstab_core.viz.overlay import RegionFileOverlay
    from vehstab_core.viz.rerun_view import log_to_rerun

    summary = recorder.close()
    result: dict[str, Any] = {"mcap": [], "rrd": [], "messages": dict(summary.messages),
                              "not_recorded": summary.dropped, "errors": list(summary.errors)}
    overlay = RegionFileOverlay(region) if region is not None else None
    for path in summary.paths:
        if not Path(path).is_file():
            continue
        result["mcap"].append(str(path))
        say(f"bringup: wrote {path}")
        rrd = Path(path).with_suffix(".rrd")
        try:
            log_to_rerun(path, save=rrd, overlays=overlay)
        except VehstabError as exc:
            result["errors"].append(str(exc))
            print(f"bringup: cannot convert {path} to rerun: {exc}", file=sys.stderr)
            continue
        result["rrd"].append(str(rrd))
        say(f"bringup: wrote {rrd} (open it with: rerun {rrd})")
    return result
