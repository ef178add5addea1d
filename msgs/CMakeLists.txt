cmake_minimum_required(VERSION 3.8)
project(socialdrive_msgs)

# ament/colcon build of the interface package (the Rust crate in this directory is built by
# cargo separately; colcon only reads package.xml and this file).

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ControlCommand.msg"
  "msg/DrivingPrior.msg"
  "msg/DrivingPriorArray.msg"
  "msg/GroundTruthArray.msg"
  "msg/HighLevelAction.msg"
  "msg/HvGroundTruth.msg"
  "msg/HvTrajectory.msg"
  "msg/HvTrajectoryArray.msg"
  "msg/Position2D.msg"
  "msg/StepOutcome.msg"
  "msg/TrainerStatus.msg"
  "msg/VehicleState.msg"
  "msg/VehicleStateArray.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)

ament_package()
