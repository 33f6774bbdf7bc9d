# pedsem_ros simulator world "diagonal" (100 x 80 m; schema in docs/simulator.md).
# An 11 m boulevard on the diagonal of a block of 6 m streets, left-hand traffic, so that its two
# junctions are acute. Walking margins inside the boulevard's edges and inside the streets, raised
# sidewalks outside the kerb of the south and north streets (gates join them), a 5 m crossing on the
# diagonal and a crossing on each of those streets. The vehicle drives the south and east streets
# and comes back along the boulevard.
name: diagonal
description: 'An 11 m boulevard on the diagonal of a block of 6 m streets, left-hand traffic: acute junctions, walking
  margins and raised sidewalks, footpaths that join sidewalks, a wide diagonal crossing.'
frame_id: map
resolution: 0.5
bounds: [0.0, 0.0, 100.0, 80.0]
traffic_side: left
ground_truth: {region_margin: 3.0, entrance_radius: 1.5, entrance_merge_radius: 2.0}
areas: {}
roads:
- id: boulevard
  width: 11.0
  points:
  - [6.0, 8.0]
  - [94.0, 72.0]
- id: south
  width: 6.0
  points:
  - [6.0, 8.0]
  - [94.0, 8.0]
- id: east
  width: 6.0
  points:
  - [94.0, 8.0]
  - [94.0, 72.0]
- id: north
  width: 6.0
  points:
  - [94.0, 72.0]
  - [6.0, 72.0]
- id: west
  width: 6.0
  points:
  - [6.0, 72.0]
  - [6.0, 8.0]
walkways:
- {id: blvd_margin_nw, road: boulevard, side: left, from: 12.0, to: 104.81, offset: 1.0, width: 1.6}
- {id: blvd_margin_se, road: boulevard, side: right, from: 4.0, to: 96.81, offset: 1.0, width: 1.6}
- {id: south_margin_n, road: south, side: left, from: 4.0, to: 86.5, offset: 0.7, width: 1.2}
- {id: south_sidewalk_s, road: south, side: right, from: 2.0, to: 86.0, offset: -1.0, width: 1.6}
- {id: east_margin_w, road: east, side: left, from: 2.0, to: 58.0, offset: 0.8, width: 1.2}
- {id: north_margin_s, road: north, side: left, from: 4.0, to: 84.0, offset: 0.7, width: 1.2}
- {id: north_sidewalk_n, road: north, side: right, from: 2.0, to: 86.0, offset: -1.0, width: 1.6}
crossings:
- {id: blvd_x, road: boulevard, at: 54.41, width: 5.0}
- {id: south_x, road: south, at: 44.0, width: 3.0}
- {id: north_x, road: north, at: 64.0, width: 3.0}
buildings:
- id: hall_se
  polygon:
  - [55.0, 15.0]
  - [85.0, 15.0]
  - [85.0, 35.0]
  - [55.0, 35.0]
  height: 14.0
- id: hall_nw
  polygon:
  - [15.0, 42.0]
  - [38.0, 42.0]
  - [38.0, 62.0]
  - [15.0, 62.0]
  height: 12.0
footpaths:
- id: fp_hall_se
  from: hall_se
  points:
  - [60.0, 35.0]
  - [57.5, 38.4]
  weight: 2.0
- id: fp_hall_se_s
  from: hall_se
  points:
  - [75.0, 15.0]
  - [75.0, 11.3]
  weight: 1.0
- id: fp_hall_nw
  from: hall_nw
  points:
  - [38.0, 50.0]
  - [43.56, 42.36]
  weight: 2.0
- id: fp_hall_nw_n
  from: hall_nw
  points:
  - [25.0, 62.0]
  - [25.0, 68.7]
  weight: 1.0
- id: fp_gate_s1
  from: gate
  points:
  - [25.0, 0.5]
  - [25.0, 4.7]
  weight: 1.0
- id: fp_gate_s2
  from: gate
  points:
  - [70.0, 0.5]
  - [70.0, 4.7]
  weight: 1.0
- id: fp_gate_n
  from: gate
  points:
  - [45.0, 79.5]
  - [45.0, 75.3]
  weight: 1.0
- id: fp_gate_e
  from: gate
  points:
  - [87.0, 45.0]
  - [90.7, 45.0]
  weight: 1.0
clutter:
- kind: tree
  at:
  - [50.0, 20.0]
  - [20.0, 34.0]
  - [60.0, 66.0]
- kind: bin
  at:
  - [45.0, 14.0]
vehicle:
  route:
  - [6.0, 8.0]
  - [94.0, 8.0]
  - [94.0, 72.0]
  closed: true
  lane_offset: 1.3
  turn_radius: 4.0
  cruise_speed: 4.0
  turn_speed: 2.0
  stops:
  - at: [60.0, 8.0]
    duration: 3.0
pedestrians: {arrival_rate_per_min: 8.0, group_fraction: 0.2, standing_fraction: 0.06, jaywalker_fraction: 0.08}
