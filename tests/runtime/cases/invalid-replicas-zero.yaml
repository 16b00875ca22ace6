# expect: nodes[0].replicas @ 5
workspace: lab
device: d1
nodes:
  - {id: e1, kind: echo, replicas: 0}
