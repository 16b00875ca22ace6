# expect: nodes[base] @ 11
workspace: lab
device: gw
role: gateway
security:
  certs: certs
nodes:
  - id: gateway
    kind: gateway
    params: {headsets: [{human_id: alice}]}
  - id: base
    kind: sim-robot
    params: {robot_id: r1}
