<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>april_sensing</name>
  <version>0.1.0</version>
  <description>Active sensing: the SenseFeature action server that senses planes, edges and vertices with guarded and non-contact compliant motions (Sagues and Montano, Fig. 3 and 4), and its pure sequences.</description>
  <maintainer email="april@example.org">APRIL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>april_spmodel</exec_depend>
  <exec_depend>april_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>april_interfaces</exec_depend>
  <exec_depend>april_description</exec_depend>
  <exec_depend>april_control</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
