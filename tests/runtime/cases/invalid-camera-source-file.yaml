# expect: nodes[0].params.source @ 8
workspace: lab
device: robot-1
nodes:
  - id: camera
    kind: camera
    params:
      source: camera/run-1.mp4
