cmake_minimum_required(VERSION 3.16)
project(hrp2_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Obstacle.msg"
  "msg/TaskStatus.msg"
  "msg/WholeBodyPlan.msg"
  "msg/WbcState.msg"
  "msg/SimStatus.msg"
  "msg/Contact.msg"
  "msg/ContactArray.msg"
  "msg/RobotState.msg"
  "srv/CheckFeasibility.srv"
  "srv/RequestStepOver.srv"
  "srv/RequestPivot.srv"
  "srv/ExecutePlan.srv"
  "srv/ResetSim.srv"
  "action/StepOver.action"
  "action/Pivot.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
