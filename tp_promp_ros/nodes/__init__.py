"""ROS 2 nodes: thin rclpy shells over :mod:`tp_promp_ros.core`."""

from .. import single_blas_thread  # noqa: F401  (before numpy loads)
