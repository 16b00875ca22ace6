# the game of scenario paper-1h1r
name: paper-1h1r
description: one human and one robot, the paper's layout
drop_zone:
  name: table
  center: [1.0, -1.3]
  size: [1.2, 0.7]
  height: 0.75
  yaw_deg: 0.0
holograms:
- id: bottle
  model: bottle
  position: [2.62, 1.0, 0.9]
- id: roman_tomato
  model: roman_tomato
  position: [2.0, -2.8, 0.0]
- id: apple
  model: apple
  position: [-1.5, 2.26, 0.5]
- id: carrot
  model: carrot
  position: [-2.5, -2.8, 0.0]
  yaw_deg: 30.0
- id: tomato
  model: tomato
  position: [-3.1, -0.5, 2.0]
- id: cabbage
  model: cabbage
  position: [2.2, 3.17, 0.0]
