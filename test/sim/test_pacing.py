"""The physics loop's pacing (fingertip_sim.sim.pacing.Pacer) on a fake clock: deadlines, overruns, yields."""

from __future__ import annotations

import math
import os

import pytest

from fingertip_sim.sim import pacing
from fingertip_sim.sim.pacing import MAX_FACTOR, Pacer, raise_thread_priority

PERIOD = 1_000_000  # ns: 1 kHz


class FakeClock:
    """A monotonic clock that advances only when told to or when slept on."""

    def __init__(self) -> None:
        self.now = 10_000_000_000
        self.sleeps: list[int] = []

    def __call__(self) -> int:
        return self.now

    def sleep(self, seconds: float) -> None:
        ns = round(seconds * 1e9)
        self.sleeps.append(ns)
        self.now += ns


def pacer(factor: float, clock: FakeClock, **kwargs: int) -> Pacer:
    p = Pacer(PERIOD, factor, clock=clock, sleep=clock.sleep, **kwargs)
    p.start()
    return p


@pytest.mark.parametrize("factor", [1.0, 2.0, 0.5, 3.0])
def test_steps_are_due_at_k_period_over_factor(factor: float) -> None:
    clock = FakeClock()
    p = pacer(factor, clock)
    start = clock.now
    for k in range(1, 1001):
        clock.now += 100_000  # each step computes for 0.1 ms, less than any period here
        p.wait()
        assert clock.now == start + round(k * PERIOD / factor)
    assert p.overruns == 0 and p.reanchors == 0 and p.yields == 0


def test_an_overrun_is_caught_up_without_sleeping() -> None:
    clock = FakeClock()
    p = pacer(1.0, clock)
    start = clock.now
    clock.now += 3 * PERIOD + 500_000  # step 1 takes 3.5 periods
    p.wait()
    assert p.overruns == 1 and clock.sleeps == []
    for _ in range(3):  # steps 2 and 3 are late too; step 4 is due at 4 periods, after 3.5
        p.wait()
    assert p.overruns == 3
    assert clock.now == start + 4 * PERIOD and clock.sleeps == [500_000]


def test_falling_too_far_behind_re_anchors() -> None:
    clock = FakeClock()
    p = pacer(2.0, clock, catch_up_limit_ns=10 * PERIOD)
    clock.now += 20 * PERIOD
    p.wait()
    assert (p.overruns, p.reanchors) == (1, 1)
    anchor = clock.now
    p.wait()  # the next step is due one wall period (period / factor) after the new anchor
    assert clock.now == anchor + PERIOD // 2


def test_factor_zero_never_waits_but_hands_the_gil_over() -> None:
    clock = FakeClock()
    p = pacer(0.0, clock, yield_interval_ns=2_000_000, yield_ns=50_000)
    for _ in range(1000):
        clock.now += 20_000  # 20 us a step: 50 steps per yield interval
        p.wait()
    assert p.overruns == 0 and p.reanchors == 0
    assert set(clock.sleeps) == {50_000}
    # one after every 2 ms of steps (the yield itself does not count towards the next): 20 ms of steps, 10 yields
    assert p.yields == len(clock.sleeps) == 10
    assert not p.paced and not p.real_time


@pytest.mark.parametrize("factor", [-1.0, math.nan, math.inf, MAX_FACTOR * 2])
def test_bad_factors_are_refused(factor: float) -> None:
    with pytest.raises(ValueError, match="real_time_factor"):
        Pacer(PERIOD, factor)


def test_a_deliberate_pause_is_neither_an_overrun_nor_a_race() -> None:
    clock = FakeClock()
    pacer = Pacer(1_000_000, 1.0, clock=clock, sleep=clock.sleep)
    pacer.start()
    pacer.wait()  # step 1 due at 1 ms
    clock.now += 50_000_000  # the loop waited 50 ms for the recorder
    pacer.resume()
    pacer.wait()
    assert pacer.overruns == 0 and pacer.reanchors == 0
    assert clock.sleeps[-1] == 1_000_000  # paced a period on from the pause's end, not raced to catch up


def test_thread_priority_asks_for_sched_fifo_and_says_why_not(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[int, int, int]] = []

    def grant(pid: int, policy: int, param: os.sched_param) -> None:
        calls.append((pid, policy, param.sched_priority))

    def refuse(pid: int, policy: int, param: os.sched_param) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(pacing.os, "sched_setscheduler", grant, raising=False)
    assert raise_thread_priority(0) == "" and calls == []  # 0 leaves the thread alone
    assert raise_thread_priority(40) == "" and calls == [(0, os.SCHED_FIFO, 40)]  # pid 0: the calling thread
    monkeypatch.setattr(pacing.os, "sched_setscheduler", refuse, raising=False)
    assert "CAP_SYS_NICE" in raise_thread_priority(40)
