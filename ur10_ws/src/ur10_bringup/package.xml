<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ur10_bringup</name>
  <version>0.1.0</version>
  <description>Scenario parameter files and the loop they configure, composed with ROS (loop_container: sim_node, controller_node and planner_node in one process; launch-free graph scripts) and without it (offline_experiment: the three runtimes stepped in lockstep).</description>
  <maintainer email="maintainers@ur10-ws.dev">UR10 workspace maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- loop_container composes the loop's nodes in one rclpy process. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ur10_kinematics</exec_depend>
  <exec_depend>ur10_ros</exec_depend>
  <exec_depend>ur10_sim</exec_depend>
  <exec_depend>ur10_planner</exec_depend>
  <exec_depend>ur10_controller</exec_depend>
  <exec_depend>ur10_analysis</exec_depend>
  <!-- The scenario loader (and run_graph.sh, for the settle time) read YAML; offline_experiment
       plots with matplotlib. -->
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-scipy</test_depend>
  <test_depend>ament_index_python</test_depend>
  <test_depend>rcl_interfaces</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>ur10_msgs</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <!-- The tests read the bags with rosbags and mcap + mcap-ros2-support too: these have no
       rosdep key; requirements.txt installs them with pip. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
