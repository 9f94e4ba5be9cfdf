<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_core</name>
  <version>0.1.0</version>
  <description>ROS-free core library of auv-mpc: Falcon AUV models, collision hazard, event-triggered planner MPC, Lyapunov tracker MPC, scenes.</description>
  <maintainer email="maintainers@auv-mpc.dev">auv-mpc maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-casadi</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- python3-casadi and python3-rosbags have no rosdistro key: docs/rosdep.yaml maps them to pip
       (a rosdep source, see the README), or pip install -r requirements/requirements.txt -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
