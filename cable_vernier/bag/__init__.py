"""Bag adapters: rosbag2 files read and written with rosbags (no rclpy), record/play through
rclpy, and offline replay of the core estimator."""
