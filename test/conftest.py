"""Shared fixtures of the workspace-level tests (test/).

These tests run against the built workspace: ``make test`` sources ``install/setup.bash`` (which
chains ``.venv``) before starting pytest. The ROS domain of the session is chosen in the
repository's top-level ``conftest.py``.
"""
from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / ".venv"
INSTALL = ROOT / "install"


def _require_workspace_environment() -> None:
    prefixes = os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    if str(INSTALL / "vehstab_ros") not in prefixes:
        pytest.exit(
            "the workspace environment is not set up: run the tests with `make test` (or "
            "`source install/setup.bash` first); AMENT_PREFIX_PATH="
            f"{os.environ.get('AMENT_PREFIX_PATH', '')!r}",
            returncode=3,
        )


_require_workspace_environment()


@pytest.fixture
def ros_context() -> Iterator[object]:
    """An initialised rclpy context of its own, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def probe() -> Iterator[object]:
    """A :class:`log_nodes.RecordingProbe` (a node on a context of its own that records what its
    subscriptions receive), closed after the test. test_faults.py and test_recorder.py override
    it with probes of their own."""
    from log_nodes import RecordingProbe  # after the environment check: it imports rclpy

    with RecordingProbe() as recording:
        yield recording


@pytest.fixture
def processes(tmp_path: Path) -> Iterator[object]:
    """``processes(name, *ros_arguments, args=(), env=None, sigint_ignored=False)`` starts the
    installed executable ``name`` as ``name *args --ros-args *ros_arguments`` in ``tmp_path``
    (its output in ``tmp_path/<name>-<n>.log``) and returns its :class:`log_nodes.Proc`; every
    process still running after the test is killed."""
    from log_nodes import Proc

    started: list[Proc] = []

    def start(name: str, *ros_arguments: str, args: tuple[str, ...] = (),
              env: dict[str, str] | None = None, sigint_ignored: bool = False) -> Proc:
        log = tmp_path / f"{name}-{len(started)}.log"
        started.append(Proc(name, [*args, "--ros-args", *ros_arguments], log, tmp_path, env=env,
                            sigint_ignored=sigint_ignored))
        return started[-1]

    yield start
    for proc in started:
        proc.kill()
