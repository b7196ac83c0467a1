<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>april_recognition</name>
  <version>0.1.0</version>
  <description>Recognition and location of polyhedral objects by geometric constraints between sensed features: an interpretation tree with a null branch (Grimson and Lozano-Perez), statistical gates (Neira and Tardos), the SPmodel location of each interpretation; a node and an offline command.</description>
  <maintainer email="april@example.org">APRIL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>april_spmodel</exec_depend>
  <exec_depend>april_description</exec_depend>
  <exec_depend>april_ros</exec_depend>
  <exec_depend>april_sensing</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>april_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
