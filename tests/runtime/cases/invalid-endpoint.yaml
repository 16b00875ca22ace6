# expect: zenoh.listen[0] @ 5
workspace: lab
device: d1
zenoh:
  listen: [127.0.0.1:7447]
nodes: []
