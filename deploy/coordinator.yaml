# The coordinator device: the authoritative hologram table (poses, ownership,
# durable state in SQLite). Other devices on this machine connect to its
# endpoint; between machines use the secure profile, deploy/lab/coordinator.yaml
# (TLS with the workspace CA, access rules; README: "Across machines").
workspace: lab
device: coordinator
zenoh:
  mode: router
  listen: [tcp/127.0.0.1:7447]
nodes:
  - id: coordinator
    kind: coordinator
    params:
      db: coordinator.sqlite     # relative to the directory sarw-edge up runs in
      # a starting scene (a fresh journal takes it; an existing one wins over it):
      # a headset app adds more with /sarw/spawn_hologram and takes them out with
      # /sarw/remove_hologram (through the gateway, deploy/gateway.yaml)
      holograms:
        - {id: tomato, model: tomato, position: [1.0, 0.0, 0.8]}
        - {id: apple, model: apple, position: [1.5, 0.5, 0.8]}
        - {id: cabbage, model: cabbage, position: [2.0, -0.5, 0.0]}
