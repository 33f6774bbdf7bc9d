"""Campus simulator: world, pedestrians, vehicle, sensors and ground truth, written to rosbag2."""
