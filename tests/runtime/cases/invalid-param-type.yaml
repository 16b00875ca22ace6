# expect: nodes[0].params.rate_hz @ 8
workspace: lab
device: d1
nodes:
  - id: e1
    kind: echo
    params:
      rate_hz: fast
