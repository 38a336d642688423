"""Replay planning and recorder decisions without ROS: topic choice, timing, remapping, QoS."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from mcap.writer import Writer

from log_helpers import (
    COMMAND,
    STATE,
    STATUS,
    definitions,
    state_cdr,
    write_demo_log,
)
from vehstab_core.errors import ConfigError
from vehstab_core.logs.errors import (
    LogFormatError,
    LogNotFoundError,
    LogProfileError,
    LogSchemaError,
    LogTruncatedError,
)
from vehstab_core.logs.replay import ReplayOptions, parse_remap, plan_replay
from vehstab_core.logs.writer import McapFileWriter, QosProfile
from vehstab_core.logs.recording import has_header_first, subscription_qos

T0 = 1_700_000_000 * 10**9
BEST_EFFORT = QosProfile(reliability="best_effort", depth=5)


@pytest.fixture
def demo(tmp_path: Path):
    return write_demo_log(tmp_path / "run.mcap", n=200, qos=[BEST_EFFORT])  # 2 s at 100 Hz


def test_default_replays_only_the_inputs_with_recorded_timing(demo) -> None:
    with plan_replay(demo.path) as plan:
        assert set(plan.topics) == {"/vehstab/command", "/vehstab/state"}
        assert {t.type_name for t in plan.topics.values()} == {COMMAND, STATE}
        assert all(t.qos.reliability == "best_effort" for t in plan.topics.values())
        items = list(plan.schedule())
    assert len(items) == 400
    offsets = [i.offset_ns for i in items]
    assert offsets == sorted(offsets) and offsets[0] == 0
    logs = [i.log_time_ns for i in items]
    assert [o for o in offsets] == [t - logs[0] for t in logs]  # rate 1: the recorded spacing
    assert items[-1].offset_ns == pytest.approx(1.99e9 + 1000, abs=2)


def test_rate_offsets_and_remapping(demo) -> None:
    opts = ReplayOptions(rate=2.0, start_offset_s=0.5, end_offset_s=1.0,
                         remap={"/vehstab/state": "/replayed/state"})
    with plan_replay(demo.path, opts) as plan:
        assert plan.topics["/vehstab/state"].published == "/replayed/state"
        assert plan.topics["/vehstab/command"].published == "/vehstab/command"
        items = list(plan.schedule())
    logs = [i.log_time_ns for i in items]
    assert min(logs) >= T0 + 500_000_000 and max(logs) < T0 + 1_000_000_000
    assert len(items) == 2 * 50  # 0.5 s of both inputs at 100 Hz
    assert items[-1].offset_ns == pytest.approx((logs[-1] - plan.start_ns) / 2, abs=1)


def test_all_topics_and_named_topics(demo) -> None:
    with plan_replay(demo.path, ReplayOptions(all_topics=True)) as plan:
        assert set(plan.topics) == {"/vehstab/command", "/vehstab/state", "/vehstab/stability",
                                    "/diagnostics"}
        assert sum(1 for _ in plan.schedule()) == 3 * 200 + demo.diagnostics
    with plan_replay(demo.path, ReplayOptions(topics=("/vehstab/stability",))) as plan:
        items = list(plan.schedule())
        assert {i.topic.type_name for i in items} == {STATUS} and len(items) == 200


def test_loop_repeats_with_growing_offsets(demo) -> None:
    opts = ReplayOptions(loop=True, topics=("/vehstab/state",), end_offset_s=0.1)
    with plan_replay(demo.path, opts) as plan:
        gen = plan.schedule()
        items = [next(gen) for _ in range(35)]
    assert [i.loop for i in items] == [0] * 10 + [1] * 10 + [2] * 10 + [3] * 5
    offsets = [i.offset_ns for i in items]
    assert all(b > a for a, b in zip(offsets, offsets[1:]))
    # one mean interval, plus the 1 us the first state comes after the start (every pass keeps it)
    assert offsets[10] - offsets[9] == pytest.approx(10_001_000, abs=2)


def test_loop_over_an_empty_interval_is_an_error_not_a_hang(demo) -> None:
    opts = ReplayOptions(loop=True, start_offset_s=100.0)
    with plan_replay(demo.path, opts) as plan, pytest.raises(LogFormatError, match="nothing"):
        next(plan.schedule())


@pytest.mark.parametrize("kwargs", [
    {"rate": 0.0}, {"rate": -1.0}, {"rate": math.inf}, {"rate": math.nan},
    {"start_offset_s": -1.0}, {"start_offset_s": 1.0, "end_offset_s": 0.5},
    {"remap": {"state": "/x"}}, {"remap": {"/a": "b c"}},
])
def test_bad_options_are_config_errors(kwargs) -> None:
    with pytest.raises(ConfigError):
        ReplayOptions(**kwargs)


def test_remap_syntax() -> None:
    assert parse_remap(["/a=/b", "/c=/d"]) == {"/a": "/b", "/c": "/d"}
    for bad in ("/a", "=/b", "/a="):
        with pytest.raises(ConfigError, match="FROM=TO"):
            parse_remap([bad])


def test_bad_topic_choices_name_the_file(demo) -> None:
    with pytest.raises(LogSchemaError, match=f"{demo.path}.*no topic /nope.*has: /diagnostics"):
        plan_replay(demo.path, ReplayOptions(topics=("/nope",)))
    with pytest.raises(LogSchemaError, match="not replayed"):
        plan_replay(demo.path, ReplayOptions(remap={"/vehstab/stability": "/x"}))
    with pytest.raises(ConfigError, match="two topics to one name"):
        plan_replay(demo.path, ReplayOptions(remap={"/vehstab/state": "/vehstab/command"}))


def test_log_without_inputs_says_what_it_has(tmp_path: Path) -> None:
    path = tmp_path / "status.mcap"
    with McapFileWriter(open(path, "wb"), definitions()) as w:
        w.write("/diag", "diagnostic_msgs/msg/DiagnosticArray",
                __import__("log_helpers").diagnostics_cdr(T0, "x"), T0)
    with pytest.raises(LogSchemaError, match="no VehicleCommand or VehicleState.*DiagnosticArray"):
        plan_replay(path)


def test_foreign_ros2_file_with_other_names_replays_by_type(tmp_path: Path) -> None:
    """A plain mcap Writer (no QoS metadata, another topic name) is replayed by its types."""
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="someone else")
        sid = w.register_schema(STATE, "ros2msg", definitions().schema_data(STATE))
        cid = w.register_channel("/car/state", "cdr", sid)
        for i in range(5):
            w.add_message(cid, T0 + i * 10**7, state_cdr(i, T0, 0, 0, 0, 20), T0 + i * 10**7)
        w.finish()
    with plan_replay(path) as plan:
        assert list(plan.topics) == ["/car/state"]
        assert plan.topics["/car/state"].qos == QosProfile()  # default: reliable, volatile
        assert len(list(plan.schedule())) == 5


def test_bad_files(tmp_path: Path, demo) -> None:
    with pytest.raises(LogNotFoundError, match="no such log file"):
        plan_replay(tmp_path / "missing.mcap")
    (tmp_path / "text.mcap").write_text("hello")
    with pytest.raises(LogFormatError, match="not an MCAP file"):
        plan_replay(tmp_path / "text.mcap")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(demo.path.read_bytes()[:-100])
    with pytest.raises(LogTruncatedError, match="vehstab log recover"):
        plan_replay(cut)
    other = tmp_path / "ros1.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start(profile="ros1", library="x")
        w.finish()
    with pytest.raises(LogProfileError, match="ros1"):
        plan_replay(other)


# -- recorder decisions ------------------------------------------------------------------------
def test_subscription_qos_matches_every_publisher() -> None:
    reliable = QosProfile(reliability="reliable")
    latched = QosProfile(reliability="reliable", durability="transient_local")
    assert subscription_qos([], 1000) == QosProfile(depth=1000)
    assert subscription_qos([reliable], 50).reliability == "reliable"
    assert subscription_qos([reliable, BEST_EFFORT], 50).reliability == "best_effort"
    assert subscription_qos([latched], 50).durability == "transient_local"
    assert subscription_qos([latched, reliable], 50).durability == "volatile"
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ConfigError):
            subscription_qos([], bad)  # type: ignore[arg-type]


def test_header_first_types() -> None:
    d = definitions()
    assert has_header_first(d, STATE) and has_header_first(d, STATUS)  # STATUS: constants first
    assert has_header_first(d, "diagnostic_msgs/msg/DiagnosticArray")
    assert not has_header_first(d, "diagnostic_msgs/msg/KeyValue")
    assert not has_header_first(d, "nope/msg/Missing")


# -- old layouts (fields appended since the recording) ------------------------------------------
_OLD = "std_msgs/Header header\nfloat64 a\nuint8 K=1\nuint8 k\n"
_HEADER = ("\n" + "=" * 80 + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring "
           "frame_id\n" + "=" * 80 + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n")


def test_layout_upgrade_appends_unknown_fields_and_refuses_other_changes() -> None:
    from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

    from vehstab_core.logs.upgrade import layout_upgrade

    name = "pkg/msg/T"
    old, new = _OLD + _HEADER, _OLD + "# appended\nfloat64 b\nuint8 c\n" + _HEADER
    assert layout_upgrade(name, old, old.replace("float64 a", "float64 a  # comment")) is None
    data = serialize_dynamic(name, old)[name]({"header": {"stamp": {"sec": 3, "nanosec": 4},
                                                          "frame_id": "f"}, "a": 0.5, "k": 7})
    back = generate_dynamic(name, new)[name](layout_upgrade(name, old, new)(bytes(data)))
    assert (back.header.stamp.sec, back.header.frame_id, back.a, back.k, back.c) == (
        3, "f", 0.5, 7, 0)
    assert math.isnan(back.b)
    reordered = _OLD.replace("float64 a\nuint8 K=1\nuint8 k", "uint8 k\nfloat64 a") + _HEADER
    with pytest.raises(LogSchemaError, match="field 1: recorded .*'a'.*current .*'k'"):
        layout_upgrade(name, old, reordered)
    with pytest.raises(LogSchemaError, match="not the current one with fields appended"):
        layout_upgrade(name, old, old.replace("float64 a", "float32 a"))
