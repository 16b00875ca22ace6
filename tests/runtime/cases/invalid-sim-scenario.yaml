# expect: nodes[0].params.scenario @ 7
workspace: lab
device: d1
nodes:
  - id: human
    kind: sim-human
    params: {human_id: h1, scenario: scenarios/lab.yaml}
