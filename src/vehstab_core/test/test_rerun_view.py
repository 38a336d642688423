"""MCAP log -> rerun recording: entity paths and row counts read back with rerun's own RRD reader."""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.writer import Writer
from rerun.chunk import RrdReader

from log_helpers import (
    STATE,
    STATUS,
    definitions,
    rrd_contents,
    state_cdr,
    status_cdr,
    write_demo_log,
)
from vehstab_core.cli.logs import add_commands
from vehstab_core.logs.errors import LogSchemaError, LogTruncatedError
from vehstab_core.logs.reader import open_log
from vehstab_core.logs.writer import McapFileWriter, WriterOptions
from vehstab_core.viz.rerun_view import (
    ConversionOptions,
    RegionOverlay,
    ViewerError,
    log_to_rerun,
)

T0 = 1_700_000_000 * 10**9
SERIES_FROM_STATE = [
    "/signals/sideslip_angle", "/signals/yaw_rate", "/signals/steering_angle",
    "/signals/longitudinal_speed", "/phase_plane/state", "/region/plane/operating_point",
]
SERIES_FROM_COMMAND = ["/command/steering_angle", "/command/longitudinal_speed"]
SERIES_FROM_STATUS = [
    "/margins/steering_margin", "/margins/speed_margin", "/margins/basin_distance",
    "/stability/level",
]


def read_rrd(path: Path) -> tuple[dict[str, int], set[str], int]:
    """Rows per temporal entity, the static entities, and the number of blueprint stores; one
    recording, every temporal row on both timelines."""
    rrd = rrd_contents(path)
    assert rrd.recordings == 1
    assert rrd.timelines >= {"time", "log_time"}
    return rrd.rows, rrd.static, rrd.blueprints


def column(path: Path, entity: str, component: str) -> list[Any]:
    """All values of one component of one entity, in row order."""
    values: list[Any] = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == entity and not chunk.is_static:
            batch = chunk.to_record_batch()
            values += batch.column(batch.schema.get_field_index(component)).to_pylist()
    return values


class FakeOverlay:
    """Region overlay with fixed answers; counts its calls."""

    def __init__(self) -> None:
        self.calls = 0

    def boundary_curves(self) -> list[tuple[str, np.ndarray]]:
        v = np.linspace(5.0, 50.0, 30)
        return [("fold left", np.column_stack([0.6 / v, v])),
                ("fold right", np.column_stack([-0.6 / v, v])),
                ("too short", np.array([[0.0, 1.0]]))]

    def equilibria(self, steering_angle: float, speed: float, mu: float) -> list[tuple[float, float, bool]]:
        self.calls += 1
        assert math.isnan(mu)  # the demo states carry an unknown friction
        return [(-0.2 * steering_angle, 2.0 * steering_angle, True), (0.1, -0.2, False)]

    def basin_edge(self, steering_angle: float, speed: float, mu: float) -> list[np.ndarray]:
        th = np.linspace(0.0, 2.0 * np.pi, 20)
        return [np.column_stack([0.05 * np.cos(th), 0.2 * np.sin(th)])]


def test_rows_and_entities_match_the_mcap_counts(tmp_path: Path) -> None:
    log = write_demo_log(tmp_path / "run.mcap", n=400)
    with open_log(log.path) as reader:
        counts = {t: i.message_count for t, i in reader.summary.topics.items()}
    result = log_to_rerun(log.path, save=tmp_path / "run.rrd")
    assert result.success and result.rrd_path == tmp_path / "run.rrd"
    assert result.topics == {"state": "/vehstab/state", "command": "/vehstab/command",
                             "status": "/vehstab/stability"}
    rows, static, blueprints = read_rrd(tmp_path / "run.rrd")
    assert blueprints == 1
    expected = {p: counts["/vehstab/state"] for p in SERIES_FROM_STATE}
    expected |= {p: counts["/vehstab/command"] for p in SERIES_FROM_COMMAND}
    expected |= {p: counts["/vehstab/stability"] for p in SERIES_FROM_STATUS}
    expected["/stability/log"] = log.level_changes
    assert rows == expected == dict(result.rows)
    assert {"/phase_plane/trajectory", "/region/plane/path", "/region/plane"} <= static
    levels = column(tmp_path / "run.rrd", "/stability/level", "Scalars:scalars")
    assert [v[0] for v in levels] == list(log.levels)
    texts = column(tmp_path / "run.rrd", "/stability/log", "TextLog:text")
    assert [t[0].split(":")[0] for t in texts] == ["STABLE", "LOW_MARGIN", "UNSTABLE",
                                                   "SUBCRITICAL", "STABLE"]
    beta = column(tmp_path / "run.rrd", "/signals/sideslip_angle", "Scalars:scalars")
    delta = 0.05 * math.sin(2 * math.pi * 7 / 400)
    assert beta[7][0] == pytest.approx(-0.2 * delta)


def test_non_finite_margins_are_left_out(tmp_path: Path) -> None:
    path = tmp_path / "inf.mcap"
    with McapFileWriter(open(path, "wb"), definitions()) as w:
        for i in range(20):
            t = T0 + i * 10_000_000
            w.write("/s", STATE, state_cdr(i, t, 0.0, 0.0, 0.01, 20.0), t)
            margin = math.inf if i % 4 == 0 else 0.01  # speed margin is 10x this
            w.write("/st", STATUS, status_cdr(i, t, 0, margin), t)
    result = log_to_rerun(path, save=tmp_path / "inf.rrd")
    rows, _, _ = read_rrd(tmp_path / "inf.rrd")
    assert rows["/margins/steering_margin"] == rows["/margins/speed_margin"] == 15
    assert rows["/stability/level"] == 20
    assert "/command/steering_angle" not in rows and "command" not in result.topics


def test_overlays_come_from_the_region_object(tmp_path: Path) -> None:
    log = write_demo_log(tmp_path / "run.mcap", n=300)  # 3 s at 100 Hz
    overlay = FakeOverlay()
    assert isinstance(overlay, RegionOverlay)
    opts = ConversionOptions(overlay_period_s=0.25, overlay_steering_step=1e-9)
    result = log_to_rerun(log.path, save=tmp_path / "ov.rrd", overlays=overlay, options=opts)
    rows, static, _ = read_rrd(tmp_path / "ov.rrd")
    assert rows["/phase_plane/equilibria"] == rows["/phase_plane/basin_edge"] == 12
    assert overlay.calls == 12  # every sample has a different steering angle: no cache hits
    assert {"/region/plane/boundary/fold_left", "/region/plane/boundary/fold_right"} <= static
    assert "/region/plane/boundary/too_short" not in static
    positions = column(tmp_path / "ov.rrd", "/phase_plane/equilibria", "Points3D:positions")
    assert [len(p) for p in positions] == [2] * 12
    assert positions[0][1] == pytest.approx([0.1, -0.2, 0.0])
    assert result.rows["/phase_plane/equilibria"] == 12


def test_overlay_cache_reuses_results_for_equal_inputs(tmp_path: Path) -> None:
    path = tmp_path / "steady.mcap"
    with McapFileWriter(open(path, "wb"), definitions()) as w:
        for i in range(200):
            t = T0 + i * 10_000_000
            w.write("/s", STATE, state_cdr(i, t, 0.0, 0.0, 0.02, 20.0), t)
    overlay = FakeOverlay()
    log_to_rerun(path, save=tmp_path / "steady.rrd", overlays=overlay,
                 options=ConversionOptions(overlay_period_s=0.1))
    rows, _, _ = read_rrd(tmp_path / "steady.rrd")
    assert rows["/phase_plane/equilibria"] == 20 and overlay.calls == 1


def test_log_without_state_topic_and_ambiguous_topics(tmp_path: Path) -> None:
    path = tmp_path / "status_only.mcap"
    with McapFileWriter(open(path, "wb"), definitions()) as w:
        w.write("/st", STATUS, status_cdr(0, T0, 0, 0.1), T0)
    with pytest.raises(LogSchemaError, match="no vehstab_msgs/msg/VehicleState topic"):
        log_to_rerun(path, save=tmp_path / "x.rrd")
    two = tmp_path / "two.mcap"
    with McapFileWriter(open(two, "wb"), definitions()) as w:
        for topic in ("/a", "/b"):
            w.write(topic, STATE, state_cdr(0, T0, 0, 0, 0, 20), T0)
    with pytest.raises(LogSchemaError, match="several"):
        log_to_rerun(two, save=tmp_path / "x.rrd")
    result = log_to_rerun(two, save=tmp_path / "b.rrd", options=ConversionOptions(state_topic="/b"))
    assert result.topics["state"] == "/b"
    with pytest.raises(LogSchemaError, match="no topic /c"):
        log_to_rerun(two, save=tmp_path / "x.rrd", options=ConversionOptions(state_topic="/c"))


def test_nothing_to_do_and_unwritable_output_are_viewer_errors(tmp_path: Path) -> None:
    log = write_demo_log(tmp_path / "run.mcap", n=10)
    with pytest.raises(ViewerError, match="nothing to do"):
        log_to_rerun(log.path)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ViewerError, match="cannot write"):
        log_to_rerun(log.path, save=tmp_path / "file" / "out.rrd")


# -- command line ------------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vehstab")
    add_commands(parser.add_subparsers(dest="command", required=True))
    return parser


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    args = _parser().parse_args(argv)
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = args.func(args)
    return code, out.getvalue(), err.getvalue()


def test_cli_default_saves_beside_the_log(tmp_path: Path) -> None:
    log = write_demo_log(tmp_path / "run.mcap", n=50)
    code, out, err = run_cli(["rerun", str(log.path)])
    assert code == 0 and "converted 50 states" in err and out == ""
    assert read_rrd(tmp_path / "run.rrd")[0]["/signals/yaw_rate"] == 50
    code, out, _ = run_cli(["rerun", str(log.path), "--save", str(tmp_path / "o.rrd"), "--json"])
    assert code == 0 and '"success": true' in out and (tmp_path / "o.rrd").is_file()


def _wrong_profile(path: Path) -> None:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros1", library="test")
        w.finish()


@pytest.mark.parametrize(
    ("make", "expect"),
    [
        (lambda p: None, "no such log file"),
        (lambda p: p.write_bytes(b"PK\x03\x04 a zip, not a log"), "not an MCAP file"),
        (lambda p: p.write_bytes(b""), "empty"),
        (_wrong_profile, "profile is 'ros1'"),
    ],
)
def test_cli_bad_input_is_one_line_and_status_2(tmp_path: Path, make: Any, expect: str) -> None:
    path = tmp_path / "bad.mcap"
    make(path)
    code, out, err = run_cli(["rerun", str(path)])
    assert code == 2 and out == ""
    assert err.startswith("vehstab rerun: error: ") and str(path) in err and expect in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad.rrd").exists()


def test_cli_unfinished_log_points_to_recovery(tmp_path: Path) -> None:
    good = write_demo_log(tmp_path / "run.mcap", n=100, options=WriterOptions(chunk_size=2048))
    data = good.path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(LogTruncatedError):
        log_to_rerun(cut, save=tmp_path / "cut.rrd")
    code, _, err = run_cli(["rerun", str(cut)])
    assert code == 2 and "recover_log" in err


_FUZZ = settings(max_examples=60, deadline=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture])


@_FUZZ
@given(data=st.binary(max_size=2048), magic=st.booleans())
def test_cli_random_bytes_give_status_2(data: bytes, magic: bool) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "random.mcap"
        path.write_bytes((b"\x89MCAP0\r\n" + data) if magic else data)
        code, out, err = run_cli(["rerun", str(path)])
        assert code == 2 and out == "" and err.startswith("vehstab rerun: error: ")


class Blob(bytes):
    """Bytes with a short repr, for hypothesis' failure reports."""

    def __repr__(self) -> str:
        return f"Blob({len(self)} bytes)"


@pytest.fixture(scope="module")
def good_bytes(tmp_path_factory: pytest.TempPathFactory) -> Blob:
    path = tmp_path_factory.mktemp("good") / "good.mcap"
    write_demo_log(path, n=40, options=WriterOptions(chunk_size=1024, compression="none"))
    return Blob(path.read_bytes())


@_FUZZ
@given(fraction=st.floats(min_value=0.0, max_value=1.0, exclude_max=True))
def test_cli_truncated_logs_give_status_2(good_bytes: Blob, fraction: float) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "cut.mcap"
        path.write_bytes(good_bytes[: int(fraction * len(good_bytes))])
        code, out, err = run_cli(["rerun", str(path)])
        assert code == 2 and out == "" and "Traceback" not in err


def test_cli_log_info_check_and_recover(tmp_path: Path) -> None:
    log = write_demo_log(tmp_path / "run.mcap", n=100, options=WriterOptions(chunk_size=2048))
    code, out, _ = run_cli(["log", "info", str(log.path), "--json"])
    assert code == 0 and '"/vehstab/state"' in out and '"preset": "vehicle"' in out
    code, out, _ = run_cli(["log", "check", str(log.path), "--json"])
    assert code == 0 and '"success": true' in out
    data = log.path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    code, _, err = run_cli(["log", "check", str(cut)])
    assert code == 1 and "no MCAP footer" in err + _
    code, _, err = run_cli(["log", "recover", str(cut), str(tmp_path / "fixed.mcap")])
    assert code == 0 and "recovered" in err
    code, _, _ = run_cli(["log", "check", str(tmp_path / "fixed.mcap")])
    assert code == 0
    code, _, err = run_cli(["log", "recover", str(cut), str(tmp_path / "fixed.mcap")])
    assert code == 2 and err.startswith("vehstab log recover: error: ")
    code, _, err = run_cli(["log", "info", str(tmp_path / "nope.mcap")])
    assert code == 2 and "no such log file" in err


@pytest.mark.slow
def test_ten_minutes_at_100_hz_convert_completely(tmp_path: Path) -> None:
    """Every row of a long log arrives (the conversion's speed is a figure, not a test: the
    converter's ``result.seconds`` and docs/logs.md)."""
    log = write_demo_log(tmp_path / "long.mcap", n=60_000)
    result = log_to_rerun(log.path, save=tmp_path / "long.rrd")
    rows, _, _ = read_rrd(tmp_path / "long.rrd")
    assert rows["/signals/sideslip_angle"] == rows["/stability/level"] == 60_000
    assert result.success


def test_hook_into_the_vehstab_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """cli.logs, registered in cli.app.COMMANDS, gives `vehstab rerun` and `vehstab log`."""
    from vehstab_core.cli import app as cli
    from vehstab_core.cli import logs as cli_logs

    assert cli.COMMANDS["rerun"].module == cli.COMMANDS["log"].module == "logs"
    assert cli.command_module("logs") is cli_logs
    log = write_demo_log(tmp_path / "run.mcap", n=20)
    assert cli.main(["rerun", str(log.path)]) == 0
    assert (tmp_path / "run.rrd").is_file()
    assert cli.main(["rerun", str(tmp_path / "missing.mcap")]) == 2
    assert cli.main(["log", "check", str(log.path)]) == 0
    err = capsys.readouterr().err
    assert "vehstab rerun: error: " in err and "missing.mcap" in err and "Traceback" not in err


def _time_ns(path: Path, entity: str, timeline: str) -> list[int]:
    """The values of one time line of one entity's rows [ns]."""
    values: list[int] = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == entity and not chunk.is_static:
            batch = chunk.to_record_batch()
            values += batch.column(batch.schema.get_field_index(timeline)).cast(
                "int64").to_pylist()
    return values


def test_time_line_is_the_stamps_not_the_bursty_receive_times(tmp_path: Path) -> None:
    """Delivered in bursts (every 0.1 s, as on a loaded machine), a steering ramp stamped every
    10 ms stays a straight line on ``time``: each row's time is its message's stamp (statuses:
    the judged state's ``source_stamp``); ``log_time`` keeps the receive times."""
    path, dt_ns = tmp_path / "bursts.mcap", 10_000_000
    received = [T0 + (i // 10 + 1) * 10 * dt_ns + i for i in range(60)]  # ten at a time, late
    with McapFileWriter(open(path, "wb"), definitions()) as w:
        for i in range(60):
            t = T0 + i * dt_ns
            w.write("/s", STATE, state_cdr(i, t, 0.0, 0.0, 0.001 * i, 20.0), received[i], t)
            w.write("/st", STATUS, status_cdr(i, t, 0, 0.01), received[i] + 5, t)
    log_to_rerun(path, save=tmp_path / "bursts.rrd")
    rrd = tmp_path / "bursts.rrd"
    for entity, late in (("/signals/steering_angle", 0), ("/margins/steering_margin", 5)):
        assert _time_ns(rrd, entity, "time") == [i * dt_ns for i in range(60)], entity
        assert _time_ns(rrd, entity, "log_time") == [r + late for r in received], entity
    delta = column(rrd, "/signals/steering_angle", "Scalars:scalars")
    assert [v[0] for v in delta] == pytest.approx([0.001 * i for i in range(60)])
