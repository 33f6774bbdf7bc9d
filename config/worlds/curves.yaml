# pedsem_ros simulator world "curves" (130 x 82 m; schema in docs/simulator.md).
# A loop of an S-curve (8 m), a diagonal (6 m), a narrow lane (5 m) and a bend (7 m), right-hand
# traffic. Sidewalks on one side only, raised outside the kerb (negative offset) beside walking
# margins inside the edge; a footpath that joins a raised sidewalk (so its flow enters the road at
# the crossings, not where it meets the sidewalk); a mid-block crossing on the 5 m lane.
name: curves
description: 'Curved and diagonal roads 5-8 m wide, right-hand traffic: raised one-sided sidewalks outside the kerb,
  a footpath joining a sidewalk, a mid-block crossing on a 5 m lane.'
frame_id: map
resolution: 0.5
bounds: [0.0, 0.0, 130.0, 82.0]
traffic_side: right
ground_truth: {region_margin: 3.0, entrance_radius: 1.5, entrance_merge_radius: 2.0}
areas: {}
roads:
- id: s_curve
  width: 8.0
  points:
  - [12.0, 20.0]
  - [45.0, 13.0]
  - [80.0, 24.0]
  - [118.0, 16.0]
- id: diagonal
  width: 6.0
  points:
  - [118.0, 16.0]
  - [96.0, 70.0]
  interpolation: linear
- id: lane
  width: 5.0
  points:
  - [96.0, 70.0]
  - [20.0, 70.0]
- id: west_bend
  width: 7.0
  points:
  - [20.0, 70.0]
  - [8.0, 46.0]
  - [12.0, 20.0]
walkways:
- {id: curve_sidewalk_s, road: s_curve, side: right, from: 6.0, to: 102.14, offset: -1.0, width: 1.6}
- {id: curve_margin_n, road: s_curve, side: left, from: 0.0, to: 62.0, offset: 0.8, width: 1.4}
- {id: diag_margin, road: diagonal, side: left, from: 6.0, to: 58.3, offset: 0.7, width: 1.2}
- {id: lane_sidewalk_n, road: lane, side: right, from: 4.0, to: 72.0, offset: -0.9, width: 1.4}
- {id: lane_margin_s, road: lane, side: left, from: 0.0, to: 76.0, offset: 0.6, width: 1.0}
- {id: west_sidewalk, road: west_bend, side: left, from: 0.0, to: 53.59, offset: -1.0, width: 1.6}
crossings:
- {id: lane_midblock, road: lane, at: 38.0, width: 3.0}
- {id: curve_crossing, road: s_curve, at: 60.0, width: 4.0}
buildings:
- id: library
  polygon:
  - [40.0, 34.0]
  - [70.0, 34.0]
  - [70.0, 56.0]
  - [40.0, 56.0]
  height: 14.0
- id: south_block
  polygon:
  - [20.0, -0.0]
  - [55.0, -0.0]
  - [55.0, 4.0]
  - [20.0, 4.0]
  height: 9.0
footpaths:
- id: fp_curve_north
  from: gate
  points:
  - [60.0, 31.0]
  - [68.1, 25.08]
  weight: 2.0
- id: fp_into_sidewalk
  from: south_block
  points:
  - [37.0, 4.0]
  - [36.86, 8.64]
  weight: 2.0
- id: fp_library
  from: library
  points:
  - [55.0, 56.0]
  - [55.0, 67.3]
  weight: 2.5
- id: fp_north_gate
  from: gate
  points:
  - [58.0, 80.0]
  - [58.0, 72.8]
  weight: 1.5
- id: fp_diag
  from: gate
  points:
  - [90.0, 40.0]
  - [107.49, 33.31]
  weight: 1.0
- id: fp_west
  from: gate
  points:
  - [24.0, 46.0]
  - [11.76, 45.44]
  weight: 1.0
clutter:
- kind: tree
  at:
  - [30.0, 40.0]
  - [80.0, 45.0]
- kind: pole
  at:
  - [62.0, 6.0]
  - [100.0, 8.0]
- kind: bin
  at:
  - [75.0, 60.0]
vehicle:
  route:
  - [12.0, 20.0]
  - [19.96, 17.1]
  - [28.05, 14.6]
  - [36.37, 13.02]
  - [44.82, 12.98]
  - [53.08, 14.84]
  - [61.02, 17.77]
  - [68.9, 20.9]
  - [76.98, 23.42]
  - [85.38, 24.4]
  - [93.8, 23.65]
  - [102.04, 21.68]
  - [110.08, 19.0]
  - [118.0, 16.0]
  - [107.0, 43.0]
  - [96.0, 70.0]
  - [70.67, 70.0]
  - [45.33, 70.0]
  - [20.0, 70.0]
  - [15.04, 62.57]
  - [10.73, 54.76]
  - [8.04, 46.27]
  - [7.91, 37.36]
  - [9.57, 28.6]
  closed: true
  lane_offset: 1.1
  turn_radius: 4.0
  cruise_speed: 4.0
  turn_speed: 2.0
  stops:
  - at: [66.0, 70.0]
    duration: 3.0
pedestrians: {arrival_rate_per_min: 8.0, group_fraction: 0.2, standing_fraction: 0.06, jaywalker_fraction: 0.08}
