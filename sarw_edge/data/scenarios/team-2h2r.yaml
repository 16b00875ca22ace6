# The paper's resource-collection game (section IV, Fig. 5a): one human at the
# centre of an 8 x 8 m room facing +x, one TurtleBot2 in a corner, six
# holograms: two easy to see in front (bottle, roman tomato), two behind the
# human (apple, carrot), one hard to see and reach in 3D (tomato, on top of a
# 2 m shelf behind the human) and one occluded under a desk whose open front
# faces the wall (cabbage). Collect all onto the table.
name: team-2h2r
description: two humans and two robots share the room
room: {xmin: -4.0, xmax: 4.0, ymin: -4.0, ymax: 4.0, height: 2.6, wall_thickness: 0.1}
table: table
furniture:
  - {name: table, kind: table, center: [1.0, -1.3], size: [1.2, 0.7, 0.75]}
  # desk: local +x is its open front; yaw 90 turns the front to +y, 0.75 m from the wall
  - {name: desk, kind: desk, center: [2.2, 2.95], size: [0.6, 1.2, 0.75], yaw_deg: 90.0}
  - {name: shelf, kind: box, center: [-3.2, -0.5], size: [0.3, 1.0, 2.0]}
  - {name: cabinet, kind: box, center: [2.8, 1.0], size: [0.5, 0.8, 0.9]}
  - {name: crate, kind: box, center: [-1.5, 2.5], size: [0.6, 0.6, 0.5]}
holograms:
  - {id: bottle, model: bottle, position: [2.62, 1.0, 0.9]}
  - {id: roman_tomato, model: roman_tomato, position: [2.0, -2.8, 0.0]}
  - {id: apple, model: apple, position: [-1.5, 2.26, 0.5]}
  - {id: carrot, model: carrot, position: [-2.5, -2.8, 0.0], yaw_deg: 30.0}
  - {id: tomato, model: tomato, position: [-3.1, -0.5, 2.0]}
  - {id: cabbage, model: cabbage, position: [2.2, 3.17, 0.0]}
humans:
  # headset worlds start where each headset was switched on: offset from map
  - {id: h1, start: [0.0, 0.0], yaw_deg: 0.0, headset: {x: 0.5, y: -0.3, z: 0.0, yaw_deg: 20.0}}
  - {id: h2, start: [-1.0, -1.5], yaw_deg: 180.0, headset: {x: -1.0, y: 0.4, z: 0.0, yaw_deg: -35.0}}
robots:
  - {id: r1, start: [3.2, -3.2], yaw_deg: 135.0}
  - {id: r2, start: [-3.2, 3.2], yaw_deg: -45.0}
