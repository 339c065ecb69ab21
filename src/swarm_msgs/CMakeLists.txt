cmake_minimum_required(VERSION 3.8)
project(swarm_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Opinion.msg"
  "msg/RobotState.msg"
  "msg/AccelChunk.msg"
  "msg/TrialResult.msg"
  "msg/Arena.msg"
  "msg/RadioFrame.msg"
  "msg/SampleRequest.msg"
  "msg/SampleWindow.msg"
  "msg/StepAck.msg"
  "msg/StepSync.msg"
  "msg/TrackedPose.msg"
  "msg/TrackedPoses.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
