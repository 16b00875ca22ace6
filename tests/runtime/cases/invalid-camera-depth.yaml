# expect: nodes[0].params.depth @ 9
workspace: lab
device: robot-1
nodes:
  - id: camera
    kind: camera
    params:
      source: camera/color
      depth: camera/depths
