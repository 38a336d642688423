"""The nodes' pieces in process: parameters and presets, QoS, message conversions, the scenario
record, the launch file. (The nodes over DDS as installed executables: test/test_nodes.py.)"""
from __future__ import annotations

import ast
import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from vehstab_core.model.axle import Axle
from vehstab_core.region.assess import Assessment, Level
from vehstab_core.region.grip import LimitKind
from vehstab_core.sim.simulation import Sample
from vehstab_ros import paths
from vehstab_ros.bringup import BRINGUP_SPECS, NODES, ScenarioRecord
from vehstab_ros.estimator import ESTIMATOR_SPECS
from vehstab_ros.messages import (LEVEL_NAMES, command_from_msg, seconds_to_stamp,
                                  stamp_to_seconds, state_from_msg, state_to_msg, status_to_msg)
from vehstab_ros.monitor import DIAGNOSTIC_LEVELS, MONITOR_SPECS
from vehstab_ros.qos import control_loop_qos, reliability_policy
from vehstab_ros.settings import (MODEL_SPECS, ParamSpec, SettingsError, declare, flatten,
                                  preset_defaults, ros_name, unflatten)
from vehstab_ros.simulator import SIMULATOR_SPECS
from vehstab_msgs.msg import StabilityStatus, VehicleCommand

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[3]
PRESETS = ["vehicle", "paper_as_printed", "bmw_320i"]  # every file in config/
ALL_SPECS = SIMULATOR_SPECS + MONITOR_SPECS + ESTIMATOR_SPECS + BRINGUP_SPECS
SECTIONS = ("simulator", "monitor", "estimator", "bringup")


@pytest.fixture
def node():
    context = rclpy.context.Context()
    rclpy.init(context=context)
    made = []

    def make(overrides=()):
        n = Node(f"parts_{len(made)}", context=context, parameter_overrides=list(overrides))
        made.append(n)
        return n

    yield make
    for n in made:
        n.destroy_node()
    rclpy.try_shutdown(context=context)


# ---- presets and parameters ---------------------------------------------------------------------


@pytest.mark.parametrize("preset", PRESETS)
def test_preset_node_sections_are_exactly_the_declared_parameters(preset):
    values = preset_defaults(REPO / "config" / f"{preset}.yaml")
    node_keys = {k for k in values if k.split(".")[0] in SECTIONS}
    assert node_keys == {s.name for s in ALL_SPECS}
    assert values["preset"] == preset
    assert {k for k in values if k.startswith("model.")} == {s.name for s in MODEL_SPECS}
    for spec in ALL_SPECS:  # the file's value is in the spec's type and range
        v = values[spec.name]
        assert type(v) is type(spec.default) or (isinstance(spec.default, float)
                                                  and isinstance(v, int)), spec.name
        if spec.range is not None:
            assert spec.range[0] <= v <= spec.range[1], spec.name
        if spec.choices is not None:
            assert v in spec.choices, spec.name


def test_all_presets_have_the_same_node_settings():
    nodes = lambda d: {k: v for k, v in d.items() if k.split(".")[0] in SECTIONS}  # noqa: E731
    assert sorted(PRESETS) == sorted(p.stem for p in (REPO / "config").glob("*.yaml"))
    a = nodes(preset_defaults(REPO / "config/vehicle.yaml"))
    for other in PRESETS[1:]:
        assert nodes(preset_defaults(REPO / f"config/{other}.yaml")) == a, other


def _doc_sections(doc: str) -> dict[str, str]:
    """docs/config.md's node entries: ``/**/monitor`` heading -> the text up to the next one."""
    parts = doc.split("\n### ")
    return {part.split("`")[1]: part for part in parts[1:] if part.startswith("`/**/")}


def test_every_parameter_is_documented():
    doc = (REPO / "docs/config.md").read_text()
    missing = [s.name for s in MODEL_SPECS if f"`{s.name}`" not in doc]
    sections = _doc_sections(doc)
    for spec in ALL_SPECS:  # each node's parameter in that node's table, by its ROS name
        section = spec.name.split(".")[0]
        if f"`{ros_name(spec.name)}`" not in sections.get(f"/**/{section}", ""):
            missing.append(spec.name)
    assert not missing, f"not in docs/config.md: {missing}"
    assert "`preset`" in doc


def test_installed_presets_match_the_repository():
    for name in PRESETS:
        assert paths.preset_file(name).read_text() == (REPO / f"config/{name}.yaml").read_text()


def test_flatten_unflatten_round_trip():
    tree = {"a": {"b": 1, "c": {"d": [1.0, 2.0]}}, "e": "x"}
    assert flatten(tree) == {"a.b": 1, "a.c.d": [1.0, 2.0], "e": "x"}
    assert unflatten(flatten(tree)) == tree


def test_declare_uses_the_file_value_and_the_override(node):
    specs = (ParamSpec("x.rate", 100.0, "rate", (1.0, 1000.0), unit="Hz"),
             ParamSpec("x.kind", "a", "kind", choices=("a", "b")))
    values = declare(node(), specs, {"x.rate": 50})  # YAML int for a double: coerced
    assert values == {"x.rate": 50.0, "x.kind": "a"}
    values = declare(node([Parameter("x.rate", value=250.0)]), specs, {"x.rate": 50.0})
    assert values["x.rate"] == 250.0
    n = node()
    declare(n, specs, {})
    d = n.describe_parameter("x.rate")
    assert d.read_only and "[Hz]" in d.description
    assert d.floating_point_range[0].from_value == 1.0


@pytest.mark.parametrize("override, match", [
    (Parameter("x.rate", value=-5.0), r"x.rate.*Invalid parameter value|x.rate.*range"),
    (Parameter("x.rate", value="fast"), r"x.rate: wrong type"),
    (Parameter("x.kind", value="c"), r"x.kind: 'c' is not one of a, b"),
])
def test_declare_refuses_bad_values_with_the_name(node, override, match):
    specs = (ParamSpec("x.rate", 100.0, "rate", (1.0, 1000.0)),
             ParamSpec("x.kind", "a", "kind", choices=("a", "b")))
    with pytest.raises(SettingsError, match=match):
        declare(node([override]), specs, {})


@pytest.mark.parametrize("override, match", [
    (Parameter("warning_rule", value="sometimes"),
     r"parameter warning_rule: 'sometimes' is not one of static, predictive"),
    (Parameter("prediction_horizon", value=-1.0), r"parameter prediction_horizon"),
    (Parameter("predict", value="yes"), r"parameter predict: wrong type"),
])
def test_monitor_refuses_bad_prediction_settings(override, match):
    from vehstab_ros.monitor import MonitorNode

    context = rclpy.context.Context()
    rclpy.init(context=context)
    try:
        with pytest.raises(SettingsError, match=match):
            MonitorNode(context=context, parameter_overrides=[override], autostart=False)
    finally:
        rclpy.try_shutdown(context=context)


def test_monitor_takes_the_predictive_rule():
    from vehstab_core.region.assess import WarningRule
    from vehstab_ros.monitor import MonitorNode

    context = rclpy.context.Context()
    rclpy.init(context=context)
    try:
        node = MonitorNode(context=context, autostart=False, parameter_overrides=[
            Parameter("warning_rule", value="predictive"),
            Parameter("prediction_horizon", value=0.8)])
        assert (node._options.warning_rule, node._options.prediction_horizon) == (
            WarningRule.PREDICTIVE, 0.8)
        assert not node._options.predict
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def _with_parameter_file(tmp_path, doc: dict, make):
    """``make(context)`` in a context whose command line is ``--ros-args --params-file F``."""
    import yaml

    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(doc))
    context = rclpy.context.Context()
    rclpy.init(args=["node", "--ros-args", "--params-file", str(path)], context=context)
    try:
        return make(context)
    finally:
        rclpy.try_shutdown(context=context)


def test_a_parameter_file_gives_each_node_its_own_entry(tmp_path):
    """Shared values in /**, each node's own in /**/<node> without the node's name in the
    parameter names; the same name (qos.depth) in two entries stays apart, and a node in
    another namespace still takes its entry."""
    from vehstab_ros.monitor import MonitorNode
    from vehstab_ros.simulator import SimulatorNode

    doc = {"/**": {"ros__parameters": {"use_sim_time": True}},
           "/**/monitor": {"ros__parameters": {"hold_time": 0.05, "qos": {"depth": 7}}},
           "/**/simulator": {"ros__parameters": {"rate": 250.0, "qos": {"depth": 9}}}}

    def make(context):
        mon = MonitorNode(context=context, autostart=False, namespace="/car1")
        sim = SimulatorNode(context=context)
        try:
            return ({k: mon._p[k] for k in ("monitor.hold_time", "monitor.qos.depth")},
                    {k: sim.settings[k] for k in ("simulator.rate", "simulator.qos.depth")},
                    mon.get_parameter("hold_time").value,
                    [n.get_clock().ros_time_is_active for n in (mon, sim)])
        finally:
            mon.destroy_node()
            sim.destroy_node()

    mon, sim, declared, sim_time = _with_parameter_file(tmp_path, doc, make)
    assert mon == {"monitor.hold_time": 0.05, "monitor.qos.depth": 7}
    assert sim == {"simulator.rate": 250.0, "simulator.qos.depth": 9}
    assert declared == 0.05 and sim_time == [True, True]


def test_the_old_prefixed_parameter_names_are_refused(tmp_path):
    """The layout before node entries (/**: monitor: {...}, i.e. monitor.hold_time) would be
    ignored by ROS without a word: the node refuses it and names the new parameter."""
    from vehstab_ros.monitor import MonitorNode

    doc = {"/**": {"ros__parameters": {"monitor": {"hold_time": 0.05}}}}
    with pytest.raises(SettingsError, match=r"monitor\.hold_time: .*use hold_time"):
        _with_parameter_file(tmp_path, doc, lambda c: MonitorNode(context=c, autostart=False))


@pytest.mark.parametrize("namespace, prefix", [("", ""), ("/car1", "/car1")])
def test_every_node_s_topics_follow_its_namespace(namespace, prefix):
    """No topic parameters: the default namespace keeps /vehstab/..., another one moves every
    topic of the simulator, the estimator and the recorder (the monitor: test_nodes.py); and
    use_sim_time switches their ROS clocks to /clock."""
    from vehstab_ros.estimator import EstimatorNode
    from vehstab_ros.recorder import Recorder
    from vehstab_ros.simulator import SimulatorNode

    context = rclpy.context.Context()
    rclpy.init(context=context)
    made = []
    try:
        sim_time = [Parameter("use_sim_time", value=bool(namespace))]  # honoured by each
        sim = SimulatorNode(context=context, namespace=namespace or None, parameter_overrides=[
            Parameter("outputs", value="both"), *sim_time])
        est = EstimatorNode(context=context, namespace=namespace or None,
                            parameter_overrides=sim_time)
        rec = Recorder(context=context, namespace=namespace or None, parameter_overrides=sim_time)
        made = [sim, est, rec]
        assert all(n.get_clock().ros_time_is_active == bool(namespace) for n in made)
        published = {t for n in (sim, est) for t, _ in n.get_publisher_names_and_types_by_node(
            n.get_name(), n.get_namespace())}
        assert {f"{prefix}/vehstab/state", f"{prefix}/odom", f"{prefix}/imu",
                f"{prefix}/steering_angle", "/clock", "/diagnostics"} <= published
        subscribed = {t for t, _ in sim.get_subscriber_names_and_types_by_node(
            sim.get_name(), sim.get_namespace())}
        assert {f"{prefix}/vehstab/command", f"{prefix}/vehstab/road_friction"} <= subscribed
        assert rec.topics == [f"{prefix}/vehstab/command", f"{prefix}/vehstab/state",
                                f"{prefix}/vehstab/stability", "/diagnostics"]
    finally:
        for n in made:
            n.destroy_node()
        rclpy.try_shutdown(context=context)


# ---- QoS ------------------------------------------------------------------------------------------


def test_control_loop_profile():
    q = control_loop_qos()
    assert (q.history, q.depth, q.reliability, q.durability) == (
        HistoryPolicy.KEEP_LAST, 100, ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)
    assert control_loop_qos("best_effort", 5).reliability is ReliabilityPolicy.BEST_EFFORT
    with pytest.raises(ValueError, match="reliability must be one of"):
        reliability_policy("sometimes")


# ---- messages ------------------------------------------------------------------------------------


def test_state_round_trip_and_stamps():
    s = Sample(time=12.345678901, sideslip_angle=0.01, yaw_rate=-0.2, steering_angle=0.03,
               longitudinal_speed=20.0, longitudinal_acceleration=1.5, mu=0.3,
               sideslip_angle_stddev=0.001, true_sideslip_angle=0.0, true_yaw_rate=0.0,
               spun_out=False, spin_event=False)
    msg = state_to_msg(s, 7, "base_link", publish_friction=True)
    back = state_from_msg(msg)
    assert back.stamp == pytest.approx(12.345678901, abs=1e-9) and back.sequence == 7
    assert (back.sideslip_angle, back.yaw_rate, back.steering_angle, back.longitudinal_speed,
            back.longitudinal_acceleration, back.friction_coefficient,
            back.sideslip_angle_stddev) == (0.01, -0.2, 0.03, 20.0, 1.5, 0.3, 0.001)
    assert math.isnan(state_to_msg(s, 0, "b", publish_friction=False).friction_coefficient)
    assert stamp_to_seconds(seconds_to_stamp(1.999999999)) == pytest.approx(1.999999999)
    t = seconds_to_stamp(2.5)
    assert (t.sec, t.nanosec) == (2, 500_000_000)


def test_status_carries_the_assessment_and_its_source():
    a = Assessment(Level.LOW_MARGIN, "low margin", boundary_type_left=1,
                   critical_steering_angle_left=0.03, critical_steering_angle_right=-math.inf,
                   steering_margin=0.004, eigenvalues_real=(-1.0, -2.0),
                   eigenvalues_imag=(0.5, -0.5), in_basin=True)
    src = state_from_msg(state_to_msg(Sample(3.0, 0, 0, 0.02, 20, 0, 0.3, 0, 0, 0, False, False),
                                      42, "b", True))
    msg = status_to_msg(a, 5, src, seconds_to_stamp(100.0))
    assert (msg.sequence, msg.source_sequence, msg.source_stamp.sec) == (5, 42, 3)
    assert msg.level == StabilityStatus.LOW_MARGIN and msg.reason == "low margin"
    assert msg.boundary_type_left == StabilityStatus.BOUNDARY_SADDLE_NODE
    assert msg.critical_steering_angle_right == -math.inf and msg.in_basin
    assert list(msg.eigenvalues_imag) == [0.5, -0.5]
    assert math.isnan(msg.time_to_loss_of_control)  # not computed
    # the input layer's monitor words the reason (its inputs' provenance) without a copy of a
    assert status_to_msg(a, 5, src, seconds_to_stamp(100.0), reason="low margin [odom]"
                         ).reason == "low margin [odom]" and a.reason == "low margin"
    assert status_to_msg(replace(a, time_to_loss_s=1.25), 6, src, seconds_to_stamp(1.0)
                         ).time_to_loss_of_control == 1.25
    assert math.isnan(msg.lateral_acceleration_margin)  # not known: NaN / NONE
    assert (msg.limit_kind, msg.saturating_axle) == (StabilityStatus.LIMIT_NONE,
                                                     StabilityStatus.AXLE_NONE)
    plough = status_to_msg(replace(a, lateral_acceleration_margin=0.8,
                                   limit_kind=LimitKind.PLOUGH, saturating_axle=Axle.FRONT),
                           6, src, seconds_to_stamp(1.0))
    assert plough.lateral_acceleration_margin == 0.8
    assert (plough.limit_kind, plough.saturating_axle) == (StabilityStatus.LIMIT_PLOUGH,
                                                           StabilityStatus.AXLE_FRONT)
    # the core's enums and the message's constants are one numbering
    assert [int(k) for k in LimitKind] == [StabilityStatus.LIMIT_NONE, StabilityStatus.LIMIT_SPIN,
                                           StabilityStatus.LIMIT_PLOUGH]
    assert [int(k) for k in Axle] == [StabilityStatus.AXLE_NONE, StabilityStatus.AXLE_FRONT,
                                      StabilityStatus.AXLE_REAR]
    # a refilled message (the monitor's one instance) equals a fresh one, whatever it held
    stale = Assessment(Level.STALE, "no state")
    from rclpy.serialization import serialize_message  # bytes: NaN != NaN in ==

    assert serialize_message(status_to_msg(stale, 7, None, seconds_to_stamp(2.0), out=msg)) == \
        serialize_message(status_to_msg(stale, 7, None, seconds_to_stamp(2.0)))
    assert LEVEL_NAMES[StabilityStatus.NOT_APPLICABLE] == "NOT_APPLICABLE"
    assert {int(k) for k in DIAGNOSTIC_LEVELS} == {int(lv) for lv in Level}


def test_command_validation():
    msg = VehicleCommand(steering_angle=0.02, longitudinal_speed=25.0)
    assert command_from_msg(msg).problem() is None
    assert "longitudinal_speed" in command_from_msg(
        VehicleCommand(steering_angle=0.0, longitudinal_speed=0.0)).problem()
    assert "steering_angle" in command_from_msg(
        VehicleCommand(steering_angle=math.nan, longitudinal_speed=20.0)).problem()


# ---- scenario record (the bring-up's bookkeeping) ------------------------------------------------


def test_scenario_record():
    rec = ScenarioRecord(spin_bound=0.6)
    levels = [Level.STABLE] * 3 + [Level.LOW_MARGIN] * 2 + [Level.UNSTABLE] * 3
    for k, lv in enumerate(levels):
        if k != 4:  # one state lost
            rec.on_state(k, 0.01 * k, -0.09 * k, 0.001 * k)
        if k == 6:
            rec.on_status(int(lv), k + 1, 0.01 * (k + 1))  # a status before its state
        elif k != 7:
            rec.on_status(int(lv), k, 0.01 * k)
    rec.on_status(int(Level.STALE), 7, 0.07)
    d = rec.to_dict()
    assert d["first_warning_s"] == pytest.approx(0.03) and d["first_warning_level"] == "LOW_MARGIN"
    assert d["first_warning_steering_angle"] == pytest.approx(0.003)
    assert d["left_basin_s"] == pytest.approx(0.05)
    assert d["spin_s"] == pytest.approx(0.07) and d["spin_steering_angle"] == pytest.approx(0.007)
    assert d["lead_time_s"] == pytest.approx(0.04)
    assert d["lost_states"] == 1 and d["states"] == 7
    assert [name for name, _ in d["transitions"]] == ["STABLE", "LOW_MARGIN", "UNSTABLE", "STALE"]
    json.dumps(d)


def test_bringup_node_list():
    assert [e.name for e in NODES][:2] == ["monitor", "simulator"]
    assert NODES[0].subscribes_state


# ---- launch file ---------------------------------------------------------------------------------


def _launch_literal(tree: ast.Module, name: str):
    return ast.literal_eval(next(n.value for n in tree.body if isinstance(n, ast.Assign)
                                 and getattr(n.targets[0], "id", "") == name))


def test_launch_file_names_installed_executables_and_declared_parameters():
    """Static check (no launch package here): the file parses, has the bring-up's scenarios,
    starts existing executables, and every parameter it sets is declared by that node with a
    value it accepts."""
    from vehstab_ros.recorder import RECORDER_SPECS

    path = REPO / "src/vehstab_ros/launch/vehstab.launch.py"
    tree = ast.parse(path.read_text())
    nodes, extra = _launch_literal(tree, "NODES"), _launch_literal(tree, "SCENARIO_PARAMETERS")
    scenario = next(spec for spec in BRINGUP_SPECS if spec.name == "bringup.scenario")
    assert set(nodes) == set(extra) == set(scenario.choices)
    assert nodes["stack"] == ("simulator", "estimator", "monitor", "recorder")
    setup = (REPO / "src/vehstab_ros/setup.py").read_text()
    for names in nodes.values():
        assert names and all(f'"{n}": "vehstab_ros.' in setup for n in names)
    specs = {"simulator": SIMULATOR_SPECS, "monitor": MONITOR_SPECS,
             "estimator": ESTIMATOR_SPECS, "recorder": RECORDER_SPECS}
    for scenario_name, per_node in extra.items():
        for executable, params in per_node.items():
            assert executable in nodes[scenario_name]
            declared = {ros_name(spec.name): spec for spec in specs[executable]}
            for name, value in params.items():
                spec = declared[name]  # KeyError: not a parameter of that node
                assert type(value) is type(spec.default), name
                assert spec.choices is None or value in spec.choices, name
    assert (paths.share_directory() / "launch/vehstab.launch.py").is_file()


def test_launch_description():
    pytest.importorskip("launch", reason="the ROS 2 `launch` package has no PyPI wheel and is not "
                                         "installed here; vehstab.launch.py is for users of a ROS 2 "
                                         "distribution (bringup is the launch-free equivalent)")
    pytest.importorskip("launch_ros", reason="launch_ros is not installed")
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "vehstab_launch", REPO / "src/vehstab_ros/launch/vehstab.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    assert len(description.entities) == 3 + 3 + 4  # three arguments, both scenarios' nodes
