"""Python's cyclic garbage collections and how long they stop the process (for the node's /diagnostics).

A collection holds the GIL for its whole pass, so every Python thread, the physics loop included, waits for it:
a full (generation 2) pass over the node's ~260 000 start-up objects takes 66-105 ms on this machine, the size of
the rare stalls the surface node shows in bench/NODE_RATE.md. ``GcPauses`` times each collection through
``gc.callbacks`` (the interpreter calls it at the start and the end of every collection, in the collecting
thread), so the node can report them beside its step times instead of leaving a stall unexplained. (Measured
with it: each surface-node run had one such first full pass, 42-137 ms, in its window; the node now runs one
full collection before its clock starts, after which no run showed a full pass, and freezes what survives
it (``gc.freeze``), so that a later full pass does not scan it again.)
"""

from __future__ import annotations

import gc
import threading
import time
from typing import Any


class GcPauses:
    """Counts collections per generation and their pauses: the longest since the last ``take_window`` and in all.

    ``install`` adds it to ``gc.callbacks``, ``remove`` takes it out again; a collection is timed from its start
    to its end callback (a pass that starts while another thread's pass runs cannot happen: both hold the GIL).
    """

    def __init__(self) -> None:
        self.counts = [0, 0, 0]
        self.total_ns = 0
        self.max_ns = 0
        self._window_max_ns = 0
        self._window_max_generation = -1
        self._started = 0
        self._lock = threading.Lock()

    def __call__(self, phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            self._started = time.perf_counter_ns()
            return
        pause = time.perf_counter_ns() - self._started
        generation = int(info.get("generation", 2))
        with self._lock:
            self.counts[min(max(generation, 0), 2)] += 1
            self.total_ns += pause
            self.max_ns = max(self.max_ns, pause)
            if pause > self._window_max_ns:
                self._window_max_ns = pause
                self._window_max_generation = generation

    def install(self) -> GcPauses:
        if self not in gc.callbacks:
            gc.callbacks.append(self)
        return self

    def remove(self) -> None:
        while self in gc.callbacks:
            gc.callbacks.remove(self)

    def take_window(self) -> tuple[int, int]:
        """(longest pause [ns], its generation or -1) since the last call, and start a new window."""
        with self._lock:
            got = (self._window_max_ns, self._window_max_generation)
            self._window_max_ns = 0
            self._window_max_generation = -1
        return got
