<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>april_bringup</name>
  <version>0.1.0</version>
  <description>Composes the APRIL cell: the cell executable, the demo, and the ROS-free closed loops (a sensing goal, a recognition); nothing depends on it.</description>
  <maintainer email="april@example.org">APRIL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>april_spmodel</exec_depend>
  <exec_depend>april_description</exec_depend>
  <exec_depend>april_sim</exec_depend>
  <exec_depend>april_control</exec_depend>
  <exec_depend>april_sensing</exec_depend>
  <exec_depend>april_recognition</exec_depend>
  <exec_depend>april_ros</exec_depend>
  <exec_depend>april_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rosbags (MCAP writing) is on PyPI, not in rosdep: requirements.txt installs it. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
