generator: sensors
world: campus
seed: 7
duration_s: 150.0
start_time: 1700000000.0
agents: 92
counts:
  odom: 7501
  localization/pose: 1193
  ground_truth/vehicle: 7501
  scan: 2250
  ground_truth/pedestrians: 2250
  ground_truth/pedestrians_base: 2250
  lidar/points: 1875
  camera/image_raw/compressed: 750
  camera/camera_info: 750
config:
  laser:
    frame_id: laser
    pose:
    - 1.9
    - 0.0
    - 0.35
    - 0.0
    - 0.0
    - 0.0
    fov_deg: 270.0
    resolution_deg: 0.5
    rate_hz: 15.0
    range_min: 0.05
    range_max: 30.0
    range_noise_std: 0.015
    range_resolution: 0.001953125
    dropout_prob: 0.01
    far_dropout: 0.3
    intensities: false
  lidar:
    frame_id: lidar
    pose:
    - 1.95
    - 0.0
    - 0.9
    - 0.0
    - 0.0
    - 0.0
    fov_deg: 85.0
    resolution_deg: 0.5
    rate_hz: 12.5
    layer_pitch_deg:
    - -1.2
    - -0.4
    - 0.4
    - 1.2
    range_min: 0.5
    range_max: 40.0
    range_noise_std: 0.03
    range_resolution: 0.04
    dropout_prob: 0.02
    far_dropout: 0.4
    point_resolution: 0.00390625
  camera:
    frame_id: camera_optical
    pose:
    - 1.8
    - 0.0
    - 1.25
    - -1.5707963267948966
    - 0.0
    - -1.5707963267948966
    width: 320
    height: 240
    hfov_deg: 60.0
    rate_hz: 5.0
    fmt: jpeg
    jpeg_quality: 65
    max_distance: 120.0
    noise_std: 2.0
    blur_sigma: 0.6
  odometry:
    rate_hz: 50.0
    speed_scale_std: 0.01
    speed_noise_std: 0.03
    gyro_bias_std: 0.001
    gyro_bias_walk: 0.0001
    yaw_rate_noise_std: 0.005
  localisation:
    rate_hz: 8.0
    position_std: 0.08
    yaw_std: 0.01
    correlation_time_s: 1.0
    jump_rate_per_min: 0.4
    jump_std: 1.0
    jump_yaw_std: 0.04
    jump_duration_s:
    - 1.0
    - 4.0
    dropout_rate_per_min: 0.4
    dropout_duration_s:
    - 1.0
    - 5.0
  vehicle:
    cruise_speed: null
    turn_speed: null
    max_accel: 0.8
    max_decel: 1.2
    random_stop_rate_per_km: 1.0
    random_stop_duration_s:
    - 2.0
    - 8.0
    start_station: 0.0
  pedestrians:
    arrival_rate_per_min: 20.0
  start_time: 1700000000.0
  crowd_dt: 0.1
  compress: true
