# expect: zenoh.mode @ 5
workspace: lab
device: d1
zenoh:
  mode: broker
nodes: []
