# a camera on a folder of images beside this file, with its depth images
# (camera/color, camera/depth: relative to this file, wherever check runs)
workspace: lab
device: robot-1
nodes:
  - id: camera
    kind: camera
    params:
      robot_id: r1
      source: camera/color
      depth: camera/depth
      fps: 5
