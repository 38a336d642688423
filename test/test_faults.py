"""Faults, bad input and load (issue 7): the installed executables as subprocesses over real DDS.

* Malformed and extreme states published by the test to a running ``monitor``: NaN and +-inf in
  each of sideslip angle, yaw rate, steering angle and speed, V_x = 0 and negative, |delta| > pi,
  huge beta. Each gets one StabilityStatus (matched by ``source_sequence``) with level INVALID,
  the monitor stays alive, and the good state after each fault is assessed afresh (its level is
  what ``vehstab_core.region.assess.assess`` says for it).
* Truncated, random-bytes and wrong-profile files fed to the installed ``replay`` and to
  ``vehstab rerun``: a clean error each (nonzero exit, one line naming the file, no traceback),
  with a small hypothesis-driven part (random bytes, random truncation offsets; few examples,
  since each is a subprocess). The in-process property-based fuzzing of the MCAP reader and of
  ``vehstab rerun`` is not repeated here: it lives in
  ``src/vehstab_core/test/test_mcap_log.py`` and ``src/vehstab_core/test/test_rerun_view.py``
  (``test_cli_random_bytes_give_status_2`` and the following ones).
* Load (``slow``): simulator at 1 kHz, monitor and recorder for at least 60 s of wall time; the
  recording (read with ``rosbags``) has every state sequence number between the first and the
  last recorded and one status per state; the resident memory of each process grows by less than
  ``RSS_GROWTH_BOUND_KB`` between the end of a 10 s warm-up and the end of the run.

The kill -9 recorder test (worst-case loss after SIGKILL) is
``test/test_recorder.py::test_kill_9_leaves_a_recoverable_file``; it is not duplicated here.
Every wait is on a condition with a deadline; every process still running at the end of a test
is ended with SIGINT and its exit status 0 checked. Figures: docs/reliability.md.
"""
from __future__ import annotations

import json
import math
import os
import secrets
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytestmark = [pytest.mark.ros, pytest.mark.faults]

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from mcap.writer import Writer  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from vehstab_core.region.assess import Level, assess  # noqa: E402
from vehstab_core.model.params import load_preset  # noqa: E402
from vehstab_core.region.table import load_region  # noqa: E402
from vehstab_msgs.msg import StabilityStatus, VehicleState  # noqa: E402
from vehstab_ros.qos import control_loop_qos  # noqa: E402

from log_nodes import ProbeNode, executable, ros_args, started, wait_for  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
VEHSTAB_CLI = REPO / ".venv" / "bin" / "vehstab"
NAN, INF = math.nan, math.inf

# where the figures of one run go (printed too; run with -s to see them)
FIGURES = Path(os.environ.get("VEHSTAB_FAULT_FIGURES", tempfile.gettempdir())) / \
    "vehstab_fault_figures.json"


def _record_figures(key: str, value: object) -> None:
    data = json.loads(FIGURES.read_text()) if FIGURES.exists() else {}
    data[key] = value
    FIGURES.write_text(json.dumps(data, indent=2, sort_keys=True))
    print(f"{key}: {json.dumps(value)}")


class Probe(ProbeNode):
    """The test's node: publishers/subscriptions on topics of its own, and /diagnostics."""

    def __init__(self, context) -> None:
        super().__init__("test_faults", context)
        self.monitor: dict[str, str] = {}

    def watch_monitor(self, topic: str) -> None:
        """Keep the monitor's latest /diagnostics values (on its own topic)."""
        def on(msg: DiagnosticArray) -> None:
            for s in msg.status:
                if s.name.startswith("monitor"):
                    self.monitor = {kv.key: kv.value for kv in s.values}
        self.node.create_subscription(DiagnosticArray, topic, on, QoSProfile(depth=100))



@pytest.fixture
def probe(ros_context):
    with Probe(ros_context) as p:
        yield p


@pytest.fixture
def ns() -> str:
    return f"/f{secrets.token_hex(4)}"


def in_namespace(ns: str) -> list[str]:
    """A node's relative topics (vehstab/...) in ``ns``, its /diagnostics remapped into it."""
    return ["-r", f"__ns:={ns}", "-r", f"/diagnostics:={ns}/diagnostics"]


@pytest.fixture(scope="module")
def region_path(tmp_path_factory) -> Path:
    from region_fixtures import region_for

    return region_for("vehicle", tmp_path_factory.mktemp("region")).path


# ---------------------------------------------------------------------------------------------
# a. malformed and extreme states at a running monitor
# ---------------------------------------------------------------------------------------------

GOOD = {"sideslip_angle": -0.004, "yaw_rate": 0.05, "steering_angle": 0.01,
        "longitudinal_speed": 20.0}

FAULTS: list[tuple[str, dict[str, float]]] = [
    *[(f"{field}={value}", {field: value})
      for field in ("sideslip_angle", "yaw_rate", "steering_angle", "longitudinal_speed")
      for value in (NAN, INF, -INF)],
    ("longitudinal_speed=0", {"longitudinal_speed": 0.0}),
    ("longitudinal_speed=-3", {"longitudinal_speed": -3.0}),
    ("longitudinal_speed=-1e-9", {"longitudinal_speed": -1e-9}),
    ("steering_angle=3.5", {"steering_angle": 3.5}),
    ("steering_angle=-4", {"steering_angle": -4.0}),
    ("steering_angle=1e6", {"steering_angle": 1e6}),
    ("sideslip_angle=1e6", {"sideslip_angle": 1e6}),  # beta = atan(v_y/V_x) is in (-pi/2, pi/2)
    ("sideslip_angle=-1e6", {"sideslip_angle": -1e6}),
    ("sideslip_angle=pi/2", {"sideslip_angle": math.pi / 2}),
    ("all=nan", {k: NAN for k in GOOD}),
]
# A huge yaw rate is finite and not impossible by definition: it is rated UNSTABLE (outside the
# basin), not INVALID. Checked separately (test_huge_yaw_rate_...).
HUGE_BETA = [("yaw_rate=1e6", {"yaw_rate": 1e6}), ("yaw_rate=-1e6", {"yaw_rate": -1e6})]


def _state(seq: int, **fields: float) -> VehicleState:
    msg = VehicleState()
    stamp = 0.01 * seq
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp), int(round((stamp % 1) * 1e9))
    msg.sequence = seq
    values = {**GOOD, **fields}
    msg.sideslip_angle = values["sideslip_angle"]
    msg.yaw_rate = values["yaw_rate"]
    msg.steering_angle = values["steering_angle"]
    msg.longitudinal_speed = values["longitudinal_speed"]
    msg.friction_coefficient = 0.3
    return msg


def _feed_monitor(probe, ns, region_path, tmp_path, faults):
    """Start a monitor, feed it good, fault, good, fault, ..., good; return the first status per
    source_sequence, the fed messages, and the monitor's exit status after SIGINT."""
    statuses: list[StabilityStatus] = []
    probe.node.create_subscription(StabilityStatus, f"{ns}/vehstab/stability", statuses.append,
                                   control_loop_qos("reliable", 10000))
    pub = probe.node.create_publisher(VehicleState, f"{ns}/vehstab/state",
                                      control_loop_qos("reliable", 100))
    args = [*ros_args(region_file=str(region_path), hold_time=0.0),
            *in_namespace(ns)]
    fed: list[tuple[VehicleState, str | None]] = []  # (state, fault name or None = good)
    with started("monitor", args, tmp_path) as mon:
        wait_for(lambda: pub.get_subscription_count() >= 1, spin=probe.spin,
                 what="the monitor's state subscription")
        seq = 0
        plan = [(None, {})]
        for name, fields in faults:
            plan += [(name, fields), (None, {})]
        for name, fields in plan:
            msg = _state(seq, **fields)
            pub.publish(msg)
            fed.append((msg, name))
            wait_for(lambda s=seq: any(x.source_sequence == s for x in statuses), timeout_s=15.0,
                     spin=probe.spin, what=f"a status for state {seq} ({name or 'good'})")
            assert mon.alive(), mon.output
            seq += 1
        code = mon.stop(signal.SIGINT)
        output = mon.output
    assert code == 0, output
    assert "Traceback" not in output, output
    by_source: dict[int, StabilityStatus] = {}
    for s in statuses:
        if s.level != StabilityStatus.STALE:
            assert s.source_sequence not in by_source, f"two statuses for {s.source_sequence}"
            by_source[s.source_sequence] = s
    return by_source, fed


def _expected_good(region_path, msg) -> int:
    region = load_region(region_path, load_preset(REPO / "config/vehicle.yaml").hash)
    return int(assess(region, msg.steering_angle, msg.longitudinal_speed, msg.sideslip_angle,
                      msg.yaw_rate, 0.3).level)


def test_malformed_states_are_invalid_and_the_monitor_survives(probe, ns, region_path, tmp_path):
    by_source, fed = _feed_monitor(probe, ns, region_path, tmp_path, FAULTS)
    good_level = _expected_good(region_path, fed[0][0])
    assert good_level in (int(Level.STABLE), int(Level.LOW_MARGIN))
    for msg, name in fed:
        status = by_source[msg.sequence]
        if name is None:  # the good state after a fault: assessed afresh, its proper level
            assert status.level == good_level, (msg.sequence, status.reason)
        else:
            assert status.level == StabilityStatus.INVALID, (name, status.level, status.reason)
            assert status.reason, name
    assert sorted(by_source) == [m.sequence for m, _ in fed]
    _record_figures("malformed_states", {"faults": len(FAULTS), "states": len(fed),
                                         "invalid": sum(1 for _, n in fed if n)})


def test_huge_yaw_rate_is_unstable_and_survived(probe, ns, region_path, tmp_path):
    """A huge beta is INVALID (above: |beta| >= pi/2 is impossible for beta = atan(v_y/V_x)); a
    huge but finite yaw rate (1e6 rad/s) is rated UNSTABLE (outside the basin of the stable
    equilibrium) or INVALID; the monitor survives and assesses the next good state properly."""
    by_source, fed = _feed_monitor(probe, ns, region_path, tmp_path, HUGE_BETA)
    good_level = _expected_good(region_path, fed[0][0])
    for msg, name in fed:
        status = by_source[msg.sequence]
        if name is None:
            assert status.level == good_level, (msg.sequence, status.reason)
        else:
            assert status.level in (StabilityStatus.UNSTABLE, StabilityStatus.INVALID), \
                (name, status.level, status.reason)
    levels = {name: by_source[m.sequence].level for m, name in fed if name}
    _record_figures("huge_states", levels)


# ---------------------------------------------------------------------------------------------
# b. bad files at replay and at `vehstab rerun`
# ---------------------------------------------------------------------------------------------


def _run_file_tool(tool: str, path: Path, cwd: Path) -> tuple[int, str]:
    if tool == "replay":
        cmd = [str(executable("replay")), str(path)]
    else:
        cmd = [str(VEHSTAB_CLI), "rerun", str(path)]
    res = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         stdin=subprocess.DEVNULL, cwd=cwd, timeout=60)
    return res.returncode, res.stdout


def _assert_clean_error(tool: str, path: Path, code: int, out: str) -> None:
    prefix = "replay: error: " if tool == "replay" else "vehstab rerun: error: "
    assert code == 2, (code, out)  # nonzero; both tools use 2 for a bad input file
    assert "Traceback" not in out, out
    lines = out.strip().splitlines()
    assert len(lines) == 1, out
    assert lines[0].startswith(prefix) and str(path) in lines[0], out


def _profile_file(profile: str):
    def make(path: Path) -> None:
        with open(path, "wb") as f:
            w = Writer(f)
            w.start(profile=profile, library="test_faults")
            w.finish()
    return make


def _demo_log(path: Path) -> bytes:
    from log_helpers import write_demo_log
    from vehstab_core.logs.writer import WriterOptions

    write_demo_log(path, n=200, options=WriterOptions(chunk_size=2048))
    return path.read_bytes()


BAD_FILES = {
    "empty": lambda p: p.write_bytes(b""),
    "zeros": lambda p: p.write_bytes(b"\x00" * 100),
    "magic-then-garbage": lambda p: p.write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 50),
    "magic-only": lambda p: p.write_bytes(b"\x89MCAP0\r\n"),
    "profile-empty": _profile_file(""),
    "profile-ros1": _profile_file("ros1"),
    "profile-ROS2": _profile_file("ROS2"),
    "truncated-half": lambda p: p.write_bytes(_demo_log(p)[: len(_demo_log(p)) // 2]),
    "truncated-footer": lambda p: p.write_bytes(_demo_log(p)[:-10]),
    "truncated-header": lambda p: p.write_bytes(_demo_log(p)[:12]),
    "directory": lambda p: p.mkdir(),
}


@pytest.mark.parametrize("tool", ["replay", "rerun"])
@pytest.mark.parametrize("kind", sorted(BAD_FILES))
def test_bad_file_is_a_clean_error(tool, kind, tmp_path):
    path = tmp_path / "bad.mcap"
    BAD_FILES[kind](path)
    code, out = _run_file_tool(tool, path, tmp_path)
    _assert_clean_error(tool, path, code, out)
    assert not (tmp_path / "bad.rrd").exists()


_SUBPROCESS_FUZZ = settings(max_examples=5, deadline=None, derandomize=True,
                            suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.mark.parametrize("tool", ["replay", "rerun"])
@_SUBPROCESS_FUZZ
@given(data=st.binary(max_size=512), magic=st.booleans())
def test_random_bytes_are_a_clean_error(tool, data, magic):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "random.mcap"
        path.write_bytes((b"\x89MCAP0\r\n" + data) if magic else data)
        code, out = _run_file_tool(tool, path, Path(d))
        _assert_clean_error(tool, path, code, out)


@pytest.fixture(scope="module")
def demo_bytes(tmp_path_factory) -> bytes:
    return _demo_log(tmp_path_factory.mktemp("demo") / "demo.mcap")


@pytest.mark.parametrize("tool", ["replay", "rerun"])
@_SUBPROCESS_FUZZ
@given(fraction=st.floats(min_value=0.0, max_value=1.0, exclude_max=True))
def test_randomly_truncated_log_is_a_clean_error(tool, demo_bytes, fraction):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "cut.mcap"
        path.write_bytes(demo_bytes[: int(fraction * len(demo_bytes))])
        code, out = _run_file_tool(tool, path, Path(d))
        _assert_clean_error(tool, path, code, out)


# ---------------------------------------------------------------------------------------------
# c. load: simulator at 1 kHz + monitor + recorder for >= 60 s of wall time
# ---------------------------------------------------------------------------------------------

LOAD_WALL_S = 62.0
WARMUP_S = 10.0
RSS_GROWTH_BOUND_KB = 50 * 1024
# KEEP_LAST depth of the state and status streams: 1000 = 1 s at 1 kHz, the stall budget the
# default depth 100 gives at the default 100 Hz (docs/nodes.md, QoS).
DEPTH = 1000
# A steady turn at 20 m/s at 65 % of the critical angle (0.0306 rad on the default preset; STABLE):
# every state is assessed in full, basin check included, none is trivially INVALID or N/A.
STEER_RAD = 0.02


def _rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError(f"no VmRSS for {pid}")


@pytest.mark.load
@pytest.mark.slow
def test_1khz_for_a_minute_loses_nothing_and_memory_stays_bounded(probe, ns, region_path,
                                                                  tmp_path):
    state_topic, stability_topic = f"{ns}/vehstab/state", f"{ns}/vehstab/stability"
    out = tmp_path / "logs"
    rec_args = ros_args(output_dir=str(out), diagnostics_period_s=0.5,
                        topics=[state_topic, stability_topic])
    mon_args = [*ros_args(region_file=str(region_path), state_depth=DEPTH,
                          qos__depth=DEPTH), *in_namespace(ns)]
    sim_args = [*ros_args(
                        rate=1000.0, real_time_factor=1.0,
                        duration=LOAD_WALL_S, qos__depth=DEPTH,
                        manoeuvre__type="constant",
                        manoeuvre__steering_angle=STEER_RAD,
                        wait_for_subscribers=2, wait_timeout=60.0),
                "-r", f"__ns:={ns}"]  # its topics (vehstab/state, ...) in the test's namespace
    n_states = int(round(LOAD_WALL_S * 1000))
    probe.watch_monitor(f"{ns}/diagnostics")

    def received(topic: str) -> int:
        return int(probe.recorder.get(f"received {topic}", "-1"))

    with started("recorder", rec_args, tmp_path) as rec, \
            started("monitor", mon_args, tmp_path) as mon:
        # the simulator waits for the two state subscriptions; the monitor's first status needs
        # the recorder matched with the monitor's publisher too
        wait_for(lambda: int(probe.recorder.get(f"publishers {stability_topic}", "0")) >= 1,
                 timeout_s=90.0, spin=probe.spin, what="the recorder matched with the monitor")
        with started("simulator", sim_args, tmp_path) as sim:
            procs = {"simulator": sim, "monitor": mon, "recorder": rec}
            wait_for(lambda: received(state_topic) > 0, timeout_s=90.0, spin=probe.spin,
                     what="the first state at the recorder")
            t_first = time.monotonic()
            wait_for(lambda: time.monotonic() - t_first >= WARMUP_S, timeout_s=WARMUP_S + 5,
                     spin=probe.spin, what="the end of the warm-up")
            rss0 = {name: _rss_kb(p.popen.pid) for name, p in procs.items()}
            # the end: 1 s of simulated time before the simulator's last state
            wait_for(lambda: received(state_topic) >= n_states - 1000, timeout_s=LOAD_WALL_S + 60,
                     spin=probe.spin, what=f"{n_states - 1000} states at the recorder")
            rss1 = {name: _rss_kb(p.popen.pid) for name, p in procs.items()}
            wait_for(lambda: not sim.alive(), timeout_s=60.0, spin=probe.spin,
                     what="the simulator ending after its duration")
            assert sim.wait() == 0, sim.output
        wall_s = time.monotonic() - t_first
        # The monitor goes STALE once the states stop (one status more than states); by then it
        # answered every state it got. If the counts never get there, the file below says why.
        wait_for(lambda: "STALE: no vehicle state received for" in mon.output, timeout_s=30.0,
                 spin=probe.spin, what="the monitor noticing the end of the run")
        try:
            wait_for(lambda: received(stability_topic) > received(state_topic) >= n_states,
                     timeout_s=20.0, spin=probe.spin, what="every state and status at the recorder")
        except AssertionError as e:
            print(f"{e}; recorder: {probe.recorder}")
        recorder_counts = {k: v for k, v in probe.recorder.items() if k.startswith("received")}
        assert rec.stop(signal.SIGINT) == 0, rec.output
        assert mon.stop(signal.SIGINT) == 0, mon.output
    (path,) = sorted(out.glob("*.mcap"))
    states: list[int] = []
    status_sources: list[int] = []
    levels: dict[int, int] = {}
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages(
                connections=[c for c in reader.connections if c.topic == state_topic]):
            states.append(reader.deserialize(raw, conn.msgtype).sequence)
        for conn, _, raw in reader.messages(
                connections=[c for c in reader.connections if c.topic == stability_topic]):
            msg = reader.deserialize(raw, conn.msgtype)
            levels[msg.level] = levels.get(msg.level, 0) + 1
            if msg.level != StabilityStatus.STALE:
                status_sources.append(msg.source_sequence)
    missing = sorted(set(range(states[0], states[-1] + 1)) - set(states))
    growth = {name: rss1[name] - rss0[name] for name in rss0}
    figures = {
        "wall_s_first_state_to_simulator_exit": round(wall_s, 1),
        "states_recorded": len(states), "first_sequence": states[0], "last_sequence": states[-1],
        "missing_sequences": len(missing), "duplicate_states": len(states) - len(set(states)),
        "statuses_recorded": sum(levels.values()), "statuses_by_level": levels,
        "states_without_status": len(set(states) - set(status_sources)),
        "rss_after_warmup_kb": rss0, "rss_at_end_kb": rss1, "rss_growth_kb": growth,
        "rss_growth_bound_kb": RSS_GROWTH_BOUND_KB, "mcap_bytes": path.stat().st_size,
        "recorder_received": recorder_counts, "monitor_diagnostics": probe.monitor,
    }
    _record_figures("load_1khz", figures)
    assert wall_s >= 60.0, figures
    assert states[0] == 0 and states[-1] >= n_states - 1, figures
    assert not missing, (missing[:20], figures)
    assert len(states) == len(set(states)), figures
    assert sorted(status_sources) == sorted(states), figures  # one status per state
    for name, kb in growth.items():
        assert kb < RSS_GROWTH_BOUND_KB, (name, figures)
