cmake_minimum_required(VERSION 3.16)
project(hrp2_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

# Every node of this project is Python, which uses the C messages, their type supports and
# the Python bindings only; the C++ generators (messages, Fast DDS and introspection type
# supports, dispatch) took 19 of the 45 s of a clean build here. -DHRP2_INTERFACES_CPP=ON
# generates them too (for a C++ node or `ros2 bag`).
option(HRP2_INTERFACES_CPP "also generate the C++ interfaces" OFF)
if(NOT HRP2_INTERFACES_CPP)
  list(FILTER AMENT_EXTENSIONS_rosidl_generate_idl_interfaces EXCLUDE REGEX "_cpp:")
endif()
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
