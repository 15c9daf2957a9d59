"""When the physics loop may start its next step: simulated time paced against the wall clock.

``Pacer(period_ns, real_time_factor)`` is the loop's clock, without ROS. After every step the loop calls
``wait()``:

- at a factor ``f > 0`` step ``k`` (counted from the anchor) is due at ``anchor + k * period_ns / f`` on the
  monotonic clock: the pacer sleeps until then. A step that ends after its deadline is an overrun; the
  next steps then run without sleeping to catch up, and once the loop is more than ``catch_up_limit_ns``
  of wall time behind it gives up and re-anchors (both counted). ``f = 1`` is real time, the node's
  behaviour before the factor existed;
- at ``f = 0`` nothing is due: the loop runs as fast as the model allows, but every ``yield_interval_ns``
  of wall time the pacer sleeps ``yield_ns``, so that the executor threads (services, parameters) and the
  recorder's thread get the GIL (a ``sleep(0)`` hands it over too rarely: the releasing thread usually takes
  it straight back). bench/SIM_TIME.md measures what that costs and what it buys.

Deadlines are computed from the anchor, not accumulated, so a non-integer ``period_ns / f`` does not drift.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable

CATCH_UP_LIMIT_NS = 100_000_000  # further behind than this (wall time), re-anchor instead of racing to catch up
YIELD_INTERVAL_NS = 2_000_000  # factor 0: hand the GIL over at least this often (wall time)
YIELD_NS = 50_000  # factor 0: for this long; a waiting thread needs ~10-50 us to wake and take the GIL
MAX_FACTOR = 1000.0  # above it pacing means nothing at any rate the node accepts: use 0


class Pacer:
    """The physics loop's wall-clock pacing at ``real_time_factor`` (module docstring).

    ``clock`` (monotonic ns) and ``sleep`` (seconds) are injectable so the pacing is testable without waiting.
    """

    def __init__(
        self,
        period_ns: int,
        real_time_factor: float,
        *,
        clock: Callable[[], int] = time.monotonic_ns,
        sleep: Callable[[float], None] = time.sleep,
        catch_up_limit_ns: int = CATCH_UP_LIMIT_NS,
        yield_interval_ns: int = YIELD_INTERVAL_NS,
        yield_ns: int = YIELD_NS,
    ) -> None:
        if period_ns <= 0:
            raise ValueError(f"period_ns = {period_ns} must be > 0")
        if not (math.isfinite(real_time_factor) and 0.0 <= real_time_factor <= MAX_FACTOR):
            raise ValueError(f"real_time_factor = {real_time_factor!r} must be >= 0 and <= {MAX_FACTOR:g}")
        self.period_ns = int(period_ns)
        self.factor = float(real_time_factor)
        self._clock = clock
        self._sleep = sleep
        self._catch_up_limit_ns = int(catch_up_limit_ns)
        self._yield_interval_ns = int(yield_interval_ns)
        self._yield_s = yield_ns * 1e-9
        self.overruns = 0  # steps that ended after their deadline (paced factors only)
        self.reanchors = 0  # times the loop fell more than catch_up_limit_ns behind and started afresh
        self.yields = 0  # factor 0: GIL hand-overs
        self.started_ns = 0  # monotonic time of start()
        self._anchor_ns = 0
        self._k = 0  # steps since the anchor
        self._next_yield_ns = 0

    @property
    def paced(self) -> bool:
        """False at factor 0 (as fast as possible)."""
        return self.factor > 0.0

    @property
    def real_time(self) -> bool:
        """True at factor 1: simulated time follows the wall clock."""
        return self.factor == 1.0

    def start(self) -> None:
        """Anchor the pacing now (just before the first step)."""
        self.started_ns = self._anchor_ns = self._clock()
        self._next_yield_ns = self.started_ns + self._yield_interval_ns
        self._k = 0

    def elapsed_ns(self) -> int:
        """Wall time since ``start()``."""
        return self._clock() - self.started_ns

    def resume(self) -> None:
        """After a deliberate pause between steps (the loop let the recorder catch up): pace on from now, so the
        pause counts as neither an overrun nor a reason to race."""
        self._anchor_ns, self._k = self._clock(), 0

    def wait(self) -> None:
        """After a step: sleep until the next one is due (paced), or now and then hand the GIL over (factor 0)."""
        now = self._clock()
        if not self.paced:
            if now >= self._next_yield_ns:
                self.yields += 1
                self._sleep(self._yield_s)
                self._next_yield_ns = self._clock() + self._yield_interval_ns
            return
        self._k += 1
        deadline = self._anchor_ns + round(self._k * self.period_ns / self.factor)
        if now > deadline:
            self.overruns += 1
            if now - deadline > self._catch_up_limit_ns:
                self.reanchors += 1
                self._anchor_ns, self._k = now, 0
        else:
            self._sleep((deadline - now) * 1e-9)


def raise_thread_priority(priority: int) -> str:
    """Put the calling thread under SCHED_FIFO at ``priority`` (1-99), so that it preempts ordinary processes when
    its sleep ends; "" when done, else why not (no permission, not Linux). 0 leaves the thread as it is."""
    if priority <= 0:
        return ""
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_FIFO is not available on this system"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: this thread (Linux: a task each)
    except PermissionError:
        return "not permitted: it needs CAP_SYS_NICE or an rtprio limit (ulimit -r) of at least the priority"
    except OSError as e:
        return f"refused by the system: {e}"
    return ""


def normal_thread_priority() -> None:
    """Put the calling thread back under the normal scheduler (a thread started by a SCHED_FIFO one inherits it)."""
    if hasattr(os, "sched_setscheduler"):
        with contextlib.suppress(OSError):  # lowering is always permitted on Linux
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
