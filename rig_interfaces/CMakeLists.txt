cmake_minimum_required(VERSION 3.8)
project(rig_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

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
