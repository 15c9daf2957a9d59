"""Where the physics thread's time goes, phase by phase: one ``time.perf_counter_ns`` mark per phase boundary.

The loop writes its marks into ``marks`` (one row, reused every step; ``Pipeline.step`` writes the stage, model
and health-check ones into its own ``Pipeline.marks``, which ``end_step`` copies in) and ``end_step`` copies
the row into a ring of the last ``capacity`` steps. Nothing is computed per step: ``summary`` turns the rows of
a diagnostics window into each phase's mean and median with numpy, once per window. A mark costs one clock read
and one store into an ``array`` (no Python object is kept, so the collector has nothing more to walk);
bench/NODE_OVERHEAD.md measures what the marks cost a step.

A row's marks, in the order the loop writes them (``phase = mark[i + 1] - mark[i]``):

=====  ============================================================================================
index  written
=====  ============================================================================================
0      at the top of the loop
1      before ``Pipeline.step``: commands taken and applied, queued requests, the scene (``commands``)
2-4    in ``Pipeline.step``: after the stage (``stage``), the model (``model``), its health check (``health``)
5      after ``Pipeline.step`` returned: the loadcell sample, the cloud's schedule (``loadcell``)
6      after the fault and notice checks (``bookkeeping``)
7      after ``/clock`` (``clock``)
8      after filling ``~/wrench``, ``~/contact/stick_ratio``, ``~/contact/phase`` (and, while recording, writing
       them) (``fill``)
9      after filling ``~/contact/nodes`` when due (``cloud``)
10     after sending the step's messages in one burst (``publish``)
11     after ``/tf`` and ``~/joint_states`` (``tf``)
12     after ``/diagnostics`` (``diagnostics``)
13     at the end of the step, before the pacer's wait (``bookkeeping``: the step's time, the duration check)
=====  ============================================================================================
"""

from __future__ import annotations

from array import array
from typing import Any

import numpy as np

WIDTH = 14  # marks per row
PIPELINE_MARKS = slice(2, 5)  # where Pipeline.marks go in a row
# phase -> the (start, end) mark pairs whose differences it sums
PHASES: dict[str, tuple[tuple[int, int], ...]] = {
    "commands": ((0, 1),),
    "stage": ((1, 2),),
    "model": ((2, 3),),
    "health": ((3, 4),),
    "loadcell": ((4, 5),),
    "clock": ((6, 7),),
    "fill": ((7, 8),),
    "cloud": ((8, 9),),
    "publish": ((9, 10),),
    "tf": ((10, 11),),
    "diagnostics": ((11, 12),),
    "bookkeeping": ((5, 6), (12, 13)),
    "total": ((0, 13),),
}
MODEL = list(PHASES).index("model")
PUBLISH_END = PHASES["publish"][0][1]  # the mark that ends the publish phase
CAPACITY = 8192  # steps kept: a diagnostics window at up to 8 kHz and 1 Hz


class StepProfile:
    """A ring of per-step marks and their per-window summary (module docstring)."""

    def __init__(self, capacity: int = CAPACITY) -> None:
        self.capacity = int(capacity)
        self.marks = array("q", bytes(8 * WIDTH))
        self._ring = array("q", bytes(8 * WIDTH * self.capacity))
        self.rows = 0  # rows written since the start
        self._window_start = 0

    def end_step(self, pipeline_marks: array[int]) -> None:
        """File this step's row (``marks`` with the pipeline's marks copied in) in the ring."""
        marks = self.marks
        marks[PIPELINE_MARKS] = pipeline_marks
        base = (self.rows % self.capacity) * WIDTH
        self._ring[base : base + WIDTH] = marks
        self.rows += 1

    def extend_last(self, mark: int, ns: int) -> None:
        """The last filed step's phase that ends at ``mark`` took ``ns`` more: its later marks move by ``ns`` (a hand
        sends its fingers' messages after all their steps)."""
        if self.rows == 0:
            return
        base = ((self.rows - 1) % self.capacity) * WIDTH
        ring = self._ring
        for i in range(base + mark, base + WIDTH):
            ring[i] += ns

    def summary(self) -> tuple[int, dict[str, tuple[float, float]]]:
        """(steps summarised, {phase: (mean, median) [us]}) over the steps since the last call (at most the last
        ``capacity``); "overhead" is every phase but the model. Starts the next window."""
        start, end = max(self._window_start, self.rows - self.capacity), self.rows
        self._window_start = end
        n = end - start
        if n <= 0:
            return 0, {}
        ring = np.frombuffer(self._ring, dtype=np.int64).reshape(self.capacity, WIDTH)
        first, last = start % self.capacity, (end - 1) % self.capacity
        rows = ring[first : last + 1] if first <= last else np.concatenate((ring[first:], ring[: last + 1]))
        columns: list[Any] = [sum(rows[:, b] - rows[:, a] for a, b in pairs) for pairs in PHASES.values()]
        columns.append(columns[-1] - columns[MODEL])  # overhead: the total but the model
        # one median call for every phase: a call per phase costs several times more
        table = np.column_stack(columns)
        means, medians = table.mean(axis=0) * 1e-3, np.median(table, axis=0) * 1e-3
        return n, {name: (float(means[i]), float(medians[i])) for i, name in enumerate((*PHASES, "overhead"))}
