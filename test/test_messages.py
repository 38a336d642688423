"""The generated vehstab_msgs classes: fields, constants and CDR round trips."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

from ament_index_python.packages import get_package_share_directory  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from vehstab_msgs.msg import StabilityStatus, VehicleCommand, VehicleState  # noqa: E402

# Field lists as the workspace issue specifies them (in order, after the header).
EXPECTED_FIELDS = {
    VehicleState: [
        "header", "sequence", "sideslip_angle", "yaw_rate", "steering_angle",
        "longitudinal_speed", "longitudinal_acceleration", "friction_coefficient",
        "sideslip_angle_stddev",
    ],
    VehicleCommand: ["header", "steering_angle", "longitudinal_speed"],
    StabilityStatus: [
        "header", "sequence", "source_stamp", "source_sequence", "level", "reason",
        "boundary_type_left", "boundary_type_right", "boundary_type_lower", "boundary_type_upper",
        "critical_steering_angle_left", "critical_steering_angle_right", "steering_margin",
        "critical_speed_lower", "critical_speed_upper", "speed_margin", "in_basin",
        "basin_distance", "basin_depth", "in_subcritical_region", "equilibrium_sideslip_angle",
        "equilibrium_yaw_rate", "eigenvalues_real", "eigenvalues_imag", "front_utilisation",
        "rear_utilisation",
        # appended (issues 11 and 14): never reorder or retype the fields above
        "time_to_loss_of_control", "lateral_acceleration_margin", "limit_kind", "saturating_axle",
    ],
}
LEVELS = ["STABLE", "LOW_MARGIN", "SUBCRITICAL", "UNSTABLE", "INVALID", "STALE", "NOT_APPLICABLE"]
BOUNDARIES = ["BOUNDARY_NONE", "BOUNDARY_SADDLE_NODE", "BOUNDARY_HOPF"]
LIMITS = ["LIMIT_NONE", "LIMIT_SPIN", "LIMIT_PLOUGH"]
AXLES = ["AXLE_NONE", "AXLE_FRONT", "AXLE_REAR"]
OLD_LOG = Path(__file__).resolve().parent / "fixtures" / "pre_append_v1.mcap"
"""Recorded before the append (test/fixtures/README.md)."""


def _value_for(field_type: str, index: int):
    """A value of ``field_type`` (rosidl type string) that differs from the default."""
    if field_type == "std_msgs/Header":
        return Header(stamp=Time(sec=1_700_000_000 + index, nanosec=123_456_789),
                      frame_id=f"base_link_{index}")
    if field_type == "builtin_interfaces/Time":
        return Time(sec=1_600_000_000 + index, nanosec=987_654_321)
    if field_type == "double":
        return 0.125 * (index + 1) * (-1) ** index
    if field_type == "double[2]":
        return [-0.5 - index, 1.25 + index]
    if field_type == "uint64":
        return 2**63 + index  # beyond int64: the full unsigned range survives
    if field_type == "uint8":
        return 1 + index % 200
    if field_type == "boolean":
        return True
    if field_type == "string":
        return f"reason {index}: margin below threshold"
    raise AssertionError(f"no test value for field type {field_type!r}: extend _value_for")


def _filled(cls):
    msg = cls()
    for index, (name, field_type) in enumerate(cls.get_fields_and_field_types().items()):
        setattr(msg, name, _value_for(field_type, index))
    return msg


@pytest.mark.parametrize("cls", list(EXPECTED_FIELDS), ids=lambda c: c.__name__)
def test_fields_are_the_specified_ones(cls):
    assert list(cls.get_fields_and_field_types()) == EXPECTED_FIELDS[cls]


def _plain(value):
    """Fixed-size arrays arrive as numpy arrays: compare them as lists."""
    return value.tolist() if hasattr(value, "tolist") else value


@pytest.mark.parametrize("cls", list(EXPECTED_FIELDS), ids=lambda c: c.__name__)
def test_every_field_round_trips_through_cdr(cls):
    msg = _filled(cls)
    default = cls()
    fields = list(cls.get_fields_and_field_types())
    unchanged = [n for n in fields if _plain(getattr(msg, n)) == _plain(getattr(default, n))]
    assert unchanged == [], "test values must differ from the defaults"
    data = serialize_message(msg)
    assert isinstance(data, bytes) and len(data) > 0
    back = deserialize_message(data, cls)
    differing = [n for n in fields if _plain(getattr(back, n)) != _plain(getattr(msg, n))]
    assert differing == []
    assert back == msg


def test_documented_special_values_survive_serialisation():
    """NaN (unknown friction, no equilibrium) and +-inf (no boundary within the table)."""
    state = VehicleState(friction_coefficient=math.nan)
    assert math.isnan(deserialize_message(serialize_message(state), VehicleState)
                      .friction_coefficient)
    status = StabilityStatus(
        boundary_type_left=StabilityStatus.BOUNDARY_NONE,
        critical_steering_angle_left=math.inf, critical_steering_angle_right=-math.inf,
        critical_speed_lower=-math.inf, critical_speed_upper=math.inf,
        equilibrium_sideslip_angle=math.nan)
    back = deserialize_message(serialize_message(status), StabilityStatus)
    assert back.critical_steering_angle_left == math.inf
    assert back.critical_steering_angle_right == -math.inf
    assert back.critical_speed_lower == -math.inf and back.critical_speed_upper == math.inf
    assert math.isnan(back.equilibrium_sideslip_angle)


def test_level_constants_exist_and_are_distinct():
    values = [getattr(StabilityStatus, name) for name in LEVELS]
    assert len(set(values)) == len(LEVELS)
    assert all(isinstance(v, int) and 0 <= v <= 255 for v in values)


def test_boundary_constants_exist_and_are_distinct():
    values = [getattr(StabilityStatus, name) for name in BOUNDARIES]
    assert len(set(values)) == len(BOUNDARIES)
    assert StabilityStatus.BOUNDARY_NONE == StabilityStatus().boundary_type_left  # default = NONE


@pytest.mark.parametrize("names", [LIMITS, AXLES], ids=["limit_kind", "saturating_axle"])
def test_appended_constants_are_0_1_2_and_none_is_the_default(names):
    assert [getattr(StabilityStatus, n) for n in names] == [0, 1, 2]
    field = "limit_kind" if names is LIMITS else "saturating_axle"
    assert getattr(StabilityStatus(), field) == getattr(StabilityStatus, names[0])


def test_a_log_recorded_before_the_append_replays_in_the_current_layout():
    """The replay path re-encodes the old statuses: every one deserialises as the installed
    StabilityStatus with its recorded fields and the appended ones unknown (NaN / NONE)."""
    from vehstab_core.logs.reader import open_log
    from vehstab_core.logs.replay import ReplayOptions, plan_replay
    from vehstab_core.logs.ros2msg import default_definition_source

    with open_log(OLD_LOG) as log:
        recorded = [m.message for m in log.decoded_messages(["/vehstab/stability"])]
        assert not hasattr(recorded[0], "time_to_loss_of_control")  # really the old layout
    options = ReplayOptions(all_topics=True, rate=1000.0)
    with plan_replay(OLD_LOG, options, default_definition_source()) as plan:
        assert plan.topics["/vehstab/stability"].upgrade is not None
        assert plan.topics["/vehstab/state"].upgrade is None  # unchanged: bytes as recorded
        statuses = [deserialize_message(m.data, StabilityStatus) for m in plan.schedule()
                    if m.topic.recorded == "/vehstab/stability"]
    assert len(statuses) == len(recorded) == 288
    for old, new in zip(recorded, statuses):
        assert (new.level, new.reason, new.sequence, new.source_sequence) == \
            (old.level, old.reason, old.sequence, old.source_sequence)
        assert new.steering_margin == old.steering_margin or math.isnan(old.steering_margin)
        assert math.isnan(new.time_to_loss_of_control)
        assert math.isnan(new.lateral_acceleration_margin)
        assert (new.limit_kind, new.saturating_axle) == (StabilityStatus.LIMIT_NONE,
                                                         StabilityStatus.AXLE_NONE)
    levels = [s.level for s in statuses]
    assert [lv for i, lv in enumerate(levels) if i == 0 or levels[i - 1] != lv] == [
        StabilityStatus.STABLE, StabilityStatus.LOW_MARGIN, StabilityStatus.UNSTABLE,
        StabilityStatus.STALE]


def test_a_log_recorded_before_the_append_converts(tmp_path, capsys):
    """`vehstab log check` decodes it (with its own schema) and `vehstab rerun --save` converts it."""
    from vehstab_core.cli.app import main

    assert main(["log", "check", str(OLD_LOG)]) == 0
    out = tmp_path / "old.rrd"
    assert main(["rerun", str(OLD_LOG), "--save", str(out)]) == 0, capsys.readouterr().err
    assert out.stat().st_size > 0


def test_message_definitions_are_installed():
    """The recorder reads the .msg text from share/vehstab_msgs/msg/ (MCAP ros2msg schemas)."""
    share = Path(get_package_share_directory("vehstab_msgs"))
    for name in ("VehicleState", "VehicleCommand", "StabilityStatus"):
        text = (share / "msg" / f"{name}.msg").read_text()
        assert "std_msgs/Header header" in text
