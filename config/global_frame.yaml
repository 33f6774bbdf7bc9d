# global_frame_node: defaults of every declared parameter (see docs/perception_tracking.md).
global_frame_node:
  ros__parameters:
    # frame of the localisation pose and of the output (read-only)
    map_frame: 'map'
    # frame of the odometry and of the input tracks (read-only)
    odom_frame: 'odom'
    # odometry child frame (read-only)
    base_frame: 'base_link'
    # longest a tracked message waits for localisation, s (data time) [0.01 .. 30.0] (read-only)
    max_hold_time: 1.0
    # oldest localisation fix still used when the hold expires, s [0.01 .. 60.0] (read-only)
    max_localisation_age: 4.0
    # a localisation correction larger than this splits the tracks, m [0.05 .. 100.0] (read-only)
    jump_distance: 0.5
    # a localisation correction in yaw larger than this splits the tracks, rad [0.01 .. 3.14159] (read-only)
    jump_angle: 0.05
    # a localisation jump is accepted only after its fixes agreed for this long; one that snaps back sooner is ignored, s (0: accept at once) [0.0 .. 30.0] (read-only)
    jump_confirm_time: 3.0
    # seconds of odometry kept for interpolation, s [0.5 .. 600.0] (read-only)
    odom_buffer_duration: 10.0
    # how far a localisation stamp may lie beyond the odometry, s [0.0 .. 1.0] (read-only)
    odom_max_extrapolation: 0.05
    # tracked messages held at most [1 .. 100000] (read-only)
    max_pending: 200
    # with no input for this long (wall time), held messages are decided, s [0.1 .. 600.0]
    idle_flush_time: 2.0
    # where the pose in the map frame comes from: 'topic' (localization/pose) or 'odometry' (no localisation: the map frame is the odometry frame, and the tracks drift as the odometry does) (read-only)
    localisation_source: 'topic'
