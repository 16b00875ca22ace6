# expect: nodes[0].id @ 5
workspace: lab
device: d1
nodes:
  - kind: echo
