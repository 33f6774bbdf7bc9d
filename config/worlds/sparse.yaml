# pedsem_ros simulator world "sparse" (200 x 70 m; schema in docs/simulator.md).
# A sparse site, left-hand traffic: a long 10 m road with a sidewalk on its south side only
# (raised, outside the kerb) and one T-junction, a curved 5 m lane with walking margins inside its
# edges and a mid-block crossing, a back road and an east road to close the vehicle's loop. The
# west half of the main road is never driven: seen from the junction only, or not at all.
name: sparse
description: 'A sparse site: a long 10 m road with one junction, a curved 5 m lane with a mid-block crossing, a
  one-sided sidewalk, left-hand traffic; most of the main road is never driven.'
frame_id: map
resolution: 0.5
bounds: [0.0, 0.0, 200.0, 70.0]
traffic_side: left
ground_truth: {region_margin: 3.0, entrance_radius: 1.5, entrance_merge_radius: 2.0}
areas: {}
roads:
- id: main
  width: 10.0
  points:
  - [5.0, 12.0]
  - [195.0, 12.0]
- id: lane
  width: 5.0
  points:
  - [100.0, 12.0]
  - [108.0, 34.0]
  - [128.0, 52.0]
  - [150.0, 60.0]
- id: back
  width: 6.0
  points:
  - [150.0, 60.0]
  - [195.0, 60.0]
- id: east
  width: 7.0
  points:
  - [195.0, 12.0]
  - [195.0, 60.0]
walkways:
- {id: main_sidewalk_s, road: main, side: right, from: 1.0, to: 186.0, offset: -1.2, width: 2.0}
- {id: main_margin_n, road: main, side: left, from: 55.0, to: 170.0, offset: 0.8, width: 1.4}
- {id: lane_margin_w, road: lane, side: left, from: 5.0, to: 74.18, offset: 0.6, width: 1.0}
- {id: lane_margin_e, road: lane, side: right, from: 5.0, to: 74.18, offset: 0.6, width: 1.0}
- {id: back_margin_s, road: back, side: right, from: 0.0, to: 40.0, offset: 0.7, width: 1.2}
- {id: back_sidewalk_n, road: back, side: left, from: 2.0, to: 42.0, offset: -1.0, width: 1.6}
crossings:
- {id: main_x, road: main, at: 55.0, width: 4.0}
- {id: lane_midblock, road: lane, at: 40.8, width: 3.0}
- {id: back_x, road: back, at: 25.0, width: 3.0}
buildings:
- id: barn
  polygon:
  - [70.0, 30.0]
  - [95.0, 30.0]
  - [95.0, 50.0]
  - [70.0, 50.0]
  height: 8.0
- id: store
  polygon:
  - [150.0, 22.0]
  - [180.0, 22.0]
  - [180.0, 45.0]
  - [150.0, 45.0]
  height: 10.0
footpaths:
- id: fp_gate_sw
  from: gate
  points:
  - [12.0, 1.0]
  - [12.0, 6.7]
  weight: 1.0
- id: fp_gate_s
  from: gate
  points:
  - [140.0, 1.0]
  - [140.0, 6.7]
  weight: 1.0
- id: fp_gate_n
  from: gate
  points:
  - [60.0, 40.0]
  - [60.0, 17.2]
  weight: 1.0
- id: fp_barn
  from: barn
  points:
  - [95.0, 40.0]
  - [105.34, 34.8]
  weight: 1.5
- id: fp_store
  from: store
  points:
  - [160.0, 22.0]
  - [160.0, 17.2]
  weight: 1.0
- id: fp_store_lane
  from: store
  points:
  - [150.0, 35.0]
  - [138.82, 53.71]
  weight: 1.0
- id: fp_gate_ne
  from: gate
  points:
  - [185.0, 69.0]
  - [185.0, 63.3]
  weight: 1.0
clutter:
- kind: tree
  at:
  - [40.0, 30.0]
  - [120.0, 40.0]
  - [30.0, 3.0]
- kind: pole
  from: [20.0, 4.5]
  to: [180.0, 4.5]
  spacing: 32.0
vehicle:
  route:
  - [100.0, 12.0]
  - [195.0, 12.0]
  - [195.0, 60.0]
  - [150.0, 60.0]
  - [144.07, 58.26]
  - [138.19, 56.35]
  - [132.43, 54.11]
  - [126.88, 51.4]
  - [121.63, 48.13]
  - [116.77, 44.31]
  - [112.4, 39.95]
  - [108.65, 35.04]
  - [105.68, 29.63]
  - [103.4, 23.88]
  - [101.58, 17.98]
  closed: true
  lane_offset: 1.1
  turn_radius: 4.0
  cruise_speed: 4.5
  turn_speed: 2.0
  stops:
  - at: [150.0, 12.0]
    duration: 3.0
pedestrians: {arrival_rate_per_min: 5.0, group_fraction: 0.15, standing_fraction: 0.05, jaywalker_fraction: 0.05}
