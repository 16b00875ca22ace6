# expect: nodes[0].env.N @ 7
workspace: lab
device: d1
nodes:
  - id: e1
    kind: echo
    env: {N: 3}
