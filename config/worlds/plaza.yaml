# pedsem_ros simulator world "plaza" (110 x 80 m; schema in docs/simulator.md).
# A shared plaza: a 12 m wide surface the vehicle drives slowly across (right-hand traffic), wide
# walking margins inside both edges, three 6 m crossings, shop and hall doors that open straight
# onto it (no sidewalk), and many jaywalkers (30 %). A 6 m service loop behind the hall has a
# raised sidewalk and a mid-block crossing to the hall's back door.
name: plaza
description: 'A shared plaza 12 m wide, right-hand traffic: wide walking margins inside its edges, three wide crossings,
  doors opening straight onto it, many jaywalkers; a 6 m service loop.'
frame_id: map
resolution: 0.5
bounds: [0.0, 0.0, 110.0, 80.0]
traffic_side: right
ground_truth: {region_margin: 3.0, entrance_radius: 1.5, entrance_merge_radius: 2.0}
areas: {}
roads:
- id: plaza
  width: 12.0
  points:
  - [8.0, 40.0]
  - [102.0, 40.0]
- id: service
  width: 6.0
  points:
  - [102.0, 40.0]
  - [102.0, 72.0]
  - [8.0, 72.0]
  - [8.0, 40.0]
  interpolation: linear
walkways:
- {id: plaza_margin_n, road: plaza, side: left, from: 0.0, to: 90.0, offset: 1.5, width: 2.4}
- {id: plaza_margin_s, road: plaza, side: right, from: 0.0, to: 90.0, offset: 1.5, width: 2.4}
- {id: service_margin_s, road: service, side: left, from: 34.0, to: 127.0, offset: 0.8, width: 1.2}
- {id: service_margin_w, road: service, side: left, from: 127.0, to: 154.0, offset: 0.8, width: 1.2}
- {id: service_sidewalk_n, road: service, side: right, from: 34.0, to: 124.0, offset: -1.0, width: 1.6}
crossings:
- {id: plaza_x_w, road: plaza, at: 22.0, width: 6.0}
- {id: plaza_x_c, road: plaza, at: 47.0, width: 6.0}
- {id: plaza_x_e, road: plaza, at: 72.0, width: 6.0}
- {id: service_x, road: service, at: 84.0, width: 3.0}
buildings:
- id: shops_w
  polygon:
  - [10.0, 4.0]
  - [45.0, 4.0]
  - [45.0, 32.0]
  - [10.0, 32.0]
  height: 10.0
- id: shops_e
  polygon:
  - [55.0, 4.0]
  - [100.0, 4.0]
  - [100.0, 32.0]
  - [55.0, 32.0]
  height: 12.0
- id: hall
  polygon:
  - [20.0, 50.0]
  - [90.0, 50.0]
  - [90.0, 64.0]
  - [20.0, 64.0]
  height: 15.0
footpaths:
- id: fp_s0
  from: shops_w
  points:
  - [18.0, 32.0]
  - [18.0, 33.7]
  weight: 1.5
- id: fp_s1
  from: shops_w
  points:
  - [36.0, 32.0]
  - [36.0, 33.7]
  weight: 1.5
- id: fp_s2
  from: shops_e
  points:
  - [62.0, 32.0]
  - [62.0, 33.7]
  weight: 1.5
- id: fp_s3
  from: shops_e
  points:
  - [84.0, 32.0]
  - [84.0, 33.7]
  weight: 1.5
- id: fp_n0
  from: hall
  points:
  - [30.0, 50.0]
  - [30.0, 46.3]
  weight: 2.0
- id: fp_n1
  from: hall
  points:
  - [58.0, 50.0]
  - [58.0, 46.3]
  weight: 2.0
- id: fp_n2
  from: hall
  points:
  - [80.0, 50.0]
  - [80.0, 46.3]
  weight: 2.0
- id: fp_hall_back
  from: hall
  points:
  - [50.0, 64.0]
  - [50.0, 68.7]
  weight: 1.0
- id: fp_gate_n
  from: gate
  points:
  - [70.0, 79.5]
  - [70.0, 75.3]
  weight: 1.0
clutter:
- kind: bench
  at:
  - [50.0, 33.0]
  yaw: 0.0
- kind: tree
  at:
  - [95.0, 60.0]
  - [14.0, 60.0]
vehicle:
  route:
  - [8.0, 40.0]
  - [102.0, 40.0]
  - [102.0, 72.0]
  - [8.0, 72.0]
  closed: true
  lane_offset: 1.2
  turn_radius: 4.0
  cruise_speed: 3.0
  turn_speed: 1.8
  stops:
  - at: [40.0, 40.0]
    duration: 4.0
pedestrians: {arrival_rate_per_min: 10.0, group_fraction: 0.3, standing_fraction: 0.1, jaywalker_fraction: 0.3}
