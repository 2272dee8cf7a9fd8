"""ROS message <-> numpy conversions: the only package that knows both worlds."""
