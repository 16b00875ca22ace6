# expect: nodes[0].restart @ 7
workspace: lab
device: d1
nodes:
  - id: e1
    kind: echo
    restart: sometimes
