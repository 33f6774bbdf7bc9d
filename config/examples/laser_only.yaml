# A robot with one 2D laser scanner at leg height and wheel odometry, no localisation, no camera:
# the set-up of a small indoor/outdoor platform, and of a ROS 1 bag with only /scan and /odom.
#
#   pedsem replay drive.bag --params config/examples/laser_only.yaml --out tracks
#   pedsem live --params config/examples/laser_only.yaml --ros-args -r scan:=/scan_front
#
# Only what differs from the node defaults (config/<node>.yaml) is set. Edit the laser's frame
# and pose to your robot: [x, y, z, roll, pitch, yaw] of the laser in base_link, m and rad.

detector_node:
  ros__parameters:
    use_laser_scan: true
    use_point_cloud: false                # no multi-layer LIDAR
    use_camera: false                     # no camera: no image verification
    laser_frame: 'laser'                  # the scans' frame_id ('/laser' in a ROS 1 bag is the same)
    laser_pose: [0.2, 0.0, 0.3, 0.0, 0.0, 0.0]

global_frame_node:
  ros__parameters:
    # no localisation: the odometry frame is the map frame (tracks and maps drift as it does)
    localisation_source: 'odometry'

aggregator_node:
  ros__parameters:
    store_path: 'completed_tracks.sqlite'   # in the data directory (pedsem live --data-dir)

activity_learner_node:
  ros__parameters:
    store_path: 'completed_tracks.sqlite'
    # no road_map_yaml: the activity grid fits the tracks (resolution and auto_margin)
