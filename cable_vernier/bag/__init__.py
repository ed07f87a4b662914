"""Bag adapters without rclpy: rosbag2 bags read and written through rosbags' public API,
and offline replay of the core estimator (recording and playing live: ``cable_vernier.ros``)."""
