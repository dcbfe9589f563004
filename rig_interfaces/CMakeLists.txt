cmake_minimum_required(VERSION 3.8)
project(rig_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
# rclpy needs only the C structs, the C type supports and the Python bindings; RIG_INTERFACES_CPP=OFF (what
# tools/setup.sh builds) leaves out the C++ generator and type supports, which are most of the compile time.
# ON (the default, e.g. a system install's colcon build) also gives C++ nodes our messages.
option(RIG_INTERFACES_CPP "also generate the C++ message headers and type supports" ON)
if(NOT RIG_INTERFACES_CPP)
  list(FILTER AMENT_EXTENSIONS_rosidl_generate_idl_interfaces EXCLUDE REGEX "_cpp:")
endif()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PostBlock.msg"
  "msg/ActuatorState.msg"
  "msg/SensorFrame.msg"
  "msg/CornerState.msg"
  "msg/SuspensionState.msg"
  "msg/RigStatus.msg"
  "msg/TestDescription.msg"
  "msg/Progress.msg"
  "srv/StartTest.srv"
  "srv/StopTest.srv"
  DEPENDENCIES std_msgs builtin_interfaces
)

# The .msg/.srv texts are also installed to share/rig_interfaces/{msg,srv} by rosidl;
# rig_sim's bag writer reads them from there to write full ros2msg schemas.
ament_export_dependencies(rosidl_default_runtime)
ament_package()
