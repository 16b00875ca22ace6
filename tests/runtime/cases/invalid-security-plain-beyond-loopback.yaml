# expect: zenoh.listen[1] @ 6
workspace: lab
device: d1
role: coordinator
zenoh:
  listen: [tcp/127.0.0.1:7447, tcp/0.0.0.0:7448]
security:
  certs: certs
nodes: []
