# A vehicle with a multi-layer LIDAR (the pedestrian sensor), a camera that verifies its
# hypotheses, wheel odometry and a localisation pose on localization/pose: the paper's set-up
# (config/golf_cart.yaml is this with the golf cart's own extrinsics).
#
#   pedsem live --params config/examples/lidar_camera.yaml \
#       --ros-args -r lidar/points:=/velodyne_points -r camera/image_raw:=/cam/image -r odom:=/odom
#
# Relative paths are in the data directory (pedsem live --data-dir; default ~/.local/share/pedsem).
# Put the road prior in DATA_DIR/prior/ (road_map.yaml + road_links.yaml); without it the graph
# collects tracks and activity layers only. Poses: [x, y, z, roll, pitch, yaw] in base_link, m, rad.

detector_node:
  ros__parameters:
    use_laser_scan: false
    use_point_cloud: true
    use_camera: true
    lidar_frame: 'lidar'
    lidar_pose: [1.5, 0.0, 1.0, 0.0, 0.0, 0.0]
    camera_frame: 'camera_optical'
    # optical frame: z forward, x right, y down -> roll -90 deg, yaw -90 deg relative to base_link
    camera_pose: [1.4, 0.0, 1.3, -1.5707963267948966, 0.0, -1.5707963267948966]

aggregator_node:
  ros__parameters:
    store_path: 'completed_tracks.sqlite'

activity_learner_node:
  ros__parameters:
    store_path: 'completed_tracks.sqlite'
    road_map_yaml: 'prior/road_map.yaml'

semantic_mapper_node:
  ros__parameters:
    road_map_yaml: 'prior/road_map.yaml'
    road_links_yaml: 'prior/road_links.yaml'
    save_directory: 'semantic_map'
