"""Flow control and intake (crane_twin.nodes.flow) over real DDS on localhost:
the poller's thread, held-back acknowledgements, polled progress gates."""
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from crane_twin.nodes.flow import Poller, ProgressGate, ProgressPublisher  # noqa: E402
from crane_twin.nodes.qos import STREAM_QOS  # noqa: E402


@pytest.fixture
def node():
    context = rclpy.Context()
    rclpy.init(context=context)
    made = Node("flow_test", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(made)
    made.test_executor = executor
    yield made
    made.destroy_node()
    rclpy.try_shutdown(context=context)


def _until(condition, timeout_s=10.0, step=None):
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("condition not met in time")
        if step is not None:
            step()
        else:
            time.sleep(0.01)


def test_poller_takes_every_message_in_its_thread_and_never_through_the_executor(node):
    pub = node.create_publisher(String, "/flow_test/a", STREAM_QOS)
    got, passes = [], []
    poller = Poller(node, 0.002, after=lambda: passes.append(len(got)))
    poller.subscribe(String, "/flow_test/a", lambda data, info: got.append(bytes(data)), STREAM_QOS)
    poller.start()
    try:
        _until(lambda: pub.get_subscription_count() == 1)
        for i in range(200):
            pub.publish(String(data=f"m{i}"))
        # The executor runs nothing of the polled subscription (its callback would raise).
        for _ in range(5):
            node.test_executor.spin_once(timeout_sec=0.01)
        _until(lambda: len(got) == 200)
    finally:
        poller.stop()
    assert passes and passes[-1] == 200
    assert [deserialize_message(g, String).data for g in got] == [f"m{i}" for i in range(200)]


def test_an_error_in_the_pollers_thread_is_raised_in_the_executors_thread(node):
    pub = node.create_publisher(String, "/flow_test/b", STREAM_QOS)

    def refuse(data, info):
        raise ValueError("handler refused a message")

    poller = Poller(node, 0.002)
    poller.subscribe(String, "/flow_test/b", refuse, STREAM_QOS)
    poller.start()
    try:
        _until(lambda: pub.get_subscription_count() == 1)
        pub.publish(String(data="x"))
        with pytest.raises(ValueError, match="handler refused"):
            _until(lambda: False, step=lambda: node.test_executor.spin_once(timeout_sec=0.05))
    finally:
        poller.stop()


def test_progress_is_held_back_within_the_interval_and_sent_by_flush(node):
    progress = ProgressPublisher(node, name="flow_test_consumer", min_interval_s=0.3)
    gate = ProgressGate(node, ["flow_test_consumer"])
    progress.publish(5)  # the first goes at once
    _until(lambda: gate.poll() >= 0 and gate.progress["flow_test_consumer"] == 5)
    assert gate.allows(5) and not gate.allows(6)
    progress.publish(7)  # within the interval: held back
    progress.flush()     # still within it
    time.sleep(0.1)
    gate.poll()
    assert gate.progress["flow_test_consumer"] == 5
    time.sleep(0.3)
    progress.flush()     # the interval has passed: sent now
    _until(lambda: gate.poll() >= 0 and gate.progress["flow_test_consumer"] == 7)
    assert progress.last_ns == 7


def test_destroying_a_node_mid_pass_waits_for_the_poller_and_raises_nothing():
    """The shutdown race of issue 11: a node destroyed while its poller's thread is in a
    pass (a fixture that skips ``shutdown``, a bounded wait that ran out under load) used
    to fail in that thread with ``InvalidHandle: ... destruction was requested``."""
    import threading
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("flow_race", context=context)
    errors, got, entered = [], [], threading.Event()
    previous_hook = threading.excepthook
    threading.excepthook = lambda args: errors.append(args.exc_value)
    try:
        pub = node.create_publisher(String, "/flow_test/race", STREAM_QOS)

        def slow(data, info):
            entered.set()
            time.sleep(0.3)  # the pass is still running when destroy_node is called
            got.append(bytes(data))

        poller = Poller(node, 0.002)
        poller.subscribe(String, "/flow_test/race", slow, STREAM_QOS)
        poller.start()
        _until(lambda: pub.get_subscription_count() == 1)
        for i in range(3):
            pub.publish(String(data=f"m{i}"))
        assert entered.wait(10.0)
        node.destroy_node()  # without poller.stop(): it must stop and join the thread first
        assert not poller._thread._thread.is_alive()
        assert poller._thread._error is None
        assert 1 <= len(got) <= 3
    finally:
        threading.excepthook = previous_hook
        rclpy.try_shutdown(context=context)
    assert errors == []
