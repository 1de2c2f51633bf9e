"""The twin's ROS-free runtime: what the nodes, the study and the design studies share.

- :mod:`~crane_twin.runtime.pipeline`: the simulator node's integrate-and-decimate
  stream (:class:`TwinStream`), equal sample for sample to ``crane-twin simulate``;
- :mod:`~crane_twin.runtime.rates`: output rates as divisors of the 10 kHz step;
- :mod:`~crane_twin.runtime.inprocess`: one case simulated in this process and
  evaluated as the comfort node evaluates it;
- :mod:`~crane_twin.runtime.executor`: local worker processes or a Dask cluster.

No module here imports rclpy: the nodes import these, never the other way.
"""
