"""``crane-twin replay``: recorded timing, /clock from the bag, options."""
import os
import re
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from crane_twin.bag import BagWriter  # noqa: E402

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"
T0_NS = 5_000_000_000  # bag time of the first message: 5 s of sim time
TOPICS = ("/crane/seat/imu", "/crane/feet/imu")


def _write_bag(path, n=300, period_ns=5_000_000, seed=2):
    """Two Imu topics at 200 Hz with jittered (seeded) log times, stamps = log times."""
    rng = np.random.default_rng(seed)
    times = T0_NS + np.arange(n) * period_ns + rng.integers(0, period_ns // 2, n)
    with BagWriter(path, {"case": "replay-test"}) as writer:
        for topic in TOPICS:
            writer.add_topic(topic, "sensor_msgs/msg/Imu")
        for k, t in enumerate(times.tolist()):
            for i, topic in enumerate(TOPICS):
                msg = Imu()
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t + i, 1_000_000_000)
                msg.linear_acceleration.z = float(k)
                writer.write(topic, serialize_message(msg), t + i)
    return times


class Listener:
    """Records the wall time each replayed message and /clock arrives."""

    def __init__(self):
        self.node = rclpy.create_node("replay_listener")
        self.arrivals = {topic: [] for topic in TOPICS}
        self.clock = []
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        for topic in TOPICS:
            self.node.create_subscription(Imu, topic, self._make_callback(topic), qos)
        self.node.create_subscription(Clock, "/clock", self._on_clock, 100)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _make_callback(self, topic):
        def callback(msg):
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            self.arrivals[topic].append((time.perf_counter(), stamp, msg.linear_acceleration.z))
        return callback

    def _on_clock(self, msg):
        self.clock.append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture(scope="module")
def ros():
    """rclpy in a ROS domain leased outside conftest's 20..99 (other test
    processes on this shared machine may draw the same one from their pid)."""
    from crane_twin.study.domains import lease_domain

    saved = os.environ["ROS_DOMAIN_ID"]
    with lease_domain(2) as domain:
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        rclpy.init()
        try:
            yield
        finally:
            rclpy.try_shutdown()
            os.environ["ROS_DOMAIN_ID"] = saved


def _replay(bag, *options, timeout=60):
    return subprocess.run([sys.executable, "-c", CLI, "replay", str(bag), "--wait-for-subscribers", "10", *options],
                          capture_output=True, text=True, timeout=timeout, env=dict(os.environ))


def _timing_error_ms(arrivals, rate=1.0):
    """Mean |(arrival - first arrival) - (stamp - first stamp)/rate| after removing the mean offset [ms]."""
    wall = np.array([a[0] for a in arrivals])
    stamps = np.array([a[1] for a in arrivals], dtype=np.int64)
    deviation = (wall - wall[0]) - (stamps - stamps[0]) * 1e-9 / rate
    return float(np.mean(np.abs(deviation - deviation.mean())) * 1e3)


@pytest.mark.wallclock  # asserts wall-clock timing: make test runs it after the parallel part, alone
def test_replay_keeps_the_recorded_timing_and_clock(ros, tmp_path, host_steal):
    times = _write_bag(tmp_path / "bag.mcap")
    listener = Listener()
    try:
        result = _replay(tmp_path / "bag.mcap", "--clock-hz", "50")
        time.sleep(0.3)
    finally:
        listener.close()
    assert result.returncode == 0, result.stderr
    assert "replayed 600 messages on 2 topic(s)" in result.stdout
    # The replay's own account: mean delay of each publish call after its
    # scheduled time (includes the preceding publish of the same instant).
    lateness_ms = float(re.search(r"mean lateness ([0-9.]+) ms", result.stdout).group(1))
    print(f"publisher: mean lateness {lateness_ms:.3f} ms")
    arrivals = []
    for topic in TOPICS:
        got = listener.arrivals[topic]
        assert [a[2] for a in got] == [float(k) for k in range(len(times))]  # all, in order
        arrivals += got
    # As a subscriber in another process sees it (DDS delivery and this
    # Python executor's scheduling included), over both topics.
    arrivals.sort(key=lambda a: a[1])
    error = _timing_error_ms(arrivals)
    print(f"mean arrival timing error {error:.3f} ms over {len(arrivals)} messages")
    host_steal.check(error < 1.0, f"mean timing error {error:.3f} ms")
    clock = np.array(listener.clock)
    # /clock follows the bag's time: starts at its first log time, rises
    # monotonically at 50 Hz of bag time, ends within one tick of its last.
    assert clock[0] == times[0]
    assert np.all(np.diff(clock) > 0)
    assert times[-1] - 20_000_000 <= clock[-1] <= times[-1] + 1
    assert len(clock) == pytest.approx((times[-1] - times[0]) / 20e6 + 1, abs=2)


@pytest.mark.wallclock  # asserts wall-clock timing: make test runs it after the parallel part, alone
def test_rate_and_start_offset(ros, tmp_path, host_steal):
    times = _write_bag(tmp_path / "bag.mcap", n=200)
    listener = Listener()
    try:
        t0 = time.perf_counter()
        result = _replay(tmp_path / "bag.mcap", "--rate", "2", "--start-offset", "0.5", "--topic", TOPICS[0])
        time.sleep(0.3)
    finally:
        listener.close()
    assert result.returncode == 0, result.stderr
    got = listener.arrivals[TOPICS[0]]
    assert not listener.arrivals[TOPICS[1]]  # only the chosen topic
    kept = times[times - times[0] >= 500_000_000]
    assert [a[1] for a in got] == kept.tolist()
    error = _timing_error_ms(got, rate=2.0)
    host_steal.check(error < 1.0, f"mean timing error {error:.3f} ms")
    # 0.5 s of the 1 s bag at twice the speed: the playing took about 0.25 s.
    assert got[-1][0] - got[0][0] == pytest.approx((kept[-1] - kept[0]) * 1e-9 / 2, abs=0.01)
    assert time.perf_counter() - t0 > 0.25


def test_bad_options_and_missing_topic_are_user_errors(ros, tmp_path):
    _write_bag(tmp_path / "bag.mcap", n=10)
    result = _replay(tmp_path / "bag.mcap", "--rate", "0")
    assert result.returncode == 2 and "--rate: 0 is out of range; allowed [0.001, 1000]" in result.stderr
    result = _replay(tmp_path / "bag.mcap", "--topic", "/nope")
    assert result.returncode == 2 and "/crane/seat/imu" in result.stderr and "Traceback" not in result.stderr


def test_loop_repeats_until_interrupted(ros, tmp_path):
    import signal

    _write_bag(tmp_path / "bag.mcap", n=40)  # 0.2 s per pass
    listener = Listener()
    try:
        proc = subprocess.Popen([sys.executable, "-c", CLI, "replay", str(tmp_path / "bag.mcap"), "--loop",
                                 "--topic", TOPICS[0], "--wait-for-subscribers", "10"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 30
        while len(listener.arrivals[TOPICS[0]]) < 100 and time.monotonic() < deadline:
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        listener.close()
    assert proc.returncode == 0, err
    assert "(interrupted by SIGINT)" in out
    values = [a[2] for a in listener.arrivals[TOPICS[0]]]
    assert len(values) >= 100
    assert values[:80] == [float(k % 40) for k in range(80)]  # pass after pass, from the start


def test_replay_offers_the_recorded_durability_and_reliability(ros, tmp_path):
    """A latched (transient-local) topic stays latched on replay, as with rosbag2 play."""
    from rclpy.qos import DurabilityPolicy

    from crane_twin.bag.rosbag2_meta import qos_profiles_yaml
    from crane_twin.nodes.replay import ReplayNode

    bag = tmp_path / "latched.mcap"
    with BagWriter(bag, {"case": "replay-qos"}) as writer:
        writer.add_topic("/latched", "sensor_msgs/msg/Imu",
                         qos_profiles_yaml([{"durability": "transient_local"}]))
        writer.add_topic("/sensor", "sensor_msgs/msg/Imu", qos_profiles_yaml([{"reliability": "best_effort"}]))
        writer.write("/latched", serialize_message(Imu()), T0_NS)
        writer.write("/sensor", serialize_message(Imu()), T0_NS)
    node = ReplayNode(bag)
    try:
        latched = node.topic_publishers["/latched"].qos_profile
        sensor = node.topic_publishers["/sensor"].qos_profile
        assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert latched.reliability == ReliabilityPolicy.RELIABLE
        assert sensor.durability == DurabilityPolicy.VOLATILE
        assert sensor.reliability == ReliabilityPolicy.BEST_EFFORT
    finally:
        node.destroy_node()


def test_a_missed_timing_bound_is_skipped_only_while_the_host_gives_its_cpu_away(host_steal, monkeypatch):
    """The wall-clock tests' check: asserted on a healthy host, skipped (saying why) under steal."""
    host_steal.check(True, "met")
    monkeypatch.setattr(host_steal, "share", lambda: 0.0)
    with pytest.raises(pytest.fail.Exception, match="bound missed"):
        host_steal.check(False, "bound missed")
    monkeypatch.setattr(host_steal, "share", lambda: 0.1)
    with pytest.raises(pytest.skip.Exception, match="10.0 % of the CPU time to other guests"):
        host_steal.check(False, "bound missed")
    assert 0.0 <= type(host_steal)().share() <= 1.0
