# The secure lab profile, coordinator device (README: "Across machines").
# Other devices reach it over TLS with mutual authentication on the lab
# network address only; its nodes join its router on loopback. Make the
# certificates first (once, on an admin machine), then copy the directory:
#   sarw-edge certs deploy/lab/coordinator.yaml deploy/lab/robot.yaml deploy/lab/gateway.yaml
#   sarw-edge check deploy/lab/coordinator.yaml      # shows the access rules it enforces
#   sarw-edge up deploy/lab/coordinator.yaml
workspace: lab
device: coordinator
role: coordinator
zenoh:
  mode: router
  # loopback for this device's nodes; TLS on the lab network address, nothing else
  listen: [tcp/127.0.0.1:7447, tls/192.0.2.1:7447]
security:
  certs: certs                   # deploy/lab/certs: ca.pem, policy.json, coordinator.pem/.key
nodes:
  - id: coordinator
    kind: coordinator
    params:
      db: coordinator.sqlite     # relative to the directory sarw-edge up runs in
