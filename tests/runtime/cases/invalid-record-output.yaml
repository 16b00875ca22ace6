# expect: nodes[0].params.output @ 7
workspace: lab
device: d1
nodes:
  - id: record
    kind: record
    params: {output: runs/game.mcap}
