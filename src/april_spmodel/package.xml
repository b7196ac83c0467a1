<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>april_spmodel</name>
  <version>0.1.0</version>
  <description>SPmodel geometry of uncertain features (Tardós; Sagüés and Montano): locations and their Jacobians, the ROS pose covariance, the proximity sensor model, edges, planes and vertices, binding matrices and the EKF, constraints between features. Pure numpy, at the bottom of the workspace.</description>
  <maintainer email="april@example.org">APRIL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
