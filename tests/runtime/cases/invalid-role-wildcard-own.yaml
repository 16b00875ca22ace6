# expect: nodes[agent] @ 8
workspace: lab
device: r1
role: robot
security:
  certs: certs
nodes:
  - id: agent
    kind: augment-cloud
    params: {robot_id: ""}
