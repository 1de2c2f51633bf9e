"""The example controller, the template users copy, stops cleanly on SIGINT and SIGTERM."""
import os
import signal
import subprocess
import sys
import threading
import time


def _feed_joint_states(context, stop):
    """Joint states at the twin's start, ~1 kHz: a controller busy answering them."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from crane_twin.examples.controller import DRIVES, F_CASE_START
    node = Node("joint_state_feeder", context=context)
    pub = node.create_publisher(JointState, "/crane/joint_states", 10)
    msg = JointState(name=list(DRIVES), position=list(F_CASE_START))
    k = 0
    while not stop.is_set():
        k += 1
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        pub.publish(msg)
        time.sleep(0.001)
    node.destroy_node()


def test_sigint_and_sigterm_stop_a_busy_example_controller_without_a_traceback(context):
    """Spun with rclpy.spin, a signal whose shutdown of the context landed just after the executor
    had looked at it hung the controller (its wait had no timeout) or raised RCLError while the next
    wait set was built: one stop in three of a busy rclpy node here. Each stop must end at once, quietly."""
    stop = threading.Event()
    feeder = threading.Thread(target=_feed_joint_states, args=(context, stop), daemon=True)
    feeder.start()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    try:
        for k, sig in enumerate([signal.SIGINT, signal.SIGTERM] * 3):
            proc = subprocess.Popen([sys.executable, "-m", "crane_twin.examples.controller"], env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            try:
                first = proc.stderr.readline()  # its first line: it got a joint state and answers
                time.sleep(0.2 + 0.05 * k)
                proc.send_signal(sig)
                _out, err = proc.communicate(timeout=10)
            finally:
                proc.kill()
            assert "twin found at its start" in first, first + err[-2000:]
            assert proc.returncode == 0 and "Traceback" not in err, (sig.name, proc.returncode, err[-2000:])
    finally:
        stop.set()
        feeder.join()
