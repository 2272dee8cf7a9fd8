"""Runnable examples: the ROS pipeline demo behind `make demo`."""
