<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ur10_sim</name>
  <version>0.1.0</version>
  <description>Kinematic UR10 simulator node standing in for ur_robot_driver: integrates joint velocity commands within the joint limits and publishes joint states (real time or lockstep on /clock).</description>
  <maintainer email="maintainers@ur10-ws.dev">UR10 workspace maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ur10_kinematics</exec_depend>
  <exec_depend>ur10_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
