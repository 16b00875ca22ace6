# expect: <yaml> @ 4
workspace: lab
device: d1
  nodes: []
