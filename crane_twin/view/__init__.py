"""Seeing the twin: its TF from the joint states and a Foxglove WebSocket server for it.

No rclpy here (the viewer node in :mod:`crane_twin.nodes.viewer` feeds it):
``tf`` turns joint states into ``tf2_msgs/TFMessage`` bytes, ``server``
serves serialized ROS 2 messages to Foxglove over its WebSocket protocol.
"""
