<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ur10_controller</name>
  <version>0.1.0</version>
  <description>The report's eq 52 Jacobian-inverse pose controller for the UR10, singularity-robust and velocity-limited, as a numpy core and a ROS 2 node driving ur_robot_driver's forward_velocity_controller.</description>
  <maintainer email="maintainers@ur10-ws.dev">UR10 workspace maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ur10_kinematics</exec_depend>
  <exec_depend>ur10_ros</exec_depend>
  <exec_depend>ur10_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>
  <test_depend>python3-yaml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
