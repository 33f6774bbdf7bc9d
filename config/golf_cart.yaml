# pedsem_ros on the golf cart (Yamaha G22E test bed of the paper): one parameter file for every node.
#
#   pedsem live --params config/golf_cart.yaml
#   pedsem live --params config/golf_cart.yaml --ros-args -r lidar/points:=/ldmrs/cloud -r odom:=/cart/odom
#   pedsem live --ros-args --params-file config/golf_cart.yaml -p aggregator_node:timeout:=3.0
#
# Relative paths below are in the data directory (pedsem live --data-dir DIR; default
# $XDG_DATA_HOME/pedsem, else ~/.local/share/pedsem): the track store, the road prior in prior/
# (road_map.yaml + road_links.yaml, as `pedsem map --prior` takes) and the saved semantic map.
# Without prior/ the graph collects tracks and activity layers and says so; the mapper is not
# started. `pedsem replay --params` puts the store and the maps into --out instead.
#
# Each section overrides only what differs from the node's own defaults (config/<node>.yaml, where
# every parameter is documented with its unit and range). Topic names are not parameters: remap
# them with -r (docs/interfaces.md lists every topic). Frames follow REP-105: map (localisation),
# odom (wheel odometry), base_link (on the ground under the rear axle, x forward), and one frame
# per sensor, whose pose in base_link is given here, since tf2 is not available.
#
# Sensors on the cart: a SICK LD-MRS 4-layer LIDAR at waist height on the front bumper (the
# pedestrian sensor), a webcam just above it, and a tilted SICK LMS-291 used by localisation
# (not by pedsem_ros). Edit the extrinsics to your own calibration: [x, y, z, roll, pitch, yaw]
# in metres and radians, fixed-axis roll-pitch-yaw.

detector_node:
  ros__parameters:
    # The LD-MRS is the pedestrian sensor; the cart has no leg-height 2D laser, so the laser
    # chain is off (config/examples/laser_only.yaml is a robot with one).
    use_laser_scan: false
    use_point_cloud: true
    use_camera: true
    lidar_frame: 'lidar'
    lidar_pose: [1.95, 0.0, 0.9, 0.0, 0.0, 0.0]
    camera_frame: 'camera_optical'
    # optical frame: z forward, x right, y down -> roll -90 deg, yaw -90 deg relative to base_link
    camera_pose: [1.8, 0.0, 1.25, -1.5707963267948966, 0.0, -1.5707963267948966]
    # the detection engine runs in a helper process, on the second core, so detection does not
    # hold the interpreter lock the other nodes of `pedsem live` need (false: in-process)
    worker_process: true

tracker_node:
  ros__parameters:
    odom_frame: 'odom'
    base_frame: 'base_link'

global_frame_node:
  ros__parameters:
    map_frame: 'map'
    odom_frame: 'odom'
    base_frame: 'base_link'

aggregator_node:
  ros__parameters:
    map_frame: 'map'
    # completed tracks survive crashes and restarts here (SQLite, WAL)
    store_path: 'completed_tracks.sqlite'

activity_learner_node:
  ros__parameters:
    map_frame: 'map'
    # the road map: the activity layers use its grid, so the mapper can combine them
    road_map_yaml: 'prior/road_map.yaml'
    # start from everything collected so far (the aggregator's store), then learn from the topic
    store_path: 'completed_tracks.sqlite'
    relearn_period: 300.0                 # relearn every 5 minutes if new tracks came in ...
    min_new_tracks: 50                    # ... or as soon as 50 new tracks arrived
    # the GP fits run in 2 worker processes, so a learning round does not hold the interpreter
    # lock that the perception callbacks of `pedsem live` need (threads: everything in-process)
    gp_backend: 'processes'
    n_jobs: 2

semantic_mapper_node:
  ros__parameters:
    map_frame: 'map'
    road_map_yaml: 'prior/road_map.yaml'
    road_links_yaml: 'prior/road_links.yaml'
    # every new semantic map is also written here (map_server PGM + YAML per layer, PNG picture)
    save_directory: 'semantic_map'
