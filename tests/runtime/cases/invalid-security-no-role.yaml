# expect: role @ 2
workspace: lab
device: d1
zenoh:
  listen: [tcp/127.0.0.1:7447]
security:
  certs: certs
nodes: []
