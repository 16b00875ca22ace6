# expect: nodes[1].id @ 6
workspace: lab
device: d1
nodes:
  - {id: e1, kind: echo}
  - {id: e1, kind: echo}
