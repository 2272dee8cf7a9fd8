<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tp_promp_ros</name>
  <version>0.1.0</version>
  <description>Task-Parameterized Probabilistic Movement Primitives (TP-ProMP): learn gripper trajectories
    from a few demonstrations in object frames and predict them for new object poses, as ROS 2 nodes.</description>
  <maintainer email="maintainers@tp-promp-ros.invalid">tp_promp_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- what the nodes and msg_adapters import (test/test_package_files.py derives it) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- launch/tp_promp.launch.py, and `ros2 launch` to run it -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>

  <!-- the tests; matplotlib and scikit-learn are otherwise only the command line's
       (pip extras 'plot' and 'evaluation') -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>python3-matplotlib</test_depend>
  <test_depend>python3-sklearn</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
