# detector_node: defaults of every declared parameter (see docs/perception_detection.md).
# The poses are the simulated golf cart's mounting (pedsem_ros.sim); set your own sensors' poses.
detector_node:
  ros__parameters:
    # detect in the 2D LaserScan (legs) (read-only)
    use_laser_scan: true
    # detect in the multi-layer PointCloud2 (bodies) (read-only)
    use_point_cloud: true
    # verify hypotheses with camera images and HOG (read-only)
    use_camera: true
    # frame of the published detections (read-only)
    base_frame: 'base_link'
    # expected frame_id of the LaserScan (read-only)
    laser_frame: 'laser'
    # expected frame_id of the PointCloud2 (read-only)
    lidar_frame: 'lidar'
    # expected frame_id of images and CameraInfo (read-only)
    camera_frame: 'camera_optical'
    # laser pose in base_link [x, y, z, roll, pitch, yaw], m and rad
    laser_pose: [1.9, 0.0, 0.35, 0.0, 0.0, 0.0]
    # LIDAR pose in base_link [x, y, z, roll, pitch, yaw], m and rad
    lidar_pose: [1.95, 0.0, 0.9, 0.0, 0.0, 0.0]
    # camera_optical pose in base_link [x, y, z, roll, pitch, yaw], m and rad
    camera_pose: [1.8, 0.0, 1.25, -1.5707963267948966, 0.0, -1.5707963267948966]
    # leg model JSON; empty = <share>/models/leg_detector.json
    leg_model_path: ''
    # body model JSON; empty = <share>/models/body_detector.json
    body_model_path: ''
    # laser: break distance between consecutive returns, m [0.01 .. 2.0]
    laser_jump_distance: 0.13
    # laser: extra break distance per metre of range, m/m [0.0 .. 0.2]
    laser_jump_distance_per_m: 0.0
    # laser: returns more beams apart start a new cluster [1 .. 50]
    laser_max_beam_gap: 2
    # laser: fewest returns in a cluster [1 .. 100]
    laser_min_points: 3
    # laser: returns nearer than this (or the scan's range_min) are ignored, m [0.0 .. 1000.0]
    laser_min_range: 0.0
    # laser: returns at or beyond this are ignored, m; 0 = the scan's range_max [0.0 .. 1000.0]
    laser_max_range: 0.0
    # laser: widest cluster classified as a leg, m [0.05 .. 3.0]
    max_cluster_width: 0.6
    # laser: leg probability below which a cluster is not used [0.0 .. 1.0]
    min_leg_probability: 0.01
    # laser: largest distance between the two legs of a person, m [0.05 .. 2.0]
    max_leg_separation: 0.6
    # laser: score factor of a hypothesis made of one cluster [0.0 .. 1.0]
    single_leg_weight: 0.6
    # LIDAR: break distance between consecutive returns, m [0.01 .. 2.0]
    lidar_jump_distance: 0.2
    # LIDAR: extra break distance per metre of range, m/m [0.0 .. 0.2]
    lidar_jump_distance_per_m: 0.01
    # LIDAR: returns more beams apart start a new cluster [1 .. 50]
    lidar_max_beam_gap: 2
    # LIDAR: fewest returns in a per-layer cluster [1 .. 100]
    lidar_min_points: 2
    # LIDAR: points nearer than this (planar range) are ignored, m [0.0 .. 1000.0]
    lidar_min_range: 0.0
    # LIDAR: points at or beyond this planar range are ignored, m; 0 = no limit [0.0 .. 1000.0]
    lidar_max_range: 0.0
    # LIDAR: horizontal resolution, rad [0.0001 .. 0.1]
    lidar_angle_increment: 0.004363323129985824
    # LIDAR: clusters of different layers this close are one object, m [0.05 .. 2.0]
    lidar_layer_merge_distance: 0.4
    # LIDAR: widest object classified as a person, m [0.1 .. 5.0]
    lidar_max_object_width: 1.2
    # hypotheses closer than this are one person, m [0.0 .. 3.0]
    nms_radius: 0.45
    # detections with a lower confidence are not published [0.0 .. 1.0]
    min_confidence: 0.1
    # largest stamp difference between a scan and its image, s [0.0 .. 1.0]
    camera_max_time_offset: 0.1
    # laser-only mode when no image came for this long, s [0.05 .. 60.0]
    camera_timeout: 1.0
    # height of the box a person occupies in the image, m [0.5 .. 2.5]
    person_height: 1.7
    # width of that box, m [0.1 .. 2.0]
    person_width: 0.7
    # boxes lower than this get no camera verdict, px [16.0 .. 2000.0]
    hog_min_box_height: 48.0
    # boxes with less area in the image get no camera verdict [0.05 .. 1.0]
    hog_min_visible_fraction: 0.6
    # step between the person heights searched [1.01 .. 2.0]
    hog_scale_step: 1.1
    # smallest person searched, relative to the expected height [0.3 .. 1.0]
    hog_min_scale: 0.8
    # largest person searched, relative to the expected height [1.0 .. 3.0]
    hog_max_scale: 1.25
    # HOG window stride, px [1 .. 64]
    hog_win_stride: 8
    # SVM margin a HOG window needs to count as a hit [-2.0 .. 5.0]
    hog_hit_threshold: 0.0
    # largest horizontal offset of a HOG hit from the box centre, box widths [0.0 .. 3.0]
    hog_max_offset: 0.5
    # log-odds added to the score of a verified hypothesis [0.0 .. 10.0]
    camera_verified_log_odds: 1.5
    # log-odds added to the score of a rejected hypothesis [-10.0 .. 0.0]
    camera_rejected_log_odds: -0.5
    # hypotheses checked per image at most (best first) [0 .. 200]
    camera_max_verifications: 10
    # hypotheses with a lower laser score are not checked [0.0 .. 1.0]
    camera_min_score: 0.05
    # publish pedestrians/detection_markers for RViz
    publish_markers: true
    # run the detection engine in a helper process, on another core; detections are then published, in order, as the engine finishes them (read-only)
    worker_process: true
    # sensor messages the helper process may have waiting; more are dropped (engine_busy). 32 is about a second of the golf cart's sensors [1 .. 100000]
    engine_backlog: 32
