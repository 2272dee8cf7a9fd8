"""ROS 2 nodes: thin rclpy shells over :mod:`tp_promp_ros.core`."""
