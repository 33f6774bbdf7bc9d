"""Conversions between ROS messages and numpy arrays (message packages only, never rclpy)."""
