# The secure lab profile, one robot laptop (README: "Across machines"). Its
# router listens on loopback only (for its own nodes) and connects out to the
# coordinator over TLS; its certificate (CN robot1, role robot) lets it publish
# robot/robot1/... and claim and move holograms, nothing of other robots.
workspace: lab
device: robot1
role: robot
zenoh:
  mode: router
  listen: [tcp/127.0.0.1:7447]
  connect: [tls/192.0.2.1:7447]  # the coordinator device
security:
  certs: certs
nodes:
  - id: vpt
    kind: vpt-worker
  - id: alignment
    kind: alignment
  - id: augment-cloud
    kind: augment-cloud
    params: {robot_id: robot1}
  - id: augment-image
    kind: augment-image
    params: {robot_id: robot1}
  - id: agent
    kind: robot-agent
    params: {robot_id: robot1}
