# expect: nodes[0].restrat @ 7
workspace: lab
device: d1
nodes:
  - id: e1
    kind: echo
    restrat: never
