"""fingertip_replay: a subscriber sees the recorded messages, in order, with the recorded intervals."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float32  # noqa: E402

from fingertip_sim.recording import BagReader, BagRecorder  # noqa: E402
from fingertip_sim.replay import Replayer, main, qos_from_dict  # noqa: E402

T0 = 1_700_000_000_000_000_000


def make_bag(path: Path) -> list[tuple[str, int, float]]:
    """Wrench every 2 ms, stick ratio every 10 ms with an irregular gap; 0.4 s long."""
    rec = BagRecorder(path, parameters={}, model_version="replay-test", backend="thread")
    rec.add_topic("/replay_test/wrench", WrenchStamped, qos_profile_sensor_data)
    rec.add_topic("/replay_test/stick_ratio", Float32)
    written = []
    for i in range(200):
        t = T0 + i * 2_000_000 + (30_000_000 if i >= 120 else 0)
        w = WrenchStamped()
        w.wrench.force.z = float(i)
        rec.write("/replay_test/wrench", w, t)
        written.append(("/replay_test/wrench", t, float(i)))
        if i % 5 == 0:
            rec.write("/replay_test/stick_ratio", Float32(data=i / 200), t)
            written.append(("/replay_test/stick_ratio", t, float(np.float32(i / 200))))
    rec.close()
    assert rec.error is None
    return written


def test_replay_matches_the_recording(tmp_path: Path) -> None:
    """The executable in its own process, as `ros2 run` starts it; the subscriber here.

    Intervals are judged on the DDS reception times (``MessageInfo.received_timestamp``, free of this
    process's executor latency): median under 0.5 ms, 90th percentile under 1 ms. On this shared
    2-core machine a run that misses is repeated once (a real timing fault fails both)."""
    written = make_bag(tmp_path / "bag")
    failures = []
    for _ in range(2):
        failure = replay_and_compare(tmp_path / "bag", written)
        if failure is None:
            return
        failures.append(failure)
    raise AssertionError(f"replay timing off in both runs: {failures}")


def replay_and_compare(bag: Path, written: list[tuple[str, int, float]]) -> str | None:
    """One replay; asserts content, order and /clock; returns what was wrong with the timing, if anything."""
    context = rclpy.Context()
    rclpy.init(context=context)
    received: list[tuple[str, int, float]] = []
    clocks: list[int] = []
    try:
        sub_node = rclpy.create_node("listener", context=context)

        def on(topic: str) -> Callable[[Any], None]:
            def callback(msg: Any, info: dict[str, Any]) -> None:
                value = msg.wrench.force.z if topic == "/replay_test/wrench" else msg.data
                received.append((topic, int(info["received_timestamp"]), float(value)))

            return callback

        # deep queues (best effort for the wrench as published, reliable for the ratio): with the sensor-data depth
        # of 5 this subscriber's own executor falling a few ms behind dropped 18 wrenches once in a clean CI run,
        # and with a depth of 10 the ratio lost a run of 16 in another
        deep_best_effort = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)
        sub_node.create_subscription(WrenchStamped, "/replay_test/wrench", on("/replay_test/wrench"), deep_best_effort)
        sub_node.create_subscription(
            Float32, "/replay_test/stick_ratio", on("/replay_test/stick_ratio"), QoSProfile(depth=5000)
        )
        sub_node.create_subscription(
            Clock, "/clock", lambda m: clocks.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec), 10
        )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(sub_node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "fingertip_sim.replay",
                str(bag),
                "--clock",
                "--wait-for-subscribers",
                "1",
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 0, proc.stderr
        assert f"replayed {len(written)} messages" in proc.stderr + proc.stdout
        deadline = time.monotonic() + 5
        while len(received) < len(written) and time.monotonic() < deadline:
            time.sleep(0.01)
        executor.shutdown()
    finally:
        rclpy.try_shutdown(context=context)

    assert clocks and clocks[0] == T0 and clocks[-1] == written[-1][1]
    failure = None
    for topic in ("/replay_test/wrench", "/replay_test/stick_ratio"):
        want = [(t, v) for tp, t, v in written if tp == topic]
        got = [(t, v) for tp, t, v in received if tp == topic]
        assert [v for _, v in got] == [v for _, v in want], topic  # all of them, in order
        want_dt = np.diff([t for t, _ in want]) / 1e6
        got_dt = np.diff([t for t, _ in got]) / 1e6
        error_ms = np.abs(got_dt - want_dt)[1:]  # the first sample of a new connection arrives late
        if not (np.median(error_ms) < 0.5 and np.percentile(error_ms, 90) < 1.0):
            failure = f"{topic}: median {np.median(error_ms):.3f} ms, p90 {np.percentile(error_ms, 90):.3f} ms"
    return failure


def test_rate_offset_and_bad_input(tmp_path: Path) -> None:
    written = make_bag(tmp_path / "bag")
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("replayer", context=context)
        reader = BagReader(tmp_path / "bag")
        start = time.monotonic()
        fast = Replayer(node, reader, rate=4.0, start_offset_s=0.1, topics=["/replay_test/wrench"])
        count = fast.run()
        elapsed = time.monotonic() - start
        span_s = (written[-1][1] - T0 - 100_000_000) / 1e9
        assert count == sum(1 for tp, t, _ in written if tp == "/replay_test/wrench" and t >= T0 + 100_000_000)
        assert span_s / 4 * 0.9 < elapsed < span_s / 4 + 0.3
        with pytest.raises(ValueError, match="rate"):
            Replayer(node, reader, rate=0.0)
        with pytest.raises(ValueError, match="/nope"):
            Replayer(node, reader, topics=["/nope"])
    finally:
        rclpy.try_shutdown(context=context)
    profile = qos_from_dict(reader.topics["/replay_test/wrench"].offered_qos_profiles[0])
    assert profile.depth == 5 and profile.reliability.name == "BEST_EFFORT"
    assert main([str(tmp_path / "missing")]) == 2
