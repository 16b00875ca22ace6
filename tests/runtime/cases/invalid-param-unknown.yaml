# expect: nodes[0].params.rat_hz @ 7
workspace: lab
device: d1
nodes:
  - id: e1
    kind: echo
    params: {rat_hz: 3}
