"""The step profile's bookkeeping on synthetic marks (no clock, no ROS)."""

from __future__ import annotations

from array import array

from fingertip_sim.ros.step_profile import PHASES, WIDTH, StepProfile


def _step(profile: StepProfile, start: int, spans: list[int]) -> None:
    """One step whose phase ``i`` takes ``spans[i]`` ns; the pipeline's marks come through ``end_step``."""
    t = start
    row = [t]
    for d in spans:
        t += d
        row.append(t)
    profile.marks[:] = array("q", row)
    pipeline = array("q", row[2:5])
    profile.marks[2:5] = array("q", [0, 0, 0])  # end_step must copy these in
    profile.end_step(pipeline)


def test_summary_gives_each_phase_its_mean_and_median() -> None:
    profile = StepProfile(capacity=8)
    for i in range(5):
        _step(profile, 1_000_000 * i, [1000 * (j + 1) + (i * 10 if j == 2 else 0) for j in range(WIDTH - 1)])
    n, phases = profile.summary()
    assert n == 5
    assert phases["commands"] == (1.0, 1.0)
    assert phases["model"] == (3.02, 3.02)  # 3000 + 0, 10, 20, 30, 40 ns
    assert phases["bookkeeping"] == (6.0 + 13.0, 6.0 + 13.0)
    total = sum(1000 * (j + 1) for j in range(WIDTH - 1)) * 1e-3
    assert abs(phases["total"][0] - (total + 0.02)) < 1e-9
    assert abs(phases["overhead"][0] - (total - 3.0)) < 1e-9
    assert set(phases) == {*PHASES, "overhead"}


def test_windows_are_consecutive_and_the_ring_keeps_the_last_steps() -> None:
    profile = StepProfile(capacity=4)
    for i in range(3):
        _step(profile, 100 * i, [1] * (WIDTH - 1))
    assert profile.summary()[0] == 3
    assert profile.summary() == (0, {})
    for i in range(6):  # wraps: only the last 4 are kept
        _step(profile, 100 * i, [2 if i >= 2 else 1] * (WIDTH - 1))
    n, phases = profile.summary()
    assert n == 4
    assert phases["stage"] == (0.002, 0.002)


def test_a_deferred_send_lengthens_the_last_steps_publish_phase_only() -> None:
    """A hand sends a finger's messages after all fingers' steps: ``extend_last`` books that time to the finger's
    last step, in its publish phase and its total, and leaves earlier steps as they were."""
    from fingertip_sim.ros.step_profile import PUBLISH_END

    profile = StepProfile(capacity=4)
    for i in range(2):
        _step(profile, 1_000_000 * i, [1000] * (WIDTH - 1))
    profile.extend_last(PUBLISH_END, 5000)
    _, phases = profile.summary()
    assert phases["publish"] == (3.5, 3.5)  # 1 us, then 1 + 5 us
    assert phases["tf"] == (1.0, 1.0)
    assert phases["total"][0] == (13.0 + 18.0) / 2
    assert StepProfile().extend_last(PUBLISH_END, 5000) is None  # nothing filed yet: nothing to extend
