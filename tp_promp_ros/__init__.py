"""tp_promp_ros: Task-Parameterized ProMPs for ROS 2 (core in ``tp_promp_ros.core``, ROS-free)."""
