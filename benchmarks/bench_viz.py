"""Added CPU cost of the viewer topics on the simulator's stepping thread, per simulated second.

The simulator's step thread must keep up with the wall clock in real time, so
what TwinVisuals adds to it is measured as CPU time of the calling thread
(``time.thread_time``, not wall time, which other processes inflate): 2 s of
the default case in the fast run's 10 ms blocks. Baseline, same run: the
MarkerArray published as a message object (what the pre-serialized template
replaced). TF is measured where tf2_msgs is missing too: TfSource's bytes
published raw on a stand-in topic, the same DDS work.
"""
import os
import time

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from crane_twin.model.parameters import load_parameters  # noqa: E402
from crane_twin.nodes.visuals import TwinVisuals, marker_array  # noqa: E402
from crane_twin.runtime.pipeline import TwinStream  # noqa: E402
from crane_twin.view.tf import TfSource  # noqa: E402

SECONDS = 2.0


def main():
    rclpy.init()
    node = Node("bench_viz")
    params, case = load_parameters(), "D1-F2-d20-F"
    stream = TwinStream(params, case, 10, 100)
    visuals = TwinVisuals(node, params, case, stream.locations, 30.0, 0.2)
    blocks = [stream.advance(100) for _ in range(int(SECONDS * 100))]
    t0 = time.thread_time()
    for block in blocks:
        visuals.publish(block)
    markers = (time.thread_time() - t0) / SECONDS
    baseline_pub = node.create_publisher(MarkerArray, "/bench/markers", 10)
    array = marker_array(stream.locations)
    t0 = time.thread_time()
    for _ in range(int(SECONDS * 30)):
        baseline_pub.publish(array)
    baseline = (time.thread_time() - t0) / SECONDS
    source, tf_pub = TfSource(params, case), node.create_publisher(String, "/bench/tf", 10)
    t0 = time.thread_time()
    for block in blocks:
        for data in source.moving_messages(block.joint_time_ns, block.q):
            tf_pub.publish(data)
    tf = (time.thread_time() - t0) / SECONDS
    print(f"markers 30 Hz: {markers * 1e3:.2f} ms CPU per simulated second (message objects, same run: "
          f"{baseline * 1e3:.2f} ms, x{baseline / markers:.0f}); TF 100 Hz: {tf * 1e3:.2f} ms per simulated second")
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
