"""The rclpy nodes of pedsem_ros: thin wrappers that convert messages and call the cores."""
