# expect: nodes[1].id @ 6
workspace: lab
device: d1
nodes:
  - {id: e, kind: echo, replicas: 2}
  - id: e-1
    kind: echo
