cmake_minimum_required(VERSION 3.16)
project(april_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ComplianceStatus.msg"
  "msg/DriverState.msg"
  "msg/Feature.msg"
  "msg/FeaturePairing.msg"
  "msg/Footprint.msg"
  "msg/FootprintArray.msg"
  "msg/ObjectHypothesis.msg"
  "msg/ObjectHypothesisArray.msg"
  "msg/ObjectPose.msg"
  "msg/ObjectPoseArray.msg"
  "msg/RangeSample.msg"
  "msg/RobotStatus.msg"
  "srv/SetCompliance.srv"
  "srv/SetGripper.srv"
  "action/SenseFeature.action"
  "action/Recognize.action"
  "action/RecognizeScene.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs sensor_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
