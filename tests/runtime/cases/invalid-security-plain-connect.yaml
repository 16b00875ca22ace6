# expect: zenoh.connect[0] @ 7
workspace: lab
device: d1
role: robot
zenoh:
  listen: [tcp/127.0.0.1:7447]
  connect: [tcp/192.0.2.1:7447]
security:
  certs: certs
nodes: []
