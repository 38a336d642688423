"""Process entry points: spin one node until SIGINT, with exit codes that say what happened."""
from __future__ import annotations

import gc
import signal
import sys
import threading
from collections.abc import Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from vehstab_core.errors import VehstabError

from vehstab_ros.executors import make_executor
from vehstab_ros.settings import SettingsError

__all__ = ["run_node", "sigint_stops", "sigint_received", "freeze_startup_objects"]


def sigint_stops() -> None:
    """Make SIGINT raise KeyboardInterrupt even if this process inherited it ignored.

    A shell starts background jobs (``cmd &``) with SIGINT ignored, and the disposition is
    inherited through ``exec`` and ``subprocess``; a node started that way would never stop on
    SIGINT (``ros2 launch`` and ``kill -INT`` both rely on it). rclpy chains its own handler to
    this one. Call before ``rclpy.init``.
    """
    signal.signal(signal.SIGINT, _on_sigint)


_SIGINT_SEEN = threading.Event()


def _on_sigint(signum, frame) -> None:
    """``signal.default_int_handler`` that also remembers the SIGINT (see :func:`run_node`)."""
    _SIGINT_SEEN.set()
    raise KeyboardInterrupt


def sigint_received() -> bool:
    """Whether a SIGINT arrived. Spin loops check it as well as catching KeyboardInterrupt: the
    interrupt is raised wherever the main thread happens to be, and where that is a finaliser
    (``__del__``; seen in llvmlite's, under numba's compiled kernels) Python only prints
    "Exception ignored" and carries on, so the process would never stop."""
    return _SIGINT_SEEN.is_set()


def freeze_startup_objects() -> None:
    """Move everything allocated so far (imports, the region and its basin tables) out of the
    garbage collector's reach (``gc.freeze``): a full collection over a loaded region took 35 ms,
    a stall of every callback in the process; what start-up built lives until exit anyway."""
    gc.collect()
    gc.freeze()


def run_node(factory, argv: Sequence[str] | None, name: str, done=lambda node: False) -> int:
    """Create a node with ``factory(context=...)`` and spin it until SIGINT or ``done(node)``.

    Returns the exit status: 0 after SIGINT or when done, 2 for a refused parameter (the message
    printed on stderr), 1 for any other start-up failure.
    """
    argv = list(sys.argv if argv is None else argv)
    sigint_stops()
    context = rclpy.context.Context()
    rclpy.init(args=argv, context=context)
    node = None
    try:
        try:
            node = factory(context=context)
        except SettingsError as exc:
            print(f"{name}: invalid parameter: {exc}", file=sys.stderr)
            return 2
        except VehstabError as exc:
            print(f"{name}: {exc}", file=sys.stderr)
            return 1
        except (KeyboardInterrupt, ExternalShutdownException):
            return 0  # SIGINT while starting (e.g. while the monitor computes its region)
        # A SIGINT may also land between the node's creation and the first spin (while the
        # executor is made or the node added): the same clean exit, the executor shut down
        # before the node is destroyed.
        executor = None
        try:
            freeze_startup_objects()  # inside: a SIGINT during the collection is a clean exit too
            executor = make_executor(context)
            executor.add_node(node)
            while context.ok() and not done(node) and not sigint_received():
                executor.spin_once(timeout_sec=0.1)
            if context.ok() and not sigint_received() and hasattr(node, "flush"):
                node.flush()  # finished by itself: deliver what is in flight before exiting
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except RuntimeError:
            # A SIGINT landing inside a callback of the EventsExecutor's C++ loop surfaces as
            # "RuntimeError: Unable to convert call argument '0' to Python object" (the pending
            # KeyboardInterrupt breaks pybind11's argument conversion; seen about once in 8 runs
            # of the estimator with a 10 Hz timer): the same clean exit after a SIGINT.
            if not _SIGINT_SEEN.is_set():
                raise
        finally:
            if executor is not None:
                executor.shutdown()
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


