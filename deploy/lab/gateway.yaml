# The secure lab profile, the HoloLens gateway (docs/lab.md). Its router listens
# on loopback only and connects out to the coordinator over TLS; its certificate
# (role gateway) lets it publish the head, mesh and camera of its headsets'
# humans and claim and move holograms, nothing else. The rosbridge server
# listens on the lab network address for the headsets.
workspace: lab
device: hololens-gw
role: gateway
zenoh:
  mode: router
  listen: [tcp/127.0.0.1:7449]
  connect: [tls/192.0.2.1:7447]  # the coordinator device
security:
  certs: certs
  hosts: [192.0.2.3]             # the headsets reach its rosbridge server here
nodes:
  - id: gateway
    kind: gateway
    params:
      host: 192.0.2.3
      port: 9090
      # wss with this device's certificate: headsets trust the workspace CA
      # (docs/lab.md); relative to this file
      tls_cert: certs/hololens-gw.pem
      tls_key: certs/hololens-gw.key
      # each headset's own token (sarw-edge certs made them): its connection
      # acts for its own human only, in topics and in /sarw/* services
      tokens_file: certs/tokens-hololens-gw.json
      headsets:
        - human_id: alice
        - human_id: bob
