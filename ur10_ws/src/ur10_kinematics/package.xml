<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ur10_kinematics</name>
  <version>0.1.0</version>
  <description>UR10 kinematic model (modified and standard DH presets), forward and inverse kinematics, geometric Jacobian, damped inverse differential kinematics and rotation utilities, in numpy only (no ROS dependency).</description>
  <maintainer email="maintainers@ur10-ws.dev">UR10 workspace maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>
  <test_depend>python3-yaml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
