# tracker_node: defaults of every declared parameter (see docs/perception_tracking.md).
tracker_node:
  ros__parameters:
    # frame of the odometry and of the published tracks (read-only)
    odom_frame: 'odom'
    # vehicle frame: odometry child frame and frame of the detections (read-only)
    base_frame: 'base_link'
    # detection position standard deviation at range 0, m [0.01 .. 2.0]
    measurement_std: 0.1
    # growth of the detection standard deviation with range, m/m [0.0 .. 0.2]
    measurement_std_per_metre: 0.005
    # white-noise acceleration spectral density of a pedestrian, m^2/s^3 [0.001 .. 100.0]
    acceleration_noise: 1.0
    # velocity standard deviation of a new track, m/s [0.01 .. 10.0]
    initial_velocity_std: 1.0
    # chi-square (2 dof) probability of the association gate [0.5 .. 0.999999]
    gate_probability: 0.99
    # Euclidean gate between prediction and detection, m [0.05 .. 10.0]
    max_association_distance: 1.0
    # detections with a lower confidence are ignored [0.0 .. 1.0]
    min_confidence: 0.2
    # only detections at least this confident start tracks [0.0 .. 1.0]
    birth_min_confidence: 0.3
    # no track starts within this distance of a predicted track, m [0.0 .. 5.0]
    min_birth_separation: 0.4
    # detections needed to confirm a tentative track [1 .. 100]
    confirm_hits: 3
    # a tentative track unobserved for longer is deleted, s [0.01 .. 10.0]
    tentative_max_coast_time: 0.3
    # a confirmed track unobserved for longer is deleted, s [0.05 .. 30.0]
    max_coast_time: 1.0
    # a track with a larger position standard deviation is deleted, m [0.05 .. 20.0]
    max_position_std: 1.0
    # live tracks at most; further births are refused [1 .. 100000]
    max_tracks: 500
    # seconds of odometry kept for interpolation, s [0.5 .. 600.0]
    odom_buffer_duration: 10.0
    # at the end of data (flush), how far a held detection stamp may lie beyond the odometry, s [0.0 .. 1.0]
    odom_max_extrapolation: 0.05
    # detection messages held (for the reorder window and while the odometry catches up) [1 .. 10000]
    max_held_detections: 50
    # detections of several sensors are put in stamp order when they arrive at most this far
    # behind a newer one, s (message time; 0: one sensor, no wait) [0.0 .. 5.0]
    reorder_window: 0.2
    # publish pedestrians/track_markers for RViz
    publish_markers: true
