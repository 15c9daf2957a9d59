"""``entry.main``'s exit status when rclpy's executor fails while the context is being shut down (no ROS traffic:
the executor, node and rclpy calls are stand-ins)."""

from __future__ import annotations

import types
from typing import Any

import pytest

from fingertip_sim.ros import entry


class _Node:
    finished: Any = None

    @property
    def ros_nodes(self) -> list[Any]:
        return [self]

    def start(self) -> None: ...

    def stop(self, join_timeout: float = 2.0, close_timeout: float | None = None) -> None: ...

    def destroy_node(self) -> None: ...

    def failed_ci_recording(self) -> str:
        return ""


def _patch(monkeypatch: pytest.MonkeyPatch, context_ok: bool) -> None:
    class _Executor:
        def __init__(self, num_threads: int) -> None: ...

        def add_node(self, _node: object) -> None: ...

        def spin_until_future_complete(self, _future: object) -> None:
            # what rclpy raises when its signal handler shut the context down while a wait set was being built
            raise RuntimeError("failed to initialize wait set: the given context is not valid")

    monkeypatch.setattr(entry, "rclpy", types.SimpleNamespace(init=lambda args=None, signal_handler_options=None: None))
    monkeypatch.setattr(entry, "rclpy_ok", lambda: context_ok)
    monkeypatch.setattr(entry, "MultiThreadedExecutor", _Executor)
    monkeypatch.setattr(entry, "FingertipNode", _Node)
    monkeypatch.setattr(entry, "try_shutdown", lambda: None)


def test_a_wait_set_error_during_shutdown_is_a_clean_exit(monkeypatch: pytest.MonkeyPatch) -> None:
    """SIGTERM in the window between two executor waits (ros2/rclpy#398): exit 0, as any SIGTERM."""
    _patch(monkeypatch, context_ok=False)
    assert entry.main([]) == entry.EXIT_OK


def test_a_runtime_error_with_the_context_up_is_not_swallowed(monkeypatch: pytest.MonkeyPatch) -> None:
    _patch(monkeypatch, context_ok=True)
    with pytest.raises(RuntimeError, match="wait set"):
        entry.main([])
