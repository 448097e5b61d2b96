<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ur10_analysis</name>
  <version>0.1.0</version>
  <description>Recording (rosbag2 MCAP bags via rosbags, with a salvage tool for killed recordings) and ROS-free replay analysis of the UR10 node graph: metrics, plots, an animation and a one-page report.</description>
  <maintainer email="maintainers@ur10-ws.dev">UR10 workspace maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ur10_kinematics</exec_depend>
  <exec_depend>ur10_ros</exec_depend>
  <exec_depend>ur10_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- Not rosdep-resolvable, install with pip (requirements.txt): rosbags (bag writing and
       reading, Stores.ROS2_JAZZY typestore); optional: mcap, mcap-ros2-support (tests read the
       bags back with them too), pillow (GIF animation; matplotlib depends on it); lz4 and
       backports.zstd (before Python 3.14) for the salvage of compressed chunks (rosbags needs
       them too). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
