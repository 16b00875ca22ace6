# expect: zenoh.listen @ 6
workspace: lab
device: d1
role: coordinator
zenoh:
  listen: [tls/192.0.2.1:7447]
security:
  certs: certs
nodes: []
