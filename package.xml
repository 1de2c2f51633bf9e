<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>crane_twin</name>
  <version>0.1.0</version>
  <description>
    Digital twin of a forest crane (19-DOF multibody model with LuGre joint
    friction) and evaluation of the operator's vibration comfort per
    ISO 2631-1 and BS 6841, as ROS 2 nodes recording to MCAP.
  </description>
  <maintainer email="crane-twin@example.org">crane_twin developers</maintainer>
  <license>Apache-2.0</license>

  <!-- rosdep keys as the rosdistro database names them (test/data/rosdep_keys.txt, checked by
       test/test_package_xml.py). No key exists for mcap, zstandard, lz4 (the Python bindings),
       dask, distributed, optuna or foxglove-sdk: pip installs them (README, "Dependencies"). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>mcap-ros2-support</test_depend>
  <test_depend>pinocchio</test_depend>
  <test_depend>python3-yourdfpy-pip</test_depend>
  <test_depend>python3-websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
