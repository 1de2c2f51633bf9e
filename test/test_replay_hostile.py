"""``crane-twin replay`` on bag-controlled fields it must not trust.

Schema names and QoS text come from the file: only a valid ``pkg/msg/Type``
of an installed interface package is ever imported; anything else is an
unsupported topic (warning, exit 1), or an error naming it when asked for by
``--topic``.
"""
import os
import subprocess
import sys
import time

import pytest

pytest.importorskip("rclpy")
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from crane_twin.errors import BagError  # noqa: E402
from crane_twin.nodes.msgtypes import message_class  # noqa: E402

CLI = "import sys; from crane_twin.cli import main; sys.exit(main())"


@pytest.mark.parametrize("name", ["../x/msg/Imu", "", "os/msg/Path", "antigravity/msg/X", "sensor_msgs/msg/_imu",
                                  "sensor_msgs/msg/Nope", "sensor_msgs/srv/SetCameraInfo", "Sensor_msgs/msg/Imu",
                                  "sensor_msgs/msg/Imu\n", "crane_twin/msg/Imu"])
def test_only_installed_interface_types_are_imported(name):
    with pytest.raises(BagError, match="cannot replay type"):
        message_class(name)


def test_valid_names_give_the_generated_class():
    assert message_class("sensor_msgs/msg/Imu") is Imu
    assert message_class("sensor_msgs/Imu") is Imu


@pytest.fixture
def hostile_bag(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "hostile.mcap"
    data = serialize_message(Imu())
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="test")
        imu = writer.register_schema("sensor_msgs/msg/Imu", "ros2msg", b"")
        evil = writer.register_schema("../x/msg/Imu", "ros2msg", b"")
        foreign = writer.register_schema("os/msg/Path", "ros2msg", b"")
        channels = [writer.register_channel("/good", "cdr", imu, {"offered_qos_profiles": "[1, 2]"}),
                    writer.register_channel("/evil", "cdr", evil, {}),
                    writer.register_channel("/noschema", "cdr", 0, {}),
                    writer.register_channel("/foreign", "cdr", foreign, {"offered_qos_profiles": "- 3\n"})]
        for k in range(5):
            for channel in channels:
                writer.add_message(channel, 1_000_000_000 + k * 1_000_000, data, 1_000_000_000 + k * 1_000_000)
        writer.finish()
    return path


def _replay(bag, *options):
    return subprocess.run([sys.executable, "-c", CLI, "replay", str(bag), "--rate", "10", *options],
                          capture_output=True, text=True, timeout=60, env=dict(os.environ))


def test_untrusted_topics_are_skipped_with_a_warning(hostile_bag):
    proc = _replay(hostile_bag)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "replayed 5 messages on 1 topic(s)" in proc.stdout
    for topic in ("/evil", "/noschema"):  # names that are no message type: never imported, a warning
        assert f"warning: {topic} not replayed: cannot replay type" in proc.stderr
    # A well-formed name of a package that is no installed interface package is
    # not imported either; like tf2_msgs in a pip-only set-up it is only noted.
    assert "note: not published on ROS (no Python interface installed): /foreign (os/msg/Path)" in proc.stderr
    assert "/good: offered_qos_profiles '[1, 2]' is not a list of QoS profiles" in proc.stderr


def test_an_untrusted_topic_asked_for_is_one_error_line(hostile_bag):
    proc = _replay(hostile_bag, "--topic", "/evil")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "crane-twin replay: error: cannot replay type '../x/msg/Imu': not a ROS 2 message type name of the "
        "form pkg/msg/Type (lower-case package, CamelCase type)"]


def test_every_unusable_qos_is_replaced_with_a_warning(tmp_path):
    """Whatever makes a bag's QoS unusable (nested 100 000 deep, no policy, not YAML), replay says it
    replaced them (issue 18), in bounded time; a blank one says nothing and an old int one is read."""
    from mcap.writer import Writer

    path = tmp_path / "qos.mcap"
    data = serialize_message(Imu())
    texts = {"/deep": "[" * 100_000 + "]" * 100_000, "/fast": "- reliability: fast\n", "/broken": "a: [b",
             "/blank": "", "/humble": "- {reliability: 2, durability: 2, depth: 5}\n"}
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2", library="test")
        imu = writer.register_schema("sensor_msgs/msg/Imu", "ros2msg", b"")
        channels = [writer.register_channel(topic, "cdr", imu, {"offered_qos_profiles": text})
                    for topic, text in texts.items()]
        for k in range(3):
            for channel in channels:
                writer.add_message(channel, 1_000_000_000 + k * 1_000_000, data, 1_000_000_000 + k * 1_000_000)
        writer.finish()
    start = time.monotonic()
    proc = _replay(path)
    assert time.monotonic() - start < 60
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    warned = {topic for topic in texts if f"warning: {topic}: offered_qos_profiles" in proc.stderr}
    assert warned == {"/deep", "/fast", "/broken"}, proc.stderr
    assert "(200000 characters) cannot be read" in proc.stderr and "nesting depth" in proc.stderr
    assert "replayed 15 messages on 5 topic(s)" in proc.stdout
