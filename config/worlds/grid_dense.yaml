# pedsem_ros simulator world "grid_dense" (90 x 62 m; schema in docs/simulator.md).
# Dense junctions: two city blocks between five 7 m streets that meet in six four-way junctions,
# right-hand traffic. Raised sidewalks 1 m outside the kerb run round each block; five crossings
# (one mid-block between the blocks, four to gates outside); doors join the block sidewalks.
name: grid_dense
description: 'A dense grid: two blocks 35 m apart, six four-way junctions of 7 m streets, right-hand traffic, raised
  sidewalks around the blocks, five crossings.'
frame_id: map
resolution: 0.5
bounds: [0.0, 0.0, 90.0, 62.0]
traffic_side: right
ground_truth: {region_margin: 3.0, entrance_radius: 1.5, entrance_merge_radius: 2.0}
areas: {}
roads:
- id: h0
  width: 7.0
  points:
  - [4.0, 17.0]
  - [86.0, 17.0]
- id: h1
  width: 7.0
  points:
  - [4.0, 52.0]
  - [86.0, 52.0]
- id: v0
  width: 7.0
  points:
  - [10.0, 4.0]
  - [10.0, 58.0]
- id: v1
  width: 7.0
  points:
  - [45.0, 4.0]
  - [45.0, 58.0]
- id: v2
  width: 7.0
  points:
  - [80.0, 4.0]
  - [80.0, 58.0]
walkways:
- {id: a_s, road: h0, side: left, from: 10.5, to: 36.5, offset: -1.0, width: 1.6}
- {id: a_n, road: h1, side: right, from: 10.5, to: 36.5, offset: -1.0, width: 1.6}
- {id: a_w, road: v0, side: right, from: 17.5, to: 43.5, offset: -1.0, width: 1.6}
- {id: a_e, road: v1, side: left, from: 17.5, to: 43.5, offset: -1.0, width: 1.6}
- {id: b_s, road: h0, side: left, from: 45.5, to: 71.5, offset: -1.0, width: 1.6}
- {id: b_n, road: h1, side: right, from: 45.5, to: 71.5, offset: -1.0, width: 1.6}
- {id: b_w, road: v1, side: right, from: 17.5, to: 43.5, offset: -1.0, width: 1.6}
- {id: b_e, road: v2, side: left, from: 17.5, to: 43.5, offset: -1.0, width: 1.6}
crossings:
- {id: x_v1_mid, road: v1, at: 30.5, width: 3.0}
- {id: x_h0, road: h0, at: 23.5, width: 4.0}
- {id: x_h1, road: h1, at: 58.5, width: 4.0}
- {id: x_v2, road: v2, at: 30.5, width: 3.0}
- {id: x_v0, road: v0, at: 36.0, width: 3.0}
buildings:
- id: block_a
  polygon:
  - [18.0, 24.0]
  - [37.0, 24.0]
  - [37.0, 44.0]
  - [18.0, 44.0]
  height: 18.0
- id: block_b
  polygon:
  - [53.0, 24.0]
  - [72.0, 24.0]
  - [72.0, 44.0]
  - [53.0, 44.0]
  height: 22.0
footpaths:
- id: fp_gate_s
  from: gate
  points:
  - [27.5, 1.5]
  - [27.5, 13.2]
  weight: 1.5
- id: fp_gate_n
  from: gate
  points:
  - [62.5, 61.0]
  - [62.5, 55.8]
  weight: 1.5
- id: fp_gate_e
  from: gate
  points:
  - [89.0, 34.5]
  - [83.8, 34.5]
  weight: 1.0
- id: fp_gate_w
  from: gate
  points:
  - [1.0, 40.0]
  - [6.2, 40.0]
  weight: 1.0
- id: fp_a_door
  from: block_a
  points:
  - [32.0, 24.0]
  - [32.0, 20.8]
  weight: 2.0
- id: fp_b_door
  from: block_b
  points:
  - [60.0, 44.0]
  - [60.0, 48.2]
  weight: 2.0
- id: fp_b_side
  from: block_b
  points:
  - [72.0, 30.0]
  - [76.2, 30.0]
  weight: 1.0
clutter:
- kind: pole
  at:
  - [16.0, 28.0]
  - [74.0, 40.0]
  - [50.5, 11.0]
- kind: bin
  at:
  - [39.0, 30.0]
vehicle:
  route:
  - [10.0, 17.0]
  - [80.0, 17.0]
  - [80.0, 52.0]
  - [10.0, 52.0]
  closed: true
  lane_offset: 1.2
  turn_radius: 3.5
  cruise_speed: 4.0
  turn_speed: 2.0
  stops:
  - at: [45.0, 17.0]
    duration: 3.0
  - at: [45.0, 52.0]
    duration: 3.0
pedestrians: {arrival_rate_per_min: 10.0, group_fraction: 0.2, standing_fraction: 0.06, jaywalker_fraction: 0.08}
