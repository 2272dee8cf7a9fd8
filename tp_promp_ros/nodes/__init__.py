"""ROS 2 nodes: thin rclpy shells over :mod:`tp_promp_ros.core`."""

import os

# The core's matrices are small (a few hundred weights): a multithreaded BLAS
# only adds wake-up stalls next to the other processes of a robot cell (measured:
# conditioning 0.37 ms with one thread, 8 ms with two on a loaded 2-core machine).
# Set before numpy loads; an explicit OPENBLAS_NUM_THREADS in the environment wins.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
