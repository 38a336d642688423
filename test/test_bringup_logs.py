"""The README's main job leaves its logs: ``bringup`` records the run into ``out/*.mcap`` and
converts it into ``out/*.rrd``; ``bringup --rerun URL`` streams the views to a running viewer.

Both run the installed ``bringup`` as a subprocess in a temporary working directory. The MCAP is
read with ``rosbags`` (independent reader), the ``.rrd`` with the pinned rerun's own reader.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

from rosbags.highlevel import AnyReader  # noqa: E402

from vehstab_ros.bringup_logs import split_rerun_flag  # noqa: E402

from log_helpers import rrd_contents  # noqa: E402
from log_nodes import free_port_pair, ros_args, started, wait_for  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def stop_group(proc: subprocess.Popen) -> None:
    """End the ``rerun`` launcher and the viewer binary it started (their own process group):
    SIGTERM (the receiver finishes its file), SIGKILL for whatever is left after 30 s."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)  # anyone left in the group?
        except ProcessLookupError:
            break
        proc.poll()  # reap the launcher once it exits
        time.sleep(0.1)
    else:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def rrd_rows(path: Path) -> tuple[dict[str, int], set[str]]:
    # a file whose writer was stopped by a signal has no footer: rerun warns, reads it all
    rrd = rrd_contents(path, allow_no_footer=True)
    return rrd.rows, rrd.static


@pytest.mark.slow
def test_main_job_leaves_an_mcap_and_an_rrd_in_out(tmp_path):
    with started("bringup", [], tmp_path) as proc:
        assert proc.wait(timeout_s=300.0) == 0, proc.output
        output = proc.output
    out = tmp_path / "out"
    summary = json.loads((out / "summary.json").read_text())
    logs = summary["logs"]
    (mcap,) = [Path(p) for p in logs["mcap"]]
    (rrd,) = [Path(p) for p in logs["rrd"]]
    mcap, rrd = tmp_path / mcap, tmp_path / rrd
    assert mcap.parent == out and rrd == mcap.with_suffix(".rrd")
    assert f"bringup: wrote {logs['mcap'][0]}" in output and logs["errors"] == []
    # rosbags reads it with the right types and a status for every state
    with AnyReader([mcap]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types["/vehstab/state"] == "vehstab_msgs/msg/VehicleState"
        assert types["/vehstab/stability"] == "vehstab_msgs/msg/StabilityStatus"
        assert types["/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray"
        states, assessed, levels = [], set(), []
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/vehstab/state":
                states.append(msg.sequence)
            elif conn.topic == "/vehstab/stability":
                assessed.add(msg.source_sequence)
                levels.append(msg.level)
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert states == list(range(summary["record"]["states"]))  # every published state
    assert set(states) <= assessed
    assert 0 in levels and 3 in levels  # STABLE ... UNSTABLE
    # the .rrd loads back: a row per message, the region overlays drawn
    rows, static = rrd_rows(rrd)
    assert rows["/signals/sideslip_angle"] == rows["/phase_plane/state"] == counts["/vehstab/state"]
    assert rows["/stability/level"] == counts["/vehstab/stability"]
    assert rows["/phase_plane/equilibria"] > 0 and rows["/phase_plane/basin_edge"] > 0
    assert any(p.startswith("/region/plane/boundary/fold") for p in static)
    assert any(p.startswith("/region/plane/boundary/Hopf") for p in static)


def test_bringup_rerun_streams_to_a_running_viewer(tmp_path):
    """``--rerun URL``: the views reach a gRPC receiver (``rerun --port P --save FILE``, a viewer
    without a window), and the run still leaves its own files."""
    port = free_port_pair()[0]
    received = tmp_path / "received.rrd"
    log = open(tmp_path / "receiver.log", "w")  # noqa: SIM115 - closed below
    receiver = subprocess.Popen(
        [str(ROOT / ".venv/bin/rerun"), "--bind", "127.0.0.1", "--port", str(port), "--save",
         str(received)], stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        start_new_session=True)
    try:
        wait_for(lambda: "Listening for gRPC" in (tmp_path / "receiver.log").read_text(),
                 what="the rerun receiver")
        args = ["--rerun", f"rerun+http://127.0.0.1:{port}/proxy",
                *ros_args(real_time_factor=4.0, max_duration=3.0)]
        with started("bringup", args, tmp_path) as proc:
            assert proc.wait(timeout_s=300.0) == 0, proc.output
            assert "streaming the rerun views to rerun+http" in proc.output
    finally:
        stop_group(receiver)
        log.close()
    rows, static = rrd_rows(received)
    assert rows.get("/signals/yaw_rate", 0) > 10 and rows.get("/stability/level", 0) > 10
    assert any(p.startswith("/region/plane/boundary/") for p in static)
    assert sorted((tmp_path / "out").glob("*.rrd"))


def test_rerun_flag_parsing():
    url = "rerun+http://127.0.0.1:9876/proxy"
    assert split_rerun_flag(["bringup"]) == (["bringup"], None)
    assert split_rerun_flag(["bringup", "--rerun"]) == (["bringup"], url)
    assert split_rerun_flag(["bringup", "--rerun", "spawn"]) == (["bringup"], "spawn")
    assert split_rerun_flag(["b", "--rerun=rerun+http://h:1/proxy", "--ros-args", "-p", "x:=1"]) \
        == (["b", "--ros-args", "-p", "x:=1"], "rerun+http://h:1/proxy")
    assert split_rerun_flag(["b", "--rerun", "--ros-args"]) == (["b", "--ros-args"], url)
    # after --ros-args everything belongs to ROS
    assert split_rerun_flag(["b", "--ros-args", "--rerun"]) == (["b", "--ros-args", "--rerun"],
                                                                 None)
