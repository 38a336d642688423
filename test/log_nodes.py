"""Helpers of the ROS tests (the one place for them: no test module imports another): installed
executables as subprocesses (:class:`Proc`, :func:`started`; the ``processes`` fixture of
conftest.py), the test's own node (:class:`ProbeNode`, :class:`RecordingProbe`), parameters on
the command line (:func:`ros_args`, :func:`p`), waiting on conditions.

Every process is started from ``install/vehstab_ros/lib/vehstab_ros/<exe>`` (what ``ros2 run``
execs), with its output in a file, and stopped by the test (SIGINT, SIGTERM or SIGKILL) by its pid.
Waiting is always on a condition with a deadline (:func:`wait_for`), never a bare sleep.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import rclpy
from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from vehstab_ros.qos import control_loop_qos
from vehstab_ros.recorder import STATUS_TASK
from vehstab_ros.waiting import spin_until

TIMEOUT_S = 30.0


def executable(name: str) -> Path:
    """The installed executable ``name`` of vehstab_ros."""
    return Path(get_package_prefix("vehstab_ros")) / "lib" / "vehstab_ros" / name


class Proc:
    """A started executable: its Popen and the file holding its stdout and stderr.

    ``env``: the environment of the process (default: this one's). ``sigint_ignored``: started
    the way a non-interactive shell starts a background job (``cmd &``), SIGINT ignored.
    """

    def __init__(self, name: str, args: Sequence[str], log: Path, cwd: Path,
                 env: dict[str, str] | None = None, sigint_ignored: bool = False) -> None:
        self.name = name
        self.log = log
        self._out = open(log, "w")  # noqa: SIM115 - closed in stop(), wait() or kill()
        self.popen = subprocess.Popen([str(executable(name)), *args], stdout=self._out,
                                      stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      cwd=cwd, env=env, start_new_session=True,
                                      preexec_fn=_ignore_sigint if sigint_ignored else None)

    @property
    def output(self) -> str:
        """What the process printed so far."""
        return self.log.read_text()

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = TIMEOUT_S) -> int:
        """Send ``sig`` (if still running), wait, and return the exit status (-N: killed by N)."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
        try:
            code = self.popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            code = self.popen.wait(timeout=timeout_s)
            raise AssertionError(f"{self.name} did not exit within {timeout_s} s after {sig}; "
                                 f"output:\n{self.output}") from None
        finally:
            self._out.close()
        return code

    def wait(self, timeout_s: float = TIMEOUT_S) -> int:
        """Wait for the process to exit by itself; its exit status."""
        try:
            return self.popen.wait(timeout=timeout_s)
        finally:
            self._out.close()

    def wait_for_output(self, pattern: str, timeout_s: float = TIMEOUT_S) -> bool:
        """True once a line of the output matches the regular expression ``pattern``; False if
        the process exits or ``timeout_s`` passes without one."""
        rx = re.compile(pattern, re.MULTILINE)
        deadline = time.monotonic() + timeout_s
        while not rx.search(self.output):
            if not self.alive():  # all it will ever print is in the file now
                return rx.search(self.output) is not None
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)  # polling a log, not waiting for an effect
        return True

    def kill(self) -> None:
        """SIGKILL if still running (a test that did not stop it), and close the log."""
        if self.alive():
            self.popen.kill()
            self.popen.wait(timeout=TIMEOUT_S)
        self._out.close()


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def started(name: str, args: Sequence[str], tmp_path: Path, tag: str = "") -> Iterator[Proc]:
    """Start an installed executable; kill it on the way out if the test did not stop it."""
    log = tmp_path / f"{name}{tag}.log"
    proc = Proc(name, args, log, tmp_path)
    try:
        yield proc
    finally:
        proc.kill()


class ProbeNode:
    """The test's own node on ``context`` (a unique name), spun by the test through :meth:`spin`,
    with the recorder's latest ``/diagnostics`` status: ``recorder`` (key -> value, and
    ``"_message"``) and ``recorder_level`` (0 OK, 1 WARN, 2 ERROR). Tests subclass it for their
    publishers; use it as a context manager (or call :meth:`close`). ``watch_recorder=False``:
    no /diagnostics subscription."""

    def __init__(self, prefix: str, context: Any, watch_recorder: bool = True) -> None:
        self.node = Node(unique_name(prefix), context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.recorder: dict[str, str] = {}
        self.recorder_level: int | None = None
        if watch_recorder:
            self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics,
                                          QoSProfile(depth=100))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name.endswith(f": {STATUS_TASK}"):  # "<node name>: recording"
                self.recorder = {kv.key: kv.value for kv in s.values}
                self.recorder["_message"] = s.message
                self.recorder_level = s.level[0] if isinstance(s.level, bytes) else int(s.level)

    def spin(self, slice_s: float) -> None:
        """Run the node's callbacks for at most ``slice_s`` [s]."""
        self.executor.spin_once(timeout_sec=slice_s)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()

    def __enter__(self) -> ProbeNode:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RecordingProbe(ProbeNode):
    """A test node on an rclpy context of its own, with subscriptions that record every message
    (``received[topic]``, in arrival order). Use it as a context manager (or call :meth:`close`)."""

    def __init__(self) -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        super().__init__("probe", self.context, watch_recorder=False)
        self.received: dict[str, list] = {}

    def subscribe(self, msg_type: Any, topic: str, depth: int = 10000,
                  reliability: str = "reliable") -> Any:
        self.received[topic] = []
        return self.node.create_subscription(msg_type, topic, self.received[topic].append,
                                             control_loop_qos(reliability, depth))

    def until(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``condition()`` or ``timeout`` [s]; whether it came true."""
        return spin_until(self.executor, condition, timeout)

    def close(self) -> None:
        super().close()
        rclpy.try_shutdown(context=self.context)


def wait_for(condition: Callable[[], bool], timeout_s: float = TIMEOUT_S,
             spin: Callable[[float], Any] | None = None,
             what: str | Callable[[], str] = "condition") -> None:
    """Until ``condition()``; ``spin(slice)`` between checks (an executor's spin_once), else a
    20 ms pause. AssertionError after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            text = what() if callable(what) else what
            raise AssertionError(f"timed out after {timeout_s} s waiting for {text}")
        if spin is not None:
            spin(0.05)
        else:
            time.sleep(0.02)


def paced(rate_hz: float, count: int) -> Iterator[int]:
    """Yield 0..count-1 at ``rate_hz`` (absolute deadlines, so the mean rate is exact)."""
    period = 1.0 / rate_hz
    start = time.monotonic()
    for i in range(count):
        delay = start + i * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        yield i


def ros_args(**params: Any) -> list[str]:
    """``--ros-args -p name:=value ...`` (dots in names: pass them as ``qos__depth``)."""
    out = ["--ros-args"]
    for key, value in params.items():
        name = key.replace("__", ".")
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, (list, tuple)):
            text = "[" + ",".join(f"'{v}'" if isinstance(v, str) else str(v) for v in value) + "]"
        else:
            text = str(value)
        out += ["-p", f"{name}:={text}"]
    return out


def p(name: str, value: Any) -> list[str]:
    """``-p name:=value`` (the value as ``str`` gives it), for after a ``--ros-args``."""
    return ["-p", f"{name}:={value}"]


def environment_ok() -> bool:
    """True if the tests run in the workspace environment (AMENT_PREFIX_PATH has install/)."""
    return "vehstab_ros" in os.environ.get("AMENT_PREFIX_PATH", "")


def free_port_pair() -> tuple[int, int]:
    """Two TCP ports on 127.0.0.1 that nothing listens on right now."""
    import socket

    ports = []
    socks = []
    for _ in range(2):
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        socks.append(s)
        ports.append(int(s.getsockname()[1]))
    for s in socks:
        s.close()
    return ports[0], ports[1]


def unique_name(prefix: str) -> str:
    """A node name no earlier process of the session has used (``prefix_<hex>``).

    Endpoints of a process that just exited can linger in the DDS graph for a while; a test that
    waits for "a subscriber" could then be satisfied by a dead one. Naming each started node
    uniquely lets a test wait for its own.
    """
    import secrets

    return f"{prefix}_{secrets.token_hex(3)}"


def matched_with(publisher: Any, node: Any, topic: str, name: str) -> bool:
    """True once the node ``name`` subscribes ``topic`` in the graph and ``publisher`` is matched
    with every subscription the graph shows there (so with that one too)."""
    infos = node.get_subscriptions_info_by_topic(topic)
    return any(i.node_name == name for i in infos) and \
        publisher.get_subscription_count() >= len(infos)
