<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_msgs_py</name>
  <version>0.1.0</version>
  <description>Conversions between auv_core types and standard ROS 2 messages; topic names, QoS profiles, frame ids and input validation of auv-mpc; node processes and graph probing; rosbag2 reading.</description>
  <maintainer email="maintainers@auv-mpc.dev">auv-mpc maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>auv_core</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <!-- processes.resolve_executable: executables found as `ros2 run` finds them -->
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- lifecycle.py: managed nodes' change_state / get_state services -->
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- tf.py: /tf (a ROS install's tf2_msgs, or interfaces/tf2_msgs built in this workspace) -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <!-- python3-casadi and python3-rosbags have no rosdistro key: docs/rosdep.yaml maps them to pip
       (a rosdep source, see the README), or pip install -r requirements/requirements.txt -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
