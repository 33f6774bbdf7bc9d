name: campus
description: Campus loop with a long road (area A) and a junction with a crossing
  (area B).
frame_id: map
resolution: 0.5
bounds: [0.0, 0.0, 280.0, 175.0]
traffic_side: left
ground_truth: {region_margin: 3.0, entrance_radius: 1.5, entrance_merge_radius: 2.0}
areas:
  A: [23.0, 15.0, 192.0, 65.0]
  B: [192.5, 17.5, 237.5, 62.5]
roads:
- id: main_road
  width: 7.0
  points:
  - [17.0, 40.0]
  - [270.0, 40.0]
- id: east_road
  width: 7.0
  points:
  - [215.0, 5.0]
  - [215.0, 153.0]
- id: north_road
  width: 6.0
  points:
  - [17.0, 150.0]
  - [218.0, 150.0]
- id: west_road
  width: 6.0
  points:
  - [20.0, 37.0]
  - [20.0, 153.0]
walkways:
- {id: main_n, road: main_road, side: left, from: 5.2, to: 195.3, offset: 0.8, width: 1.4}
- {id: main_s, road: main_road, side: right, from: 0.8, to: 195.3, offset: 0.8, width: 1.4}
- {id: main_ne, road: main_road, side: left, from: 200.7, to: 253.0, offset: 0.8,
  width: 1.4}
- {id: main_se, road: main_road, side: right, from: 200.7, to: 253.0, offset: 0.8,
  width: 1.4}
- {id: east_nw, road: east_road, side: left, from: 37.7, to: 142.8, offset: 0.8, width: 1.4}
- {id: east_ne, road: east_road, side: right, from: 37.7, to: 147.2, offset: 0.8,
  width: 1.4}
- {id: east_sw, road: east_road, side: left, from: 0.0, to: 32.3, offset: 0.8, width: 1.4}
- {id: east_se, road: east_road, side: right, from: 0.0, to: 32.3, offset: 0.8, width: 1.4}
- {id: north_s, road: north_road, side: right, from: 5.2, to: 195.3, offset: 0.8,
  width: 1.4}
- {id: north_n, road: north_road, side: left, from: 0.8, to: 200.7, offset: 0.8, width: 1.4}
- {id: west_e, road: west_road, side: right, from: 5.7, to: 110.8, offset: 0.8, width: 1.4}
- {id: west_w, road: west_road, side: left, from: 0.3, to: 115.2, offset: 0.8, width: 1.4}
crossings:
- {id: b_crossing, road: east_road, at: 49.0, width: 4.0}
- {id: n_crossing, road: north_road, at: 103.0, width: 4.0}
- {id: e_crossing, road: main_road, at: 229.0, width: 4.0}
buildings:
- id: EA1
  polygon:
  - [28, 50]
  - [62, 50]
  - [62, 72]
  - [28, 72]
  height: 14.0
  color: [170, 180, 190]
- id: EA2
  polygon:
  - [72, 52]
  - [112, 52]
  - [112, 80]
  - [72, 80]
  height: 18.0
  color: [150, 160, 175]
- id: EA3
  polygon:
  - [122, 50]
  - [150, 50]
  - [150, 68]
  - [122, 68]
  height: 10.0
  color: [185, 175, 160]
- id: EA4
  polygon:
  - [160, 50]
  - [196, 50]
  - [196, 76]
  - [160, 76]
  height: 16.0
  color: [160, 170, 150]
- id: SA1
  polygon:
  - [30, 8]
  - [82, 8]
  - [82, 29]
  - [30, 29]
  height: 12.0
  color: [140, 150, 170]
- id: SA2
  polygon:
  - [97, 10]
  - [120, 10]
  - [120, 28]
  - [97, 28]
  height: 9.0
  color: [175, 165, 150]
- id: SA3
  polygon:
  - [125, 6]
  - [170, 6]
  - [170, 28]
  - [125, 28]
  height: 15.0
  color: [165, 175, 185]
- id: SA4
  polygon:
  - [178, 8]
  - [205, 8]
  - [205, 28]
  - [178, 28]
  height: 11.0
  color: [150, 140, 140]
- id: BE1
  polygon:
  - [225, 48]
  - [255, 48]
  - [255, 75]
  - [225, 75]
  height: 20.0
  color: [180, 185, 175]
- id: BE2
  polygon:
  - [224, 8]
  - [262, 8]
  - [262, 28]
  - [224, 28]
  height: 12.0
  color: [155, 165, 160]
- id: I1
  polygon:
  - [40, 95]
  - [100, 95]
  - [100, 135]
  - [40, 135]
  height: 16.0
  color: [170, 160, 170]
- id: I2
  polygon:
  - [118, 90]
  - [190, 90]
  - [190, 136]
  - [118, 136]
  height: 22.0
  color: [160, 175, 180]
- id: N1
  polygon:
  - [40, 158]
  - [90, 158]
  - [90, 172]
  - [40, 172]
  height: 12.0
  color: [175, 170, 165]
- id: N2
  polygon:
  - [130, 158]
  - [195, 158]
  - [195, 172]
  - [130, 172]
  height: 14.0
  color: [150, 155, 170]
footpaths:
- id: fp_ea1
  from: EA1
  points:
  - [45.0, 50.0]
  - [45.0, 43.2]
  weight: 2.5
- id: fp_ea2
  from: EA2
  points:
  - [92.0, 52.0]
  - [92.0, 43.2]
  weight: 3.0
- id: fp_ea4
  from: EA4
  points:
  - [175.0, 50.0]
  - [175.0, 43.2]
  weight: 2.5
- id: fp_sa1
  from: SA1
  points:
  - [60.0, 29.0]
  - [60.0, 36.8]
  weight: 2.5
- id: fp_sa3
  from: SA3
  points:
  - [135.0, 28.0]
  - [135.0, 36.8]
  weight: 2.5
- id: fp_b_west
  from: EA4
  points:
  - [196.0, 62.0]
  - [204.0, 62.0]
  - [211.2, 54.0]
  weight: 3.0
- id: fp_b_east
  from: BE1
  points:
  - [225.0, 56.0]
  - [218.8, 54.0]
  weight: 3.0
- id: fp_be2
  from: BE2
  points:
  - [240.0, 28.0]
  - [240.0, 36.8]
  weight: 1.0
- id: fp_i1
  from: I1
  points:
  - [70.0, 135.0]
  - [70.0, 147.3]
  weight: 1.0
- id: fp_i2
  from: I2
  points:
  - [125.0, 136.0]
  - [121.0, 146.8]
  weight: 1.0
- id: fp_n1
  from: N1
  points:
  - [65.0, 158.0]
  - [65.0, 152.8]
  weight: 1.0
- id: fp_n_gate
  from: gate
  points:
  - [120.0, 174.5]
  - [120.0, 153.3]
  weight: 1.0
- id: fp_n2
  from: N2
  points:
  - [160.0, 158.0]
  - [160.0, 152.8]
  weight: 1.0
- id: fp_w_gate
  from: gate
  points:
  - [0.5, 100.0]
  - [16.8, 100.0]
  weight: 1.0
clutter:
- kind: pole
  from: [30.0, 35.3]
  to: [205.0, 35.3]
  spacing: 25.0
- kind: pole
  from: [219.5, 60.0]
  to: [219.5, 140.0]
  spacing: 25.0
- kind: pole
  from: [35.0, 146.2]
  to: [200.0, 146.2]
  spacing: 30.0
- kind: tree
  from: [30.0, 46.5]
  to: [40.0, 46.5]
  spacing: 10.0
- kind: tree
  from: [52.0, 46.5]
  to: [86.0, 46.5]
  spacing: 11.0
- kind: tree
  from: [100.0, 46.5]
  to: [168.0, 46.5]
  spacing: 12.0
- kind: tree
  from: [182.0, 46.5]
  to: [194.0, 46.5]
  spacing: 12.0
- kind: tree
  from: [24.5, 60.0]
  to: [24.5, 140.0]
  spacing: 16.0
- kind: tree
  from: [14.0, 50.0]
  to: [14.0, 95.0]
  spacing: 15.0
- kind: bin
  at:
  - [48.5, 45.0]
  - [95.5, 45.0]
  - [171.5, 45.0]
  - [63.5, 34.5]
  - [131.5, 34.5]
- kind: bollard
  at:
  - [210.3, 50.0]
  - [210.3, 58.5]
  - [219.7, 50.0]
  - [219.7, 58.5]
- kind: pole
  at:
  - [209.8, 46.0]
  - [220.3, 46.5]
  radius: 0.05
  height: 2.6
- kind: bench
  at:
  - [110.0, 33.5]
  - [30.0, 45.5]
  yaw: 0.0
- kind: hedge
  at:
  - [150.0, 33.8]
  - [80.0, 45.8]
  length: 6.0
  yaw: 0.0
- kind: parked_vehicle
  at:
  - [228.0, 31.5]
  - [233.0, 31.5]
  - [250.0, 31.5]
  - [255.0, 31.5]
  yaw: 0.0
- kind: parked_vehicle
  at:
  - [89.5, 13.0]
  - [89.5, 19.0]
  - [89.5, 25.0]
  yaw: 1.5708
vehicle:
  route:
  - [20.0, 40.0]
  - [215.0, 40.0]
  - [215.0, 150.0]
  - [20.0, 150.0]
  closed: true
  lane_offset: 1.2
  turn_radius: 5.0
  cruise_speed: 4.5
  turn_speed: 2.2
  stops:
  - at: [205.0, 40.0]
    duration: 4.0
  - at: [215.0, 48.0]
    duration: 3.0
  - at: [20.0, 145.0]
    duration: 2.0
pedestrians: {arrival_rate_per_min: 8.0, group_fraction: 0.2, standing_fraction: 0.06,
  jaywalker_fraction: 0.08}
