<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>april_sim</name>
  <version>0.1.0</version>
  <description>A pybullet-backed PUMA 560 cell with six infrared proximity sensors on its gripper: joint states, sensor_msgs/Range readings, velocity command integration.</description>
  <maintainer email="april@example.org">APRIL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>april_spmodel</exec_depend>
  <exec_depend>april_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>april_interfaces</exec_depend>
  <exec_depend>april_description</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pybullet</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
