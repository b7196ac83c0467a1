<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>april_description</name>
  <version>0.1.0</version>
  <description>The APRIL cell described once, for every other package: the PUMA 560 DH kinematics and the URDF generated from them, the gripper and its six infrared proximity sensors, the polyhedral object model library, and the names of the node graph.</description>
  <maintainer email="april@example.org">APRIL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>april_spmodel</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
