"""Comfort and recorder nodes at their edges, without a running graph:
refused input samples, channels whose publishers are unknown."""
import math
import time

import numpy as np
import pytest

from crane_twin.comfort import ComfortEvaluator
from crane_twin.comfort.presets import LOCATIONS

FS = 1000.0
N = 2500           # 2.5 s at 1 kHz
BAD = 1203         # the seat sample at t = 1.204 s is NaN: the block (1.20, 1.21] s is refused


def _signals():
    """Seeded sinusoids plus noise per location [m/s²], one row per sample at t = (k+1)/FS."""
    rng = np.random.default_rng(11)
    t = np.arange(1, N + 1) / FS
    out = {}
    for i, loc in enumerate(LOCATIONS):
        base = np.stack([0.3 * np.sin(2 * math.pi * (1.0 + i) * t), 0.2 * np.sin(2 * math.pi * 2.5 * t),
                         0.5 * np.sin(2 * math.pi * 4.0 * t + i)], axis=1)
        out[loc] = base + 0.05 * rng.normal(size=base.shape)
    return out


def _spin_until(context, nodes, done, timeout=10.0):
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    end = time.monotonic() + timeout
    while not done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    for node in nodes:
        executor.remove_node(node)
    return done()


def test_comfort_node_leaves_out_a_refused_block_and_says_so(context):
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from crane_twin.nodes.comfort import ComfortNode

    node = ComfortNode(context=context, parameter_overrides=[
        Parameter("report_at_s", value=2.0), Parameter("publish_weighted", value=False),
        Parameter("consumers", value=[""]), Parameter("block_s", value=0.01)])
    listener = Node("listener", context=context)
    try:
        _refused_block_is_left_out(context, node, listener)
    finally:  # a node left alive would publish into the later tests' runs on this domain
        listener.destroy_node()
        node.destroy_node()


def _refused_block_is_left_out(context, node, listener):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.serialization import serialize_message

    from crane_twin.nodes.convert import ImuFiller
    from crane_twin.nodes.qos import STREAM_QOS

    got = []
    listener.create_subscription(DiagnosticArray, "/crane/comfort", got.append, STREAM_QOS)
    assert _spin_until(context, [node, listener], lambda: node.count_subscribers("/crane/comfort") > 0)

    signals = _signals()
    signals["seat"][BAD, 2] = float("nan")
    filler = ImuFiller("crane/x", 0.0, -1.0, 0.0)
    takers = {loc: node._taker(loc) for loc in LOCATIONS}
    for k in range(N):
        ns = (k + 1) * 1_000_000
        for loc in LOCATIONS:
            takers[loc](serialize_message(filler.fill(ns, tuple(signals[loc][k]), (0.0, 0.0, 0.0),
                                                      (0.0, 0.0, 0.0, 1.0))))
    node._process()  # raised SignalError out of the callback before the fix
    assert node.report is not None

    # The report: the block (1.20, 1.21] s is missing from every location, and the notes say so.
    report = node.report
    skipped = report["online"]["skipped"]
    assert skipped["blocks"] == 1 and skipped["samples"] == 10
    assert skipped["topics"] == ["/crane/seat/imu"] and "/crane/seat/imu" in skipped["first_error"]
    assert any("left out of every index" in note and "/crane/seat/imu" in note for note in report["notes"])
    keep = np.r_[0:1200, 1210:2000]
    ref = ComfortEvaluator(FS, "iso2631-1", list(LOCATIONS))
    ref.update_all({loc: x[keep] for loc, x in signals.items()})
    expected = ref.report()
    assert report["duration_s"] == pytest.approx(1.99, abs=1e-12)
    for key in ("sv_rms", "sv_vdv", "t15"):
        assert report[key] == pytest.approx(expected[key], rel=1e-9), key

    # An ERROR diagnostic naming the topic, at once and in the periodic publications after it.
    assert _spin_until(context, [listener], lambda: any(
        s.name == "comfort/input" for m in got for s in m.status))
    inputs = [s for m in got for s in m.status if s.name == "comfort/input"]
    assert all(s.level == DiagnosticStatus.ERROR and "/crane/seat/imu" in s.message for s in inputs)
    assert "non-finite" in inputs[0].message


def test_comfort_node_publishes_the_evaluators_pv(context):
    """The diagnostics carry running()'s PV, not a recomputation of their own."""
    from rclpy.parameter import Parameter

    from crane_twin.nodes.comfort import ComfortNode
    node = ComfortNode(context=context, parameter_overrides=[Parameter("publish_weighted", value=False),
                                                            Parameter("consumers", value=[""])])
    signals = _signals()
    node.evaluator.update_all({loc: x[:1500] for loc, x in signals.items()})
    sent = []
    node._diag_pub.publish = sent.append  # capture what would go out
    node._publish_diagnostics(1_500_000_000)
    running = node.evaluator.running()
    values = {s.name: {kv.key: kv.value for kv in s.values} for s in sent[0].status}
    for loc in LOCATIONS:
        assert values[f"comfort/{loc}"]["pv_rms"] == f"{running[loc]['pv_rms']:.9g}"
        assert values[f"comfort/{loc}"]["pv_vdv"] == f"{running[loc]['pv_vdv']:.9g}"
    node.destroy_node()


def test_recorder_stores_no_invented_qos_when_no_publisher_is_known(context, tmp_path):
    """rosbag2 stores offered_qos_profiles '[]' for a topic whose publishers it could not see."""
    from rclpy.parameter import Parameter

    from crane_twin.bag import open_bag
    from crane_twin.nodes.recorder import RecorderNode
    out = tmp_path / "q.mcap"
    rec = RecorderNode(context=context, parameter_overrides=[Parameter("output", value=str(out))])
    topic = "/crane_twin_test/nobody_publishes"
    rec._types[topic] = "std_msgs/msg/String"
    rec._add_channel(topic)
    rec.shutdown()
    rec.destroy_node()
    reader = open_bag(out)
    assert reader.channel_metadata(topic)["offered_qos_profiles"] == "[]"
