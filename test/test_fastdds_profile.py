"""The Fast DDS profile `crane-twin run` gives its nodes: reliable samples are acknowledged as they
stream, not every 3 s (Fast DDS's default heartbeat period)."""
import json
import subprocess
import sys
import threading
import xml.etree.ElementTree as ET

import pytest

from crane_twin.cli.run import FASTDDS_PROFILE, child_env
from crane_twin.share import share_file

NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
TOPIC = "/profile_test/acked"

#: A reliable keep-all writer (the twin's stream QoS) publishes ten messages, ten times, and
#: reports how long each batch took to be acknowledged by the subscriber [s].
PUBLISHER = r'''
import json, time, rclpy
from rclpy.duration import Duration
from std_msgs.msg import String
from crane_twin.nodes.qos import STREAM_QOS
rclpy.init()
node = rclpy.create_node("profile_test_publisher")
pub = node.create_publisher(String, "TOPIC", STREAM_QOS)
t_end = time.monotonic() + 20
while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
    time.sleep(0.01)
time.sleep(0.3)
waits = []
for _ in range(10):
    for _ in range(10):
        pub.publish(String(data="x"))
    t0 = time.monotonic()
    acked = pub.wait_for_all_acked(Duration(seconds=5))
    waits.append(time.monotonic() - t0 if acked else None)
    time.sleep(0.05)
print(json.dumps(waits))
'''.replace("TOPIC", TOPIC)


def test_the_profile_names_the_default_writer_heartbeat_and_the_participant_announcements():
    root = ET.parse(share_file(FASTDDS_PROFILE)).getroot()
    writer = root.find("p:data_writer[@is_default_profile='true']", NS)
    period = writer.find("p:times/p:heartbeatPeriod", NS)
    assert int(period.find("p:sec", NS).text) + int(period.find("p:nanosec", NS).text) * 1e-9 == 0.1
    participant = root.find("p:participant[@is_default_profile='true']", NS)
    lease = participant.find("p:rtps/p:builtin/p:discovery_config/p:leaseAnnouncement", NS)
    assert int(lease.find("p:nanosec", NS).text) == 250_000_000


@pytest.mark.wallclock  # a bound on wall time (loose: ~0.1 s against 0.5): after the parallel part, alone
def test_a_nodes_reliable_samples_are_acknowledged_within_a_fraction_of_a_second(context, tmp_path, monkeypatch):
    """Fast DDS's readers acknowledge only when a heartbeat asks; at its default period, 3 s, each
    batch waited 2.6-3.0 s for its acknowledgement here (and a keep-all writer held 3 s of samples).
    With the nodes' profile, ~0.1 s."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import String

    from crane_twin.nodes.qos import STREAM_QOS
    node = Node("profile_test_subscriber", context=context)
    node.create_subscription(String, TOPIC, lambda _msg: None, STREAM_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    # The profile crane-twin run gives, not one the developer's shell may name.
    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    monkeypatch.delenv("FASTDDS_DEFAULT_PROFILES_FILE", raising=False)
    env = child_env(tmp_path)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(tmp_path / "fastdds_profile.xml")
    try:
        done = subprocess.run([sys.executable, "-c", PUBLISHER], env=env, capture_output=True, text=True,
                              timeout=120)  # the script's own bound: 20 s to match, 10 x 5 s
    finally:
        stop.set()
        spinner.join()
        node.destroy_node()
    assert done.returncode == 0, done.stderr[-2000:]
    waits = json.loads(done.stdout.strip().splitlines()[-1])
    assert None not in waits, waits
    assert sorted(waits)[len(waits) // 2] < 0.5 and max(waits) < 1.5, waits
