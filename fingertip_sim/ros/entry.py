# rclpy's public API is only partly annotated; its untyped calls are fine here.
# mypy: disable-error-code="no-untyped-call"
"""The process entry of ``fingertip_node``: the command line checked, rclpy, the executor, the exit status.

``main`` is what ``fingertip_sim.ros.lifecycle.run_node`` (the executable's entry point) calls once the signal
handlers are in. It builds ``FingertipNode``, spins a ``MultiThreadedExecutor`` until the node's ``finished``
future holds an exit status, stops the node and finalises a recording (``serve``, which
``fingertip_hand`` runs too with its hand of nodes). Exit statuses (``EXIT_*``, defined
with the node): 0 done or shut down by SIGINT/SIGTERM, 1 model unhealthy, 2 a bad parameter, scene or command
line (named on stderr), 3 a crash of the physics thread, 4 the recording ``record_on_start`` asked for failed
(CI mode).
"""

from __future__ import annotations

import functools
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Protocol

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import ok as rclpy_ok
from rclpy.utilities import try_shutdown

from fingertip_sim.model.params import ConfigError
from fingertip_sim.ros import lifecycle
from fingertip_sim.ros.node import EXIT_CONFIG, EXIT_OK, EXIT_RECORDING, FingertipNode
from fingertip_sim.sim.safe_yaml import YamlFileError, load_yaml_file
from fingertip_sim.sim.scene import SceneError
from fingertip_sim.sim.stage import CommandError


def _check_params_files(argv: list[str]) -> None:
    """ConfigError naming a ``--params-file`` that is missing, unreadable, not UTF-8, too large or not YAML.

    rcl would refuse it too, but with a terse reason ("Error parsing a event near line 0").
    """
    in_ros_args = False
    for i, arg in enumerate(argv):
        if arg in ("--ros-args", "--"):
            in_ros_args = arg == "--ros-args"
        elif in_ros_args and arg == "--params-file" and i + 1 < len(argv):
            path = Path(argv[i + 1])
            if not path.is_file():
                raise ConfigError(f"parameter file {str(path)!r} (--params-file) does not exist or is not a file")
            try:
                load_yaml_file(path, "parameter file")
            except YamlFileError as e:
                raise ConfigError(str(e)) from None


def _ros_args_error(e: RuntimeError) -> str:
    """What rcl refused in the command line, without its source locations."""
    if type(e).__name__ == "UnknownROSArgsError":  # rclpy._rclpy_pybind11, not exported: its text is the list
        return f"unknown ROS arguments {e} after --ros-args (e.g. -p NAME:=VALUE, -r FROM:=TO, --params-file FILE)"
    text = re.sub(r"\s*, at \S+:\d+", "", str(e)).strip()
    return "bad ROS arguments: " + text.removeprefix("failed to initialize rcl: ")


class Host(Protocol):
    """What ``serve`` runs: a ``FingertipNode``, or a ``fingertip_sim.ros.hand.Hand`` of several."""

    finished: Future

    @property
    def ros_nodes(self) -> Sequence[Node]: ...

    def start(self) -> None: ...

    def stop(self, join_timeout: float = 2.0, close_timeout: float | None = None) -> None: ...

    def failed_ci_recording(self) -> str: ...

    def destroy_node(self) -> None: ...


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run fingertip_sim fingertip_node``; returns the process exit status.

    The executable enters through ``fingertip_sim.ros.lifecycle.run_node``, which takes SIGINT/SIGTERM before
    this module's imports; rclpy's own handlers are then left out.
    """
    return serve(sys.argv if args is None else args, FingertipNode)


def serve(argv: list[str], build: Callable[[], Host], name: str = "fingertip_node") -> int:
    """rclpy up with ``argv``, ``build()`` the host, spin until it finishes, shut down; the exit status. ``name``
    prefixes what is printed on stderr."""
    code = EXIT_OK
    host: Host | None = None
    finaliser = None
    try:
        _check_params_files(argv)
        try:
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO if lifecycle.installed() else None)
        except RuntimeError as e:  # RCLError, UnknownROSArgsError: a bad command line, not a shutdown
            print(f"{name}: {_ros_args_error(e)}", file=sys.stderr)
            return EXIT_CONFIG
        host = build()
        # on a signal: stop stepping and finalise a recording within the shutdown's budget (lifecycle)
        finaliser = functools.partial(host.stop, join_timeout=0.1, close_timeout=0.5)
        lifecycle.add_finaliser(finaliser)
        # a thread per node and one more: a slow service or model swap of one finger holds up no other
        executor = MultiThreadedExecutor(num_threads=len(host.ros_nodes) + 1)
        for node in host.ros_nodes:
            executor.add_node(node)
        host.start()
        executor.spin_until_future_complete(host.finished)
        if host.finished.done():
            code = int(host.finished.result() or 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = EXIT_OK
    except (
        ConfigError, SceneError, CommandError, InvalidParameterTypeException, InvalidParameterValueException
    ) as e:
        print(f"{name}: {e}", file=sys.stderr)
        code = EXIT_CONFIG
    except RuntimeError:
        # rclpy's signal handler shuts the context down from another thread: a wait set the executor builds in
        # that window raises RCLError (a RuntimeError; ros2/rclpy#398, ros2/ros2cli#854) instead of
        # ExternalShutdownException. With the context gone that is the same SIGINT/SIGTERM shutdown.
        if rclpy_ok():
            raise
        code = EXIT_OK
    finally:
        if host is not None:
            host.stop()
            if finaliser is not None:
                lifecycle.remove_finaliser(finaliser)
            # CI mode: a run whose requested recording failed did not do what it was asked, whatever the model did
            # a signal's shutdown exits 0 (lifecycle), whatever a hurried close of the bag left behind
            if code == EXIT_OK and not lifecycle.signalled() and (why := host.failed_ci_recording()):
                print(f"{name}: the recording failed: {why}", file=sys.stderr)
                code = EXIT_RECORDING
            host.destroy_node()
        try_shutdown()
    return code


if __name__ == "__main__":
    lifecycle.run_node()
