# expect: nodes[0].command @ 6
workspace: lab
device: d1
nodes:
  - id: driver
    command: []
