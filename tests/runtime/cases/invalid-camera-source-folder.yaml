# expect: nodes[1].params.source @ 10
workspace: lab
device: robot-1
nodes:
  - id: e1
    kind: echo
  - id: camera
    kind: camera
    params:
      source: camera/colour
      fps: 5
