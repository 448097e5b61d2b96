<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ur10_ros</name>
  <version>0.1.0</version>
  <description>ROS 2 plumbing shared by the UR10 nodes: the graph's topic names and types, a CDR codec of the loop messages, and rclpy helpers for parameters, message conversions, diagnostics and executors.</description>
  <maintainer email="maintainers@ur10-ws.dev">UR10 workspace maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ur10_kinematics</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>nav_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
