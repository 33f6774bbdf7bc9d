# Settings of the pedsem_ros simulator (pedsem simulate sensors|tracks --profile NAME).
# `default` spells out the built-in defaults (a test checks they match the code); other profiles
# override some of them. Units: m, s, Hz, degrees where a name ends in _deg, rad for poses.
# Sensor poses are [x, y, z, roll, pitch, yaw] in base_link (origin under the rear axle).
sensors:
  default:
    laser:                       # 2D LaserScan at shin height (frame laser)
      frame_id: laser
      pose: [1.9, 0.0, 0.35, 0.0, 0.0, 0.0]
      fov_deg: 270.0
      resolution_deg: 0.5
      rate_hz: 15.0
      range_min: 0.05
      range_max: 30.0
      range_noise_std: 0.015
      range_resolution: 0.001953125
      dropout_prob: 0.01
      far_dropout: 0.3
      intensities: true
    lidar:                       # 4-layer PointCloud2 like the SICK LD-MRS at waist height (frame lidar)
      frame_id: lidar
      pose: [1.95, 0.0, 0.9, 0.0, 0.0, 0.0]
      fov_deg: 100.0
      resolution_deg: 0.25
      rate_hz: 12.5
      layer_pitch_deg: [-1.2, -0.4, 0.4, 1.2]
      range_min: 0.5
      range_max: 50.0
      range_noise_std: 0.03
      range_resolution: 0.04
      dropout_prob: 0.02
      far_dropout: 0.4
      point_resolution: 0.00390625
    camera:                      # pinhole webcam, level, optical frame camera_optical
      frame_id: camera_optical
      pose: [1.8, 0.0, 1.25, -1.5707963267948966, 0.0, -1.5707963267948966]
      width: 320
      height: 240
      hfov_deg: 60.0
      rate_hz: 5.0
      fmt: jpeg
      jpeg_quality: 80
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
      jump_duration_s: [1.0, 4.0]
      dropout_rate_per_min: 0.4
      dropout_duration_s: [1.0, 5.0]
    start_time: 1700000000.0
    crowd_dt: 0.1
    compress: true

  # The bundled demo bag (bags/demo_campus): every topic, but light enough to commit
  # (about 5 MB a minute): no scan intensities, the LD-MRS at 0.5 deg over 85 deg, jpeg at q 65.
  demo:
    pedestrians:
      arrival_rate_per_min: 20.0   # a busy hour, so that the short bag holds many people to detect
    laser:
      intensities: false
    lidar:
      resolution_deg: 0.5
      fov_deg: 85.0
      range_max: 40.0
    camera:
      jpeg_quality: 65

  # A richer camera for HOG experiments (not for committed bags: about 4x the bytes per frame).
  vga:
    camera:
      width: 640
      height: 480
      rate_hz: 10.0
