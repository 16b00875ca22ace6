# A compact game for tests and quick demos: a 5 x 5 m room, four holograms
# (one in front, one behind the human, one high on a shelf, one occluded
# behind a box), one human, one robot.
name: compact-1h1r
description: a 5 x 5 m room with four holograms, one human and one robot (tests, quick demos)
room: {xmin: -2.5, xmax: 2.5, ymin: -2.5, ymax: 2.5, height: 2.5, wall_thickness: 0.1}
table: table
furniture:
  - {name: table, kind: table, center: [0.9, -1.0], size: [1.0, 0.6, 0.75]}
  - {name: box, kind: box, center: [1.2, 1.2], size: [0.4, 1.0, 1.0]}
  - {name: shelf, kind: box, center: [-2.0, 0.5], size: [0.3, 0.8, 1.6]}
holograms:
  - {id: bottle, model: bottle, position: [1.5, -0.2, 0.0]}
  - {id: apple, model: apple, position: [-1.5, -1.2, 0.0]}
  - {id: tomato, model: tomato, position: [-1.78, 0.5, 1.6]}
  # behind the box as seen from the human's start: occluded
  - {id: cabbage, model: cabbage, position: [1.65, 1.5, 0.0]}
humans:
  - {id: h1, start: [0.0, 0.0], yaw_deg: 0.0, headset: {x: 0.3, y: 0.1, z: 0.0, yaw_deg: -10.0}}
robots:
  - {id: r1, start: [-1.8, 1.8], yaw_deg: -45.0}
