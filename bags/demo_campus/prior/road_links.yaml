frame_id: map
links:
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
