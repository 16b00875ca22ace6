# expect: nodes[1].kind @ 8
workspace: lab
device: d1
nodes:
  - id: e1
    kind: echo
  - id: x
    kind: no-such-kind
