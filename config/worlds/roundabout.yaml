# pedsem_ros simulator world "roundabout" (120 x 100 m; schema in docs/simulator.md).
# A roundabout (ring 8 m wide, centreline radius 16 m) with four arms 6-10 m wide, left-hand
# traffic (clockwise). A raised sidewalk 1 m outside the ring's kerb between the arms; raised
# sidewalks or inside walking margins on the arms; a crossing on three arms next to the ring. The
# vehicle comes in from the west, drives the ring for a lap and a quarter, leaves north and returns
# on an outer road: the east and south arms are seen only from the ring.
name: roundabout
description: 'A roundabout with four arms 6-10 m wide, left-hand traffic: a raised ring sidewalk, crossings on every
  arm, two dead-end arms the vehicle never drives.'
frame_id: map
resolution: 0.5
bounds: [0.0, 0.0, 120.0, 100.0]
traffic_side: left
ground_truth: {region_margin: 3.0, entrance_radius: 1.5, entrance_merge_radius: 2.0}
areas: {}
roads:
- id: ring
  width: 8.0
  points:
  - &id001 [44.0, 50.0]
  - [44.545, 54.141]
  - [46.144, 58.0]
  - [48.686, 61.314]
  - [52.0, 63.856]
  - [55.859, 65.455]
  - [60.0, 66.0]
  - [64.141, 65.455]
  - [68.0, 63.856]
  - [71.314, 61.314]
  - [73.856, 58.0]
  - [75.455, 54.141]
  - [76.0, 50.0]
  - [75.455, 45.859]
  - [73.856, 42.0]
  - [71.314, 38.686]
  - [68.0, 36.144]
  - [64.141, 34.545]
  - [60.0, 34.0]
  - [55.859, 34.545]
  - [52.0, 36.144]
  - [48.686, 38.686]
  - [46.144, 42.0]
  - [44.545, 45.859]
  - *id001
- id: arm_w
  width: 10.0
  points:
  - [8.0, 50.0]
  - [44.0, 50.0]
- id: arm_n
  width: 7.0
  points:
  - [60.0, 66.0]
  - [60.0, 92.0]
- id: arm_e
  width: 6.0
  points:
  - [76.0, 50.0]
  - [116.0, 50.0]
- id: arm_s
  width: 9.0
  points:
  - [60.0, 34.0]
  - [60.0, 4.0]
- id: outer
  width: 7.0
  points:
  - [60.0, 92.0]
  - [8.0, 92.0]
  - [8.0, 50.0]
  interpolation: linear
walkways:
- {id: ring_sw_wn, road: ring, side: left, from: 4.64, to: 22.3, offset: -1.0, width: 1.6}
- {id: ring_sw_ne, road: ring, side: left, from: 27.96, to: 47.74, offset: -1.0, width: 1.6}
- {id: ring_sw_es, road: ring, side: left, from: 52.78, to: 71.15, offset: -1.0, width: 1.6}
- {id: ring_sw_sw, road: ring, side: left, from: 79.63, to: 95.88, offset: -1.0, width: 1.6}
- {id: w_north, road: arm_w, side: left, from: 3.0, to: 32.18, offset: -1.0, width: 1.6}
- {id: w_south, road: arm_w, side: right, from: 3.0, to: 32.18, offset: -1.0, width: 1.6}
- {id: n_margin_w, road: arm_n, side: left, from: 4.53, to: 22.0, offset: 0.8, width: 1.2}
- {id: e_margin_n, road: arm_e, side: left, from: 4.57, to: 38.0, offset: 0.7, width: 1.2}
- {id: e_margin_s, road: arm_e, side: right, from: 4.57, to: 38.0, offset: 0.7, width: 1.2}
- {id: s_east, road: arm_s, side: left, from: 3.97, to: 27.0, offset: -1.0, width: 1.6}
- {id: s_west, road: arm_s, side: right, from: 3.97, to: 27.0, offset: -1.0, width: 1.6}
crossings:
- {id: cross_w, road: arm_w, at: 30.38, width: 4.0}
- {id: cross_e, road: arm_e, at: 6.12, width: 3.0}
- {id: cross_s, road: arm_s, at: 5.77, width: 4.0}
buildings:
- id: hall_nw
  polygon:
  - [16.0, 60.0]
  - [36.0, 60.0]
  - [36.0, 84.0]
  - [16.0, 84.0]
  height: 12.0
- id: hall_se
  polygon:
  - [80.0, 8.0]
  - [110.0, 8.0]
  - [110.0, 38.0]
  - [80.0, 38.0]
  height: 16.0
footpaths:
- id: fp_hall_nw
  from: hall_nw
  points:
  - [26.0, 60.0]
  - [26.0, 55.3]
  weight: 2.0
- id: fp_hall_se
  from: hall_se
  points:
  - [90.0, 38.0]
  - [106.0, 46.8]
  weight: 2.0
- id: fp_hall_se_w
  from: hall_se
  points:
  - [80.0, 24.0]
  - [64.8, 9.0]
  weight: 1.5
- id: fp_gate_sw
  from: gate
  points:
  - [20.0, 38.0]
  - [20.0, 44.7]
  weight: 1.0
- id: fp_gate_s
  from: gate
  points:
  - [50.0, 6.0]
  - [55.2, 4.0]
  weight: 1.0
- id: fp_gate_e
  from: gate
  points:
  - [112.0, 60.0]
  - [110.0, 53.2]
  weight: 1.0
- id: fp_gate_n
  from: gate
  points:
  - [52.0, 80.0]
  - [56.3, 80.0]
  weight: 1.0
clutter:
- kind: tree
  at:
  - [60.0, 50.0]
  - [65.0, 53.0]
- kind: bench
  at:
  - [56.0, 46.0]
- kind: pole
  at:
  - [40.0, 40.0]
  - [80.0, 60.0]
  - [46.0, 70.0]
vehicle:
  route:
  - [8.0, 50.0]
  - [44.0, 50.0]
  - [44.96, 55.47]
  - [47.74, 60.28]
  - [52.0, 63.86]
  - [57.22, 65.76]
  - [62.78, 65.76]
  - [68.0, 63.86]
  - [72.26, 60.28]
  - [75.04, 55.47]
  - [76.0, 50.0]
  - [75.04, 44.53]
  - [72.26, 39.72]
  - [68.0, 36.14]
  - [62.78, 34.24]
  - [57.22, 34.24]
  - [52.0, 36.14]
  - [47.74, 39.72]
  - [44.96, 44.53]
  - [44.0, 50.0]
  - [44.96, 55.47]
  - [47.74, 60.28]
  - [52.0, 63.86]
  - [57.22, 65.76]
  - [60.0, 66.0]
  - [60.0, 92.0]
  - [8.0, 92.0]
  closed: true
  lane_offset: 1.4
  turn_radius: 4.0
  cruise_speed: 4.0
  turn_speed: 2.0
  stops:
  - at: [30.0, 50.0]
    duration: 3.0
pedestrians: {arrival_rate_per_min: 8.0, group_fraction: 0.2, standing_fraction: 0.06, jaywalker_fraction: 0.08}
