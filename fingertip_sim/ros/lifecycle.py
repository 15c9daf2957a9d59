"""Process life of ``fingertip_node``: SIGINT and SIGTERM end it with status 0 at any moment, within a second.

``run_node`` is the executable's entry point (``run_hand`` that of ``fingertip_hand``). Before the node's
imports (numpy, numba, rclpy: ~0.5 s) it installs Python handlers for both signals and points
``signal.set_wakeup_fd`` at a pipe that a watcher thread reads. Python's C-level handler writes the signal
number there from whichever thread the kernel picked, so the watcher wakes at once whatever the main thread
is doing: importing, building the model, or waiting in ``rcl_wait``, where a Python-level handler would only
run once the wait returned (a parameter change to the ``seed`` tier answers after ~20 s). Masking the
signals and ``sigwait`` would not do: multiprocessing's resource tracker, started with a recording, unblocks
SIGINT/SIGTERM in the main thread after its spawn. The watcher then

1. runs the registered finalisers (the node's: stop the physics thread, finalise a recording) on a helper
   thread for at most ``FINALISE_TIMEOUT_S``;
2. shuts rclpy's context down, so the node leaves the ROS graph at once;
3. ends the process with ``os._exit``, status 0 (or the status ``main`` already returned).

``os._exit`` is what abandons a model swap in progress: a regular interpreter exit joins the executor's
worker threads, and the one building the new model would hold the exit for as long as the build takes.
rclpy's own signal handlers are not installed (``rclpy.signals.SignalHandlerOptions.NO``); this module
replaces them.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import types
from collections.abc import Callable
from typing import NoReturn

SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM})
FINALISE_TIMEOUT_S = 0.7  # the goal is an exit within 1 s of the signal; the finalisers get most of it

_finalisers: list[Callable[[], None]] = []
_lock = threading.Lock()
_signalled = threading.Event()
_watcher: threading.Thread | None = None
_exit_code = 0
_program = "fingertip_node"  # what the shutdown's messages are prefixed with


def installed() -> bool:
    """True once ``install`` has taken SIGINT and SIGTERM in this process."""
    return _watcher is not None


def signalled() -> bool:
    """True once a SIGINT or SIGTERM has started the shutdown."""
    return _signalled.is_set()


def install(program: str = "fingertip_node") -> None:
    """Take SIGINT and SIGTERM on a watcher thread (idempotent). Call on the main thread."""
    global _watcher, _program
    _program = program
    if _watcher is not None:
        return
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)  # written from a C signal handler: it must never block
    signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    for sig in SIGNALS:
        signal.signal(sig, _ignore)  # the watcher acts; no KeyboardInterrupt, no default kill (status 143)
    _watcher = threading.Thread(target=_watch, args=(read_fd,), name="fingertip-signals", daemon=True)
    _watcher.start()


def add_finaliser(fn: Callable[[], None]) -> None:
    """Run ``fn`` on a signal, before rclpy shuts down (the last added runs first); it must finish promptly."""
    with _lock:
        _finalisers.append(fn)


def remove_finaliser(fn: Callable[[], None]) -> None:
    with _lock, contextlib.suppress(ValueError):
        _finalisers.remove(fn)


def set_exit_code(code: int) -> None:
    """The status a signal that comes after the node's own end exits with (the node's, not 0)."""
    global _exit_code
    _exit_code = code


def wait_for_exit() -> NoReturn:
    """Block until the watcher ends the process (call once ``signalled()``)."""
    while True:
        threading.Event().wait(3600.0)


def _ignore(_sig: int, _frame: types.FrameType | None) -> None:
    """The Python-level handler: the watcher has already been woken through the wakeup fd."""


def _watch(read_fd: int) -> None:
    while True:
        data = os.read(read_fd, 64)  # blocks without the GIL; one byte per signal, its number
        sig = next((b for b in data if b in SIGNALS), None)
        if sig is not None:
            break
    _signalled.set()
    _say(f"{_program}: {signal.Signals(sig).name}, shutting down")
    helper = threading.Thread(target=_finalise, name="fingertip-finalise", daemon=True)
    helper.start()
    helper.join(FINALISE_TIMEOUT_S)
    if helper.is_alive():
        _say(f"{_program}: shutdown did not finish within {FINALISE_TIMEOUT_S:g} s; exiting anyway")
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(_exit_code)


def _finalise() -> None:
    with _lock:
        finalisers = list(reversed(_finalisers))
    for fn in finalisers:
        try:
            fn()
        except Exception as e:  # one failing finaliser must not keep the next from running
            _say(f"{_program}: during shutdown: {type(e).__name__}: {e}")
    rclpy = sys.modules.get("rclpy")  # not imported yet: nothing to shut down
    if rclpy is not None:
        with contextlib.suppress(Exception):
            rclpy.try_shutdown()


def _say(text: str) -> None:
    with contextlib.suppress(Exception):
        print(text, file=sys.stderr, flush=True)


def run_node() -> None:
    """Entry point of ``fingertip_node``: the signals are taken first, then the node's heavy imports run."""
    install()
    from fingertip_sim.ros.entry import main

    _exit_with(main())


def run_hand() -> None:
    """Entry point of ``fingertip_hand`` (fingertip_sim.ros.hand), the same way."""
    install("fingertip_hand")
    from fingertip_sim.ros.hand import main

    _exit_with(main())


def _exit_with(code: int) -> NoReturn:
    set_exit_code(code)
    if signalled():
        wait_for_exit()  # the watcher is finalising and ends the process
    sys.exit(code)
