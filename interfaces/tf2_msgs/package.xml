<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.14</version>
  <description>The one message of ROS 2's tf2_msgs that auv-mpc publishes (TFMessage, the /tf topic's type), built from its
    definition in this workspace only when no tf2_msgs is installed (the PyPI ROS wheels lack it); a ROS install uses its own.</description>
  <maintainer email="maintainers@auv-mpc.dev">auv-mpc maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
