<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarm_analysis</name>
  <version>0.1.0</version>
  <description>Analysis of swarm-inspect: trial metrics, randomized experiments, noise-resistant PSO, sweeps, theta_E calibration, sim-vs-real similarity, figures, rosbag2 recording and reading, the trial_monitor node and the swarm-analysis command line.</description>
  <maintainer email="swarm-inspect@example.org">swarm-inspect engineers</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>swarm_msgs</exec_depend>
  <exec_depend>swarm_robot</exec_depend>
  <exec_depend>swarm_sim</exec_depend>
  <exec_depend>swarm_tracker</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-aiohttp</exec_depend>
  <!-- cma and ray have no rosdep keys: they come from requirements.txt (pip) -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
