# aggregator_node: defaults of every declared parameter (see docs/perception_tracking.md).
aggregator_node:
  ros__parameters:
    # frame of the input and of the completed tracks (read-only)
    map_frame: 'map'
    # SQLite file of completed tracks; empty: $ROS_HOME/pedsem_ros/completed_tracks.sqlite (read-only)
    store_path: ''
    # SQLite synchronous mode: FULL (survives power loss) or NORMAL (survives a crashed process) (read-only)
    store_synchronous: 'FULL'
    # a track unseen for this long (message time) is completed, s [0.05 .. 600.0]
    timeout: 2.0
    # completed tracks with fewer observations are discarded [1 .. 100000]
    min_points: 5
    # completed tracks shorter than this are discarded, s [0.0 .. 3600.0]
    min_duration: 0.5
    # a track with this many observations is completed and continues anew [2 .. 10000000]
    max_points: 10000
    # also collect rows without a new detection (predictions)
    keep_coasted: false
    # tracks collected at once at most [1 .. 1000000]
    max_open_tracks: 1000
    # publish every stored track once at start (late joiners)
    republish_on_start: true
    # publish every stored track again when a subscriber joins
    republish_on_new_subscriber: true
    # tracks per message when republishing the store [1 .. 10000]
    republish_batch_size: 20
    # seconds between two republished batches (wall time) [0.001 .. 10.0]
    republish_period: 0.05
    # with no input for this long (wall time) every open track is completed, s [0.1 .. 3600.0]
    idle_flush_time: 5.0
    # complete, store and publish the open tracks on a graceful shutdown
    flush_on_shutdown: true
    # seconds between retries of a failed store write [0.01 .. 600.0]
    retry_period: 1.0
