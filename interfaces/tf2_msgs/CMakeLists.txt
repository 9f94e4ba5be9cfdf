# tf2_msgs/TFMessage from its definition (ROS 2 geometry2's tf2_msgs, message only), for machines whose ROS comes
# from the PyPI wheels, which lack tf2_msgs. The Makefile skips this package when a tf2_msgs is installed.
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)

# The wheels' exported <pkg>::<pkg>__rosidl_generator_py targets name the Python and numpy include folders of the
# machine the wheels were built on; point them at this machine's, or the generated C extension does not compile.
foreach(_pkg geometry_msgs std_msgs builtin_interfaces)
  if(TARGET ${_pkg}::${_pkg}__rosidl_generator_py)
    set_target_properties(${_pkg}::${_pkg}__rosidl_generator_py PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
