"""Pure numpy building blocks shared by every stage (no ROS imports)."""
