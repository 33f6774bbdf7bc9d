- id: ee_00
  x: 218.5
  y: 54.0
  source: crossing:b_crossing:right
  area: B
- id: ee_01
  x: 211.5
  y: 54.0
  source: crossing:b_crossing:left
  area: B
- id: ee_02
  x: 120.0
  y: 147.0
  source: crossing:n_crossing:right
  area: null
- id: ee_03
  x: 120.0
  y: 153.0
  source: crossing:n_crossing:left
  area: null
- id: ee_04
  x: 246.0
  y: 36.5
  source: crossing:e_crossing:right
  area: null
- id: ee_05
  x: 246.0
  y: 43.5
  source: crossing:e_crossing:left
  area: null
- id: ee_06
  x: 45.0
  y: 43.5
  source: footpath:fp_ea1
  area: A
- id: ee_07
  x: 92.0
  y: 43.5
  source: footpath:fp_ea2
  area: A
- id: ee_08
  x: 175.0
  y: 43.5
  source: footpath:fp_ea4
  area: A
- id: ee_09
  x: 60.0
  y: 36.5
  source: footpath:fp_sa1
  area: A
- id: ee_10
  x: 135.0
  y: 36.5
  source: footpath:fp_sa3
  area: A
- id: ee_11
  x: 240.0
  y: 36.5
  source: footpath:fp_be2
  area: null
- id: ee_12
  x: 70.0
  y: 147.0
  source: footpath:fp_i1
  area: null
- id: ee_13
  x: 65.0
  y: 153.0
  source: footpath:fp_n1
  area: null
- id: ee_14
  x: 160.0
  y: 153.0
  source: footpath:fp_n2
  area: null
- id: ee_15
  x: 17.0
  y: 99.9991
  source: footpath:fp_w_gate
  area: null
