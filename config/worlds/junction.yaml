# pedsem_ros simulator world: a small T-junction with two crossings and a service loop (95 x 75 m).
# Small enough for quick tests and experiments; the schema is the campus's (docs/simulator.md).
# The vehicle circles the block east of the side street (street -> east lane -> back lane ->
# side street) and passes the street's crossing on every lap.
name: junction
description: A T-junction with two zebra crossings, three buildings and a gate.
frame_id: map
resolution: 0.5
bounds: [0.0, 0.0, 95.0, 75.0]
traffic_side: left

ground_truth:
  region_margin: 3.0
  entrance_radius: 1.5
  entrance_merge_radius: 2.0

areas:
  J: [20.0, 10.0, 80.0, 50.0]

roads:
  - {id: street, width: 7.0, points: [[5.0, 30.0], [88.0, 30.0]]}
  - {id: side_street, width: 6.0, points: [[45.0, 30.0], [45.0, 65.0]]}
  - {id: back_lane, width: 6.0, points: [[45.0, 65.0], [85.0, 65.0]]}
  - {id: east_lane, width: 6.0, points: [[85.0, 30.0], [85.0, 65.0]]}

walkways:
  - {id: street_n_west, road: street, side: left, from: 0.0, to: 37.8, offset: 0.8, width: 1.4}
  - {id: street_n_east, road: street, side: left, from: 42.2, to: 77.8, offset: 0.8, width: 1.4}
  - {id: street_s, road: street, side: right, from: 0.0, to: 83.0, offset: 0.8, width: 1.4}
  - {id: side_w, road: side_street, side: left, from: 2.7, to: 30.0, offset: 0.8, width: 1.4}
  - {id: side_e, road: side_street, side: right, from: 2.7, to: 30.0, offset: 0.8, width: 1.4}

crossings:
  - {id: street_crossing, road: street, at: 60.0, width: 4.0}      # x = 65
  - {id: side_crossing, road: side_street, at: 12.0, width: 3.0}   # y = 42

buildings:
  - {id: north_hall, polygon: [[10, 38], [38, 38], [38, 62], [10, 62]], height: 12.0}
  - {id: south_hall, polygon: [[15, 4], [75, 4], [75, 22], [15, 22]], height: 15.0}
  - {id: east_lab, polygon: [[54, 40], [78, 40], [78, 58], [54, 58]], height: 10.0}

footpaths:
  - {id: fp_north, from: north_hall, points: [[25.0, 38.0], [25.0, 33.8]], weight: 2.0}
  - {id: fp_south, from: south_hall, points: [[65.0, 22.0], [65.0, 26.3]], weight: 2.0}
  - {id: fp_south_w, from: south_hall, points: [[35.0, 22.0], [35.0, 26.8]], weight: 1.0}
  - {id: fp_lab, from: east_lab, points: [[62.0, 40.0], [65.0, 33.8]], weight: 1.5}
  - {id: fp_gate, from: gate, points: [[5.0, 45.0], [5.0, 33.8]], weight: 1.0}

clutter:
  - {kind: pole, from: [10.0, 25.6], to: [80.0, 25.6], spacing: 20.0}
  - {kind: tree, at: [[41.0, 55.0], [50.5, 45.0]]}
  - {kind: bin, at: [[27.5, 35.0], [68.5, 25.0]]}
  - {kind: bollard, at: [[61.8, 25.8], [68.2, 25.8]]}
  - {kind: parked_vehicle, at: [[66.0, 61.0]], yaw: 0.0}

vehicle:
  route: [[45.0, 30.0], [85.0, 30.0], [85.0, 65.0], [45.0, 65.0]]
  closed: true
  lane_offset: 1.2
  turn_radius: 3.5
  cruise_speed: 4.0
  turn_speed: 2.0
  stops:
    - {at: [58.0, 30.0], duration: 3.0}

pedestrians:
  arrival_rate_per_min: 10.0
  group_fraction: 0.2
  standing_fraction: 0.08
  jaywalker_fraction: 0.1
